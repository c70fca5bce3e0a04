"""End of a CI run: totals of bin/test's phases and the tests that needed a rerun.

Usage: ``summary.py REPORT_DIR STATUS`` (REPORT_DIR: bin/test's AHIS_TEST_REPORT_DIR; STATUS:
bin/test's exit status). Prints the rerun tests by name, each with its first try's failure
(pytest's ``E`` lines), and one closing line
``total: N passed, N failed, N skipped``; exits 5 when bin/test succeeded but no test passed
(pytest's "no tests collected" must not pass silently), else 0 (the caller keeps bin/test's
own status).
"""
from __future__ import annotations

import sys
import xml.etree.ElementTree as ET
from pathlib import Path


def totals(report: Path) -> dict[str, int]:
    out = {"passed": 0, "failed": 0, "errors": 0, "skipped": 0}
    for xml in sorted(report.glob("*.xml")):
        for suite in ET.parse(xml).getroot().iter("testsuite"):
            tests, failures, errors, skipped = (int(suite.get(k, 0)) for k in ("tests", "failures", "errors", "skipped"))
            out["passed"] += tests - failures - errors - skipped
            out["failed"] += failures
            out["errors"] += errors
            out["skipped"] += skipped
    return out


def reruns(report: Path) -> list[str]:
    path = report / "reruns.txt"
    return sorted(set(path.read_text().split())) if path.exists() else []


def rerun_errors(report: Path, head: int = 3, tail: int = 9) -> list[str]:
    """Each rerun test's first-try failure, shortened to its header and pytest's ``E`` lines: the
    first ``head`` (the exception and the start of its message) and the last ``tail`` (a long
    message, such as a process's log tail, ends with its cause)."""
    path = report / "rerun_failures.txt"
    if not path.exists():
        return []
    out: list[str] = []
    failures: list[tuple[str, list[str]]] = []
    for line in path.read_text(errors="replace").splitlines():
        if line.startswith("===== "):
            failures.append((line[6:], []))
        elif line.startswith("E ") and failures:
            failures[-1][1].append(line)
    for header, lines in failures:
        out.append(header)
        if len(lines) > head + tail:
            lines = lines[:head] + [f"E       ... {len(lines) - head - tail} lines ..."] + lines[-tail:]
        out += ["  " + line for line in lines]
    return out


def main(argv: list[str]) -> int:
    report, status = Path(argv[1]), int(argv[2])
    count, rerun = totals(report), reruns(report)
    print(f"\n[.ci/run] tests that needed a rerun: {len(rerun)}")
    for nodeid in rerun:
        print(f"  RERUN {nodeid}")
    for line in rerun_errors(report):
        print(f"    {line}")
    print(f"[.ci/run] bin/test exit status {status}")
    print(f"total: {count['passed']} passed, {count['failed'] + count['errors']} failed, {count['skipped']} skipped")
    if status == 0 and count["passed"] == 0:
        print("[.ci/run] bin/test succeeded but no test passed: failing the run")
        return 5
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
