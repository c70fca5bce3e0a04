"""The ahis wrapper and its graph commands, as a user runs them."""
from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from harness import shutdown_faults
from timeouts import SERVICE_CALL_S

REPO = Path(__file__).resolve().parents[2]
AHIS = REPO / "bin" / "ahis"


def _kill_leftovers(env, state_files=("graph.json",)) -> None:
    for name in state_files:
        state = Path(env["AHIS_RUN_DIR"]) / name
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
@pytest.mark.solo
def test_up_status_down(ros_env, ros_node, tmp_path):
    from ahis_common.ros import call_service
    from ahis_common.topics import service
    env = dict(ros_env, AHIS_RUN_DIR=str(tmp_path / "run"))
    env.pop("AHIS_DOMAIN_ID", None)
    up = run(["up", "--timeout", "60"], env=env, timeout=180)
    try:
        assert up.returncode == 0, up.stdout + up.stderr
        assert f"ROS domain {ros_env['ROS_DOMAIN_ID']}" in up.stdout
        # 'up' returns once the compensator has heard the safety monitor: an operator's first arm
        # is not refused for the monitor's silence
        assert "compensator hears the safety monitor" in up.stdout, up.stdout
        arm = service("arm")[1].Request
        answer = call_service(ros_node, "arm", arm(data=True), timeout_s=SERVICE_CALL_S)
        assert "safety status" not in answer.message, answer.message
        call_service(ros_node, "arm", arm(data=False), timeout_s=SERVICE_CALL_S)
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
    # every node ended within the grace period; one that hung wrote its threads' stacks to its
    # log (ahis_common.ros.HUNG_STOP_S) before the SIGKILL
    killed = [p for p in status["processes"] if p["name"] in down.stdout.partition("SIGKILL:")[2]]
    assert "SIGKILL" not in down.stdout, down.stdout + "".join(
        f"\n--- {p['name']} log (end) ---\n{Path(p['log']).read_text(errors='replace')[-6000:]}" for p in killed)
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


@pytest.mark.ros
@pytest.mark.solo
def test_up_in_a_namespace_runs_beside_the_root_graph_and_down_stops_only_it(ros_env, tmp_path):
    env = dict(ros_env, AHIS_RUN_DIR=str(tmp_path / "run"))
    env.pop("AHIS_DOMAIN_ID", None)
    state_files = ("graph.json", "graph-rig_a.json")     # one per namespace
    # two real-time rigs on two cores: normal scheduling for both plants, or two SCHED_FIFO tick
    # threads leave the rest of the machine (the status command's discovery) too little CPU
    normal = ["-p", "plant.tick_priority=0"]
    try:
        root = run(["up", "--timeout", "60", *normal], env=env, timeout=180)
        assert root.returncode == 0, root.stdout + root.stderr
        ns = run(["up", "--namespace", "rig_a", "--timeout", "60", *normal], env=env, timeout=180)
        assert ns.returncode == 0, ns.stdout + ns.stderr
        assert "in namespace /rig_a" in ns.stdout and "down --namespace rig_a" in ns.stdout
        again = run(["up", "--namespace", "rig_a"], env=env)
        assert again.returncode == 1 and "already up in namespace /rig_a" in again.stdout
        st = json.loads(run(["status", "--json", "--settle", "3", "--namespace", "rig_a"], env=env).stdout)
        assert {"rig_a/plant", "rig_a/compensator", "plant"} <= set(st["nodes"])
        assert all(p["alive"] for p in st["processes"])
        assert {n for p in st["processes"] for n in p["nodes"]} >= {"rig_a/plant", "rig_a/sweep_manager"}
        topics = {name for name, _t in st["topics"]}
        assert {"/rig_a/rig/adc", "/rig/adc"} <= topics
        down = run(["down", "--namespace", "rig_a"], env=env)
        assert down.returncode == 0 and "stopped" in down.stdout
        assert not (Path(env["AHIS_RUN_DIR"]) / state_files[1]).exists()
        left = json.loads(run(["status", "--json"], env=env).stdout)
        assert all(p["alive"] for p in left["processes"]) and "plant" in left["nodes"]
    finally:
        run(["down", "--namespace", "rig_a"], env=env)
        run(["down"], env=env)
        _kill_leftovers(env, state_files)   # never leave a graph in the session's domain
