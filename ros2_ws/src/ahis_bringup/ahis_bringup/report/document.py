"""A report as a list of sections, rendered to Markdown and to self-contained HTML (plots as base64)."""
from __future__ import annotations

import base64
import html
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class Table:
    header: list[str]
    rows: list[list[str]]


@dataclass
class Image:
    path: str          # relative to the report folder
    caption: str


@dataclass
class Section:
    title: str
    blocks: list = field(default_factory=list)   # str (paragraph), Table, Image, ("files", [rel paths])

    def text(self, s: str) -> "Section":
        self.blocks.append(s)
        return self

    def table(self, header, rows) -> "Section":
        self.blocks.append(Table(list(header), [list(map(str, r)) for r in rows]))
        return self

    def image(self, path: str, caption: str) -> "Section":
        self.blocks.append(Image(path, caption))
        return self

    def files(self, paths) -> "Section":
        self.blocks.append(("files", list(paths)))
        return self


def in_folder(folder: Path, path) -> str:
    """``path`` relative to the report folder, as the report and results.json reference files."""
    return str(Path(path).resolve().relative_to(Path(folder).resolve()))


def referenced_files(sections: list[Section]) -> list[str]:
    out = []
    for s in sections:
        for b in s.blocks:
            if isinstance(b, Image):
                out.append(b.path)
            elif isinstance(b, tuple) and b[0] == "files":
                out.extend(b[1])
    return out


def to_markdown(title: str, sections: list[Section]) -> str:
    lines = [f"# {title}", ""]
    for s in sections:
        lines += [f"## {s.title}", ""]
        for b in s.blocks:
            if isinstance(b, str):
                lines += [b, ""]
            elif isinstance(b, Table):
                lines.append("| " + " | ".join(b.header) + " |")
                lines.append("|" + "---|" * len(b.header))
                lines += ["| " + " | ".join(r) + " |" for r in b.rows]
                lines.append("")
            elif isinstance(b, Image):
                lines += [f"![{b.caption}]({b.path})", "", f"*{b.caption}*", ""]
            else:
                lines += [f"- [`{p}`]({p})" for p in b[1]] + [""]
    return "\n".join(lines)


_CSS = """body{font-family:system-ui,sans-serif;max-width:60em;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #bbb;padding:0.25em 0.6em;text-align:left}
th{background:#eee}img{max-width:100%;border:1px solid #ddd}figcaption{font-style:italic;color:#555}
code{background:#f4f4f4;padding:0 0.2em}h2{border-bottom:1px solid #ccc;padding-bottom:0.2em}"""


def _inline(text: str) -> str:
    """Escape, then `code` spans and **bold**."""
    import re
    t = html.escape(text)
    t = re.sub(r"`([^`]+)`", r"<code>\1</code>", t)
    return re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", t)


def to_html(title: str, sections: list[Section], folder: Path) -> str:
    out = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>",
           f"<style>{_CSS}</style></head><body><h1>{html.escape(title)}</h1>"]
    for s in sections:
        out.append(f"<h2>{html.escape(s.title)}</h2>")
        for b in s.blocks:
            if isinstance(b, str):
                out.append(f"<p>{_inline(b)}</p>")
            elif isinstance(b, Table):
                out.append("<table><tr>" + "".join(f"<th>{_inline(h)}</th>" for h in b.header) + "</tr>")
                out += ["<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>" for r in b.rows]
                out.append("</table>")
            elif isinstance(b, Image):
                data = base64.b64encode((folder / b.path).read_bytes()).decode("ascii")
                out.append(f"<figure><img alt='{html.escape(b.caption)}' src='data:image/png;base64,{data}'>"
                           f"<figcaption>{html.escape(b.caption)}</figcaption></figure>")
            else:
                out.append("<ul>" + "".join(f"<li><code>{html.escape(p)}</code></li>" for p in b[1]) + "</ul>")
    out.append("</body></html>")
    return "\n".join(out)


def write_report(folder: Path, title: str, sections: list[Section]) -> tuple[Path, Path]:
    folder = Path(folder)
    md = folder / "report.md"
    md.write_text(to_markdown(title, sections))
    h = folder / "report.html"
    h.write_text(to_html(title, sections, folder))
    return md, h
