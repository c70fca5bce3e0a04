"""The composed real-rig loop in real time keeps up with its device (issue 14).

The rig bridge's I/O thread runs the whole composed loop for each frame it reads (sensors,
compensator, the command frame back). Against the real-time fake device, with the safety
monitor and the recorder beside it as in ``ahis up --graph real``, every frame the device
writes must be read: a bridge that falls behind builds a backlog in the tty, and once its
buffer is full the device drops frames and the bag's /rig/adc sequence has gaps. A sample gap
test, not a timing assertion: how late frames are read is the benchmark's to measure
(``ahis bench loop --graph real``: ``device_to_bridge_us``, ``backlog_fraction``); over this
test's few seconds the backlog the bridge once built (0.7 s, at normal scheduling) does not
show reliably, so it is printed, not asserted.
"""
from __future__ import annotations

import json
import time

import pytest
import rclpy

from ahis_bringup.bench import bag_sample_counts
from ahis_bringup.procs import executable_path
from ahis_common.ros import call_service, subscription
from ahis_common.topics import service
from harness import arm_compensator, wait_until
from timeouts import DISCOVERY_S, NODE_READY_S, SERVICE_CALL_S

pytestmark = [pytest.mark.ros, pytest.mark.solo]

NODES = ("rig_bridge", "lvdt_sensor", "pressure_sensor", "roll_actuator", "compensator", "safety_monitor", "recorder")
STREAMS = ("/rig/adc", "/sensors/lvdt", "/sensors/pressure")
"""What every frame read gives. Not the motor command: the compensator leaves a reading older
than MAX_READING_AGE_NS unanswered by design, and the fake device (a normal-priority process)
sometimes writes frames that late on a loaded machine (CI: 5 of 4 837 commands)."""
RECORD_S = 4.0


def _spin(node, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)


def test_composed_realtime_bridge_loop_reads_every_frame_the_device_writes(launcher, ros_node, tmp_path):
    link, stats = tmp_path / "rig_tty", tmp_path / "device.json"
    launcher.start("fake_device", [str(executable_path("ahis_rig_bridge", "fake_device")), "--link", str(link),
                                   "--model", "identified", "--stats", str(stats)], nodes=())
    wait_until(link.exists, DISCOVERY_S, what="the fake device's pty link")
    procs = launcher.graph(NODES, "composed", "real", {"rig_bridge": {"device": str(link)},
                                                       "recorder": {"bag_root": str(tmp_path / "bags")}})
    assert procs["rig_bridge"] is procs["compensator"], "composed: the bridge and the loop in one process"
    launcher.wait_ready(list(NODES), timeout_s=NODE_READY_S)
    r = call_service(ros_node, "set_mode", service("set_mode")[1].Request(mode="lqg", preset="moderate"),
                     timeout_s=SERVICE_CALL_S)
    assert r.success, r.message
    r = arm_compensator(ros_node)
    assert r.success, r.message
    status: list = []
    sub = subscription(ros_node, "controller_status", status.append)
    wait_until(lambda: status, DISCOVERY_S, lambda: _spin(ros_node, 0.05), "the compensator's status")
    first = status[-1]
    dropped_before = json.loads(stats.read_text())["frames_dropped_tx"]
    rec = call_service(ros_node, "record_start", service("record_start")[1].Request(name="bridge_realtime"),
                       timeout_s=SERVICE_CALL_S)
    assert rec.success, rec.message
    _spin(ros_node, RECORD_S)
    stop = call_service(ros_node, "record_stop", service("record_stop")[1].Request(), timeout_s=SERVICE_CALL_S)
    assert stop.success, stop.message
    last = status[-1]
    ros_node.destroy_subscription(sub)
    device = json.loads(stats.read_text())
    counts = bag_sample_counts(stop.bag_path or rec.bag_path, STREAMS)
    readings = last.last_sequence - first.last_sequence
    backlog = last.backlog_readings - first.backlog_readings
    print("\n" + ", ".join(f"{k}: {n}/{span}" for k, (n, span) in counts.streams.items()) +
          f"; device: {device['frames_sent']} sent, {device['frames_dropped_tx']} dropped (tty full); "
          f"compensator: {backlog} of {readings} readings not answered")
    assert readings > 0.8 * RECORD_S * 1000
    # 0.8 of the recorded seconds' frames: the recording's own start and stop take part of the window
    assert counts.streams["/rig/adc"][1] > 0.8 * RECORD_S * 1000, counts.streams
    assert device["frames_dropped_tx"] == dropped_before, "the device's tty filled: the bridge fell behind"
    for name in STREAMS:
        recorded, span = counts.streams[name]
        assert recorded == span, f"{name}: {span - recorded} of {span} samples missing"
