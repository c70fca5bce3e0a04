""".ci/summary.py: the end of a CI log names every rerun test and why its first try failed."""
from __future__ import annotations

import importlib.util
from pathlib import Path

_spec = importlib.util.spec_from_file_location("ci_summary", Path(__file__).resolve().parents[2] / ".ci" / "summary.py")
summary = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(summary)

JUNIT = """<?xml version="1.0" encoding="utf-8"?>
<testsuites><testsuite name="pytest" tests="5" failures="1" errors="0" skipped="1"></testsuite></testsuites>
"""


def test_the_summary_prints_each_rerun_with_its_first_failure_and_the_totals(tmp_path, capsys):
    (tmp_path / "graph.xml").write_text(JUNIT)
    (tmp_path / "reruns.txt").write_text("tests/a.py::test_x\ntests/a.py::test_x\n")
    (tmp_path / "rerun_failures.txt").write_text(
        "===== tests/a.py::test_x (call)\n    def test_x():\n>       assert 1 == 2\nE       assert 1 == 2\n"
        "tests/a.py:3: AssertionError\n")
    assert summary.main(["summary", str(tmp_path), "1"]) == 0
    out = capsys.readouterr().out
    assert "tests that needed a rerun: 1" in out
    assert "RERUN tests/a.py::test_x" in out
    assert "E       assert 1 == 2" in out and "def test_x" not in out
    assert "total: 3 passed, 1 failed, 1 skipped" in out


def test_a_successful_run_with_no_passed_test_fails(tmp_path, capsys):
    (tmp_path / "pure.xml").write_text(JUNIT.replace('tests="5" failures="1"', 'tests="1" failures="0"'))
    assert summary.main(["summary", str(tmp_path), "0"]) == 5
    assert "no test passed" in capsys.readouterr().out


def test_a_long_failure_keeps_its_start_and_its_end_where_a_log_tail_names_the_cause(tmp_path):
    lines = [f"E       line {i}" for i in range(40)] + ["E       RuntimeError: the cause"]
    (tmp_path / "rerun_failures.txt").write_text("===== tests/a.py::test_x (call)\n" + "\n".join(lines) + "\n")
    out = summary.rerun_errors(tmp_path, head=3, tail=2)
    assert out[0] == "tests/a.py::test_x (call)"
    assert [o.strip() for o in out[1:4]] == [f"E       line {i}" for i in range(3)]
    assert "36 lines" in out[4]
    assert out[-1].strip() == "E       RuntimeError: the cause" and out[-2].strip() == "E       line 39"
