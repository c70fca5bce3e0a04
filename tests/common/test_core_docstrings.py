"""The cores' public functions carry numpy-style docstrings (issue 15).

Every public function and public method (of a public class) in a package's ``core/`` and in
``ahis_sysid/bag/`` that takes arguments has a ``Parameters`` section naming each of them
(``*args``/``**kwargs`` by their names too); one whose return annotation is not ``None`` also
has a ``Returns`` (or ``Yields``) section. Units go in the descriptions (SI inside, REP 103).
Read with ``ast``: nothing is imported.
"""
from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "ros2_ws" / "src"
CORE_FILES = sorted(p for p in SRC.glob("*/*/core/**/*.py")) + sorted((SRC / "ahis_sysid/ahis_sysid/bag").glob("*.py"))
SKIPPED_METHODS = {"__init__", "__post_init__", "__repr__", "__str__", "__eq__", "__hash__", "__enter__", "__exit__",
                   "__iter__", "__len__", "__contains__"}
"""Dunder methods whose meaning Python defines (a class's own arguments are its docstring's)."""


def _public_functions(tree: ast.Module):
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and not node.name.startswith("_"):
            yield node.name, node
        elif isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            for item in node.body:
                if not isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef)) or item.name in SKIPPED_METHODS:
                    continue
                if item.name.startswith("_") and not item.name.endswith("__"):
                    continue
                if any(isinstance(d, ast.Name) and d.id == "property" for d in item.decorator_list):
                    continue   # a property reads as an attribute: its one-line docstring is its description
                if any(isinstance(d, ast.Attribute) and d.attr == "setter" for d in item.decorator_list):
                    continue
                yield f"{node.name}.{item.name}", item


def _arguments(fn: ast.FunctionDef) -> list[str]:
    a = fn.args
    names = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs]
    names += [x.arg for x in (a.vararg, a.kwarg) if x is not None]
    return [n for n in names if n not in ("self", "cls")]


def _section(doc: str, title: str) -> str | None:
    m = re.search(rf"^\s*{title}\n\s*-{{3,}}\n(.*?)(?=^\s*\w[\w ]*\n\s*-{{3,}}\n|\Z)", doc, re.M | re.S)
    return m.group(1) if m else None


def _problems(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    out = []
    for name, fn in _public_functions(tree):
        args = _arguments(fn)
        doc = ast.get_docstring(fn) or ""
        where = f"{path.relative_to(SRC)}:{fn.lineno} {name}"
        if not doc:
            out.append(f"{where}: no docstring")
            continue
        if args:
            params = _section(doc, "Parameters")
            if params is None:
                out.append(f"{where}: no Parameters section (arguments {', '.join(args)})")
            else:
                listed = set(re.findall(r"^\s*\**(\w+)", params, re.M))
                for line in re.findall(r"^\s*([\w*][\w*, ]*)\s*:", params, re.M):
                    listed |= {w.strip(" *") for w in line.split(",")}
                missing = [x for x in args if x not in listed]
                if missing:
                    out.append(f"{where}: Parameters does not name {', '.join(missing)}")
        returns = fn.returns
        returns_none = returns is None or (isinstance(returns, ast.Constant) and returns.value is None)
        if not returns_none and _section(doc, "Returns") is None and _section(doc, "Yields") is None:
            out.append(f"{where}: no Returns section")
    return out


def test_the_checker_finds_a_function_without_sections(tmp_path):
    bad = tmp_path / "core.py"
    bad.write_text('def f(x: float) -> float:\n    """One line only."""\n    return x\n\n'
                   'def g(x: float, y: float) -> float:\n    """Sum.\n\n    Parameters\n    ----------\n'
                   '    x : float\n        First [m].\n\n    Returns\n    -------\n    float\n    """\n'
                   '    return x + y\n')
    global SRC
    saved, SRC = SRC, tmp_path
    try:
        problems = _problems(bad)
    finally:
        SRC = saved
    assert any("f: no Parameters section" in p for p in problems)
    assert any("f: no Returns section" in p for p in problems)
    assert any("g: Parameters does not name y" in p for p in problems)
    assert not any(" g: no Returns" in p for p in problems)


@pytest.mark.parametrize("path", CORE_FILES, ids=lambda p: str(p.relative_to(SRC)))
def test_public_core_functions_have_numpy_docstrings(path):
    problems = _problems(path)
    assert not problems, "\n".join(problems)
