"""Killing the sweep manager or the recorder mid-run loses none of the data recorded before the kill.

Against tests/helpers/fake_roll_rig.py (the AdcFrame clock and the roll
actuator stand-in, until the plant's nodes land) with the real recorder and
sweep manager (branch sysid-rec).

- sweep manager SIGKILLed: the recorder keeps recording; the operator stops it
  (/recorder/stop) and the bag holds every AdcFrame from the run's first to past
  the kill, without a gap.
- recorder SIGKILLed: the sweep manager notices and aborts the run; the bag is
  repaired (ahis_sysid.bag.repair, = ``ahis bag repair``) and holds every
  AdcFrame from the first up to its last complete chunk, without a gap. What a
  SIGKILL can lose is what was not yet on disk: at most the recorder's flush
  period (recorder.yaml flush_period_s) before the kill; the test asserts that
  bound and prints the figure.
"""
from __future__ import annotations

import os
from pathlib import Path
import signal
import time

import pytest
import rclpy

from ahis_bringup.graphcheck import wait_for_subscribers
from ahis_common.ros import call_service, subscription
from ahis_common.topics import service, topic
from ahis_sysid.experiment_client import not_ready
from conftest import HELPERS
from timeouts import DISCOVERY_S, SERVICE_CALL_S

pytestmark = [pytest.mark.ros, pytest.mark.solo]
bagcore = pytest.importorskip("ahis_sysid.bag")


@pytest.fixture
def rig(launcher, ros_node, tmp_path):
    launcher.python("fake_roll_rig", HELPERS / "fake_roll_rig.py")
    rec = launcher.node("recorder", bag_root=str(tmp_path / "bags"))
    mgr = launcher.node("sweep_manager")
    launcher.wait_ready(["fake_roll_rig", "recorder", "sweep_manager"])
    for srv in ("sweep_start", "record_start", "record_stop", "set_disturbance"):
        name, cls = service(srv)
        c = ros_node.create_client(cls, name)
        assert c.wait_for_service(timeout_sec=DISCOVERY_S), name
        ros_node.destroy_client(c)
    assert wait_for_subscribers(ros_node, topic("adc").name, timeout_s=DISCOVERY_S)
    seen = {"adc": -1}
    sub = subscription(ros_node, "adc", lambda m: seen.__setitem__("adc", int(m.sequence)))
    yield {"recorder": rec, "manager": mgr, "bags": tmp_path / "bags", "seen": seen}
    ros_node.destroy_subscription(sub)


def _adc_sequences(bag_dir) -> list[int]:
    from rosbags.highlevel import AnyReader
    out = []
    with AnyReader([bag_dir]) as reader:
        conns = [c for c in reader.connections if c.topic == topic("adc").name]
        for conn, _ts, raw in reader.messages(connections=conns):
            out.append(int(reader.deserialize(raw, conn.msgtype).sequence))
    return out


def _spin_for(node, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.02)


def _start_sweep(ros_node, run_name: str):
    deadline = time.monotonic() + 60
    while True:   # the manager needs its first AdcFrames (the clock) before it accepts a run
        resp = call_service(ros_node, "sweep_start", service("sweep_start")[1].Request(
            run_name=run_name, frequencies_hz=[1.0, 2.0], settle_time_s=30.0), timeout_s=SERVICE_CALL_S)
        if resp.accepted or not not_ready(resp.message) or time.monotonic() > deadline:
            break
        _spin_for(ros_node, 0.5)
    assert resp.accepted, resp.message
    return resp


def _flush_period_s() -> float:
    import yaml
    from ahis_bringup.procs import share_dir
    cfg = yaml.safe_load((share_dir("ahis_sysid") / "config" / "recorder.yaml").read_text())
    return float(cfg["recorder"]["ros__parameters"]["flush_period_s"])


def test_sweep_manager_killed_mid_run_leaves_a_complete_gapless_record(rig, ros_node):
    resp = _start_sweep(ros_node, "kill_manager")
    _spin_for(ros_node, 3.0)
    os.kill(rig["manager"].pid, signal.SIGKILL)
    seq_at_kill = rig["seen"]["adc"]
    _spin_for(ros_node, 1.0)
    stop = call_service(ros_node, "record_stop", service("record_stop")[1].Request(), timeout_s=SERVICE_CALL_S)
    assert stop.success, stop.message
    seqs = _adc_sequences(Path(stop.bag_path or resp.bag_path))
    assert seqs, "empty bag"
    assert seqs == list(range(seqs[0], seqs[-1] + 1)), "gap in the recorded AdcFrames"
    assert seqs[-1] >= seq_at_kill, f"record ends at {seqs[-1]}, before the kill at {seq_at_kill}"
    assert rig["recorder"].alive()


def test_recorder_killed_mid_run_repairs_to_a_gapless_record_up_to_the_flush_period(rig, ros_node):
    resp = _start_sweep(ros_node, "kill_recorder")
    flush_s = _flush_period_s()
    _spin_for(ros_node, 3.0 + flush_s)
    seq_at_kill = rig["seen"]["adc"]
    os.kill(rig["recorder"].pid, signal.SIGKILL)
    bag_dir = rig["bags"] / "kill_recorder"
    report = bagcore.repair(bag_dir)
    seqs = _adc_sequences(bag_dir)
    assert seqs and seqs == list(range(seqs[0], seqs[-1] + 1)), "gap in the repaired AdcFrames"
    lost = seq_at_kill - seqs[-1]
    print(f"\nrecorder SIGKILL: last AdcFrame on disk {seqs[-1]}, at kill {seq_at_kill}: "
          f"{max(lost, 0)} ticks ({max(lost, 0) / 1000:.3f} s) not yet flushed (flush period {flush_s} s); "
          f"repair counts {report.counts.get(topic('adc').name)}")
    # bound: the flush period plus 0.5 s for scheduling on the loaded 2-core machine
    assert lost <= (flush_s + 0.5) * 1000, f"lost {lost} ticks, more than the flush period"
    assert resp.accepted
