"""Two rig graphs side by side on one ROS domain, each in its own namespace (issue 16: relative names).

Every node creates its topics, services and actions under relative names (ahis_common.topics), so
``ahis up --namespace rig_a`` (ahis_bringup.graph.processes(namespace=...)) moves the whole graph:
rig_a's plant publishes /rig_a/rig/adc, its compensator answers /rig_a/compensator/arm. Both
graphs here run in real time, composed (the default layout). What is checked is separation:

- both graphs are up with their nodes under ``rig_a/`` and ``rig_b/``, and nothing publishes the
  root-namespace /rig/adc;
- a roll-moment profile set through rig_b's service moves rig_b's disturbance command only;
- a sweep run through rig_a's action (the client node in rig_a) records a bag whose roll-moment
  command is rig_a's sweep amplitude, never rig_b's larger one playing at the same time; its topic
  names are the rig's own (/rig/disturbance_command), so the analysis reads it as any bag;
- ``ahis sweep status --namespace rig_a`` answers from rig_a's sweep manager, and a namespace with
  no graph is a clear timeout.
"""
from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy

from ahis_common.ros import call_service, client_node, subscription
from ahis_common.topics import service, topic
from harness import wait_until
from timeouts import DISCOVERY_S, SERVICE_CALL_S

pytestmark = [pytest.mark.ros, pytest.mark.solo]
pytest.importorskip("ahis_plant_sim.nodes.plant")

LOOP = ("plant", "lvdt_sensor", "pressure_sensor", "roll_actuator")
A_NM, B_NM = 100.0, 400.0     # rig_a's sweep amplitude, rig_b's roll-moment sine: far apart, both inside the 500 N·m limit


@pytest.fixture
def two_rigs(launcher, ros_node, tmp_path):
    # two real-time rigs on two cores: normal scheduling for both plants, or two SCHED_FIFO tick
    # threads leave the test's own processes (the CLI calls below) too little CPU
    normal = {"tick_priority": 0}
    procs = {}
    procs.update(launcher.graph(LOOP + ("recorder", "sweep_manager"), "composed", namespace="/rig_a",
                                overrides={"plant": normal, "recorder": {"bag_root": str(tmp_path / "bags_a")}}))
    procs.update(launcher.graph(LOOP, "composed", namespace="/rig_b", overrides={"plant": {**normal, "seed": 7}}))
    launcher.wait_ready(list(procs))
    nodes = {ns: client_node(f"probe_{ns}", ns) for ns in ("rig_a", "rig_b")}   # on ros_node's context
    yield procs, nodes
    for n in nodes.values():
        n.destroy_node()


def _spin(nodes, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for n in nodes.values():
            rclpy.spin_once(n, timeout_sec=0.01)


def test_two_namespaced_graphs_share_a_domain_without_seeing_each_other(two_rigs, ros_node, ros_env, tmp_path):
    procs, nodes = two_rigs
    assert {"rig_a/plant", "rig_b/plant", "rig_a/sweep_manager"} <= set(procs)
    adc = {ns: [] for ns in nodes}
    moments = {ns: [] for ns in nodes}
    for ns, n in nodes.items():
        subscription(n, "adc", adc[ns].append)
        subscription(n, "disturbance_command", lambda m, ns=ns: moments[ns].append(m.roll_moment_nm))
    wait_until(lambda: all(len(v) > 100 for v in adc.values()), DISCOVERY_S, lambda: _spin(nodes, 0.05),
               "both rigs' AdcFrames in their namespaces")
    assert ros_node.count_publishers(topic("adc").name) == 0, "a node publishes the root-namespace /rig/adc"

    # rig_b's roll actuator through rig_b's service: only rig_b's command moves
    r = call_service(nodes["rig_b"], "set_disturbance", service("set_disturbance")[1].Request(
        profile="sine", amplitude=B_NM, frequency_hz=2.0), timeout_s=SERVICE_CALL_S)
    assert r.success, r.message
    n_a = len(moments["rig_a"])
    wait_until(lambda: moments["rig_b"] and max(map(abs, moments["rig_b"][-500:])) > 0.5 * B_NM, DISCOVERY_S,
               lambda: _spin(nodes, 0.05), "rig_b's roll moment")
    assert max(map(abs, moments["rig_a"][n_a:]), default=0.0) == 0.0, "rig_b's profile reached rig_a"

    # a sweep through rig_a's action, recorded by rig_a's recorder, while rig_b plays its larger sine
    from ahis_common.topics import action
    from ahis_sysid.experiment_client import run_experiment
    goal = action("sweep")[1].Goal(frequencies_hz=[5.0], amplitude=A_NM, settle_time_s=0.5, settle_cycles=1,
                                   record_periods=3, controller_mode="", run_name="ns_a")
    result = run_experiment(nodes["rig_a"], "sweep", goal, server_timeout_s=DISCOVERY_S, ready_timeout_s=DISCOVERY_S)
    assert result.state == "done", result.message
    assert Path(result.bag_path) == tmp_path / "bags_a" / "ns_a"
    from ahis_sysid.bag import BagReader
    name = topic("disturbance_command").name
    with BagReader(result.bag_path, [name]) as reader:
        moment = reader.series(name, ["roll_moment_nm"]).fields["roll_moment_nm"]
    assert moment.size > 1000
    # rig_a's sweep amplitude (the DAC step aside), never rig_b's 400 N·m
    assert np.max(np.abs(moment)) == pytest.approx(A_NM, rel=0.02), np.max(np.abs(moment))

    def sweep_status(namespace: str, *extra: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "ahis_bringup.cli.main", "sweep", "status", "--namespace",
                               namespace, *extra], env=dict(ros_env), capture_output=True, text=True, timeout=120)
    status = sweep_status("rig_a")
    assert status.returncode == 0 and "ns_a" in status.stdout, status.stdout + status.stderr
    none = sweep_status("rig_c", "--timeout", "2")
    assert none.returncode == 1 and "/rig_c/experiment/status" in none.stderr, none.stdout + none.stderr
    bad = sweep_status("9rig")
    assert bad.returncode == 2 and "must start with a letter" in bad.stderr, bad.stderr
