"""``ahis bench``'s command line when a run yields no figures (no graph started: bench.loop is replaced)."""
from __future__ import annotations

import argparse
import json

from ahis_bringup import bench
from ahis_bringup.cli import bench as cli


def _parse(argv):
    parser = argparse.ArgumentParser()
    cli.register(parser.add_subparsers(dest="command"))
    return parser.parse_args(argv)


def test_a_run_that_cannot_arm_answers_with_the_reason_as_json_and_exit_1(monkeypatch, capsys):
    reason = "the compensator did not arm within 90 s: arming refused: no roll reading answered yet"

    def refused(*_args, **_kw):
        raise bench.BenchError(reason)

    monkeypatch.setattr(bench, "loop", refused)
    args = _parse(["bench", "loop", "--layout", "separate", "--seconds", "5", "--json"])
    assert args.func(args) == 1
    out, err = capsys.readouterr()
    doc = json.loads(out)
    assert doc == {"bench": "loop", "layout": "separate", "graph": "emulated", "seconds": 5.0, "error": reason}
    assert reason in err and "Traceback" not in err
