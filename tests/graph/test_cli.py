"""The ahis wrapper and its graph commands, as a user runs them."""
from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from harness import shutdown_faults

REPO = Path(__file__).resolve().parents[2]
AHIS = REPO / "bin" / "ahis"


def _kill_leftovers(env) -> None:
    state = Path(env["AHIS_RUN_DIR"]) / "graph.json"
    if state.exists():
        for p in json.loads(state.read_text())["processes"]:
            try:
                os.killpg(p["pid"], 9)
            except (ProcessLookupError, PermissionError):
                pass


def run(args, env=None, timeout=120):
    return subprocess.run([str(AHIS), *args], capture_output=True, text=True, env=env, timeout=timeout)


def test_unknown_subcommand_prints_usage_and_fails():
    res = run(["frobnicate"])
    assert res.returncode == 2
    assert "usage: ahis" in res.stderr and "unknown command 'frobnicate'" in res.stderr


def test_no_subcommand_prints_help_and_fails():
    res = run([])
    assert res.returncode == 2 and "COMMAND" in res.stderr


@pytest.mark.ros
def test_up_status_down(ros_env, tmp_path):
    env = dict(ros_env, AHIS_RUN_DIR=str(tmp_path / "run"))
    env.pop("AHIS_DOMAIN_ID", None)
    up = run(["up", "--timeout", "60"], env=env, timeout=180)
    try:
        assert up.returncode == 0, up.stdout + up.stderr
        assert f"ROS domain {ros_env['ROS_DOMAIN_ID']}" in up.stdout
        st = run(["status", "--json"], env=env)
        assert st.returncode == 0, st.stderr
        status = json.loads(st.stdout)
        started = {n for p in status["processes"] for n in p["nodes"]}   # a container hosts several
        assert started and all(p["alive"] for p in status["processes"])
        assert "rig_loop" in {p["name"] for p in status["processes"]}   # the default layout is composed
        assert started <= set(status["nodes"])
    finally:
        down = run(["down"], env=env)
        _kill_leftovers(env)  # never leave a graph in the session's domain, whatever 'down' did
    assert down.returncode == 0 and "stopped" in down.stdout
    assert "SIGKILL" not in down.stdout, down.stdout      # every node ended within the grace period
    for p in status["processes"]:
        assert not Path(f"/proc/{p['pid']}").exists() or "Z" in Path(f"/proc/{p['pid']}/stat").read_text().split()[2]
        # 'down' is not their parent (no exit status to read): the log says each node stopped on
        # SIGINT through its runner (ahis_common.ros.run_node) and was not torn down under itself
        log = Path(p["log"]).read_text(errors="replace")
        for node in p["nodes"]:
            assert f"[{node}]: SIGINT: stopping" in log, f"{p['name']}: no stop line for {node}:\n{log[-2000:]}"
        assert not shutdown_faults(log), f"{p['name']}: {shutdown_faults(log)[:5]}"
    again = run(["down"], env=env)
    assert "no graph is up" in again.stdout
