"""The compensator node as a real process: command sequence, services, bad input."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest
import rclpy

from ahis_bringup.graph import COMPENSATOR_WITHOUT_MONITOR
from ahis_common.ros import call_service, publisher, stamp_from_ns, subscription
from ahis_common.topics import service as service_of, topic
from ahis_lqg.core import compensator as core
from ahis_lqg.core import compfile, presets
from ahis_msgs.msg import LvdtReading
from harness import wait_until
from timeouts import DISCOVERY_S, SERVICE_CALL_S

pytestmark = pytest.mark.ros
TS = 1e-3


class Rig:
    """The test process plays sensor and plant: one reading out, waits for the answering command."""

    def __init__(self, node):
        self.node = node
        self.pub = publisher(node, "lvdt")
        self.commands = {}
        self.status = []
        self.subs = [subscription(node, "motor_command", lambda m: self.commands.__setitem__(m.sequence, m)),
                     subscription(node, "controller_status", self.status.append)]

    def step(self, seq: int, roll_rad: float, valid: bool = True, timeout_s: float = 20.0):
        msg = LvdtReading(sequence=seq, roll_angle_rad=roll_rad, valid=valid)
        msg.header.stamp = stamp_from_ns(int(seq * 1e6))  # lockstep-like stamps k·Ts
        self.commands.pop(seq, None)
        self.pub.publish(msg)
        deadline = self.node.get_clock().now().nanoseconds + timeout_s * 1e9
        while seq not in self.commands:
            rclpy.spin_once(self.node, timeout_sec=0.05)
            assert self.node.get_clock().now().nanoseconds < deadline, f"no command for reading {seq}"
        return self.commands[seq]

    def close(self):
        for s in self.subs:
            self.node.destroy_subscription(s)
        self.node.destroy_publisher(self.pub)


def start(launcher, ros_node, **params):
    # the test plays sensor and plant but not the safety monitor (tests/safety/test_monitor_loss.py does)
    launcher.node("compensator", **{**COMPENSATOR_WITHOUT_MONITOR, **params})
    launcher.wait_ready(["compensator"])
    rig = Rig(ros_node)
    # each of the test's endpoints matches on its own: a reading sent before its writer matched,
    # or a command sent before the test's reader matched, is lost (volatile durability)
    wait_until(lambda: rig.pub.get_subscription_count() >= 1 and all(s.get_publisher_count() >= 1 for s in rig.subs),
               DISCOVERY_S, lambda: rclpy.spin_once(ros_node, timeout_sec=0.05),
               lambda: f"the test's endpoints to match the compensator's\n{launcher.logs()}")
    return rig


def mode(ros_node, m, preset=""):
    _n, srv = service_of("set_mode")
    return call_service(ros_node, "set_mode", srv.Request(mode=m, preset=preset), timeout_s=SERVICE_CALL_S)


def arm(ros_node, on=True):
    _n, srv = service_of("arm")
    return call_service(ros_node, "arm", srv.Request(data=on), timeout_s=SERVICE_CALL_S)


def test_node_command_sequence_equals_the_offline_core_simulation(launcher, ros_node):
    rig = start(launcher, ros_node)
    try:
        assert mode(ros_node, "lqg", "aggressive").success
        assert arm(ros_node).success
        rng = np.random.default_rng(7)
        k = np.arange(600)
        roll = 2e-3 * np.sin(2 * np.pi * 2.1 * k * TS) + rng.normal(0, 3e-4, k.size)
        roll[300] = math.nan
        got = np.array([rig.step(int(i), float(r)).motor_speed_rad_s for i, r in zip(k, roll)])
    finally:
        rig.close()
    law, _ = core.lqg_law_for("aggressive", TS)
    comp = core.build(compfile_free_cfg(), TS, law)
    comp.set_mode("lqg")
    comp.arm(True)
    expected = core.simulate(comp, roll)
    assert got[300] == 0.0
    # same arithmetic in both processes; 1e-12 is the figure (rad/s)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    assert np.max(np.abs(got)) > 1.0, "the loop did act"


def compfile_free_cfg():
    """The node's shipped configuration, as the node reads it."""
    from ahis_common.paramfile import load_parameters
    from ahis_bringup.procs import share_dir
    from ahis_lqg.nodes.compensator import SCHEMA
    return load_parameters(share_dir("ahis_lqg") / "config" / "compensator.yaml", SCHEMA, section="compensator")


def test_unknown_mode_and_preset_are_refused_and_nothing_changes(launcher, ros_node):
    rig = start(launcher, ros_node)
    try:
        assert mode(ros_node, "lqg", "moderate").success
        bad = mode(ros_node, "warp")
        assert not bad.success and "unknown mode" in bad.message and bad.mode == "lqg"
        bad = mode(ros_node, "lqg", "wild")
        assert not bad.success and "unknown preset" in bad.message and bad.preset == "moderate"
        phys = mode(ros_node, "lqg", "physical_lqr")
        assert not phys.success and "displacement" in phys.message
    finally:
        rig.close()


def test_bad_parameter_file_is_rejected_and_nan_reading_gives_zero_counted(launcher, ros_node, tmp_path):
    d = presets.preset_design("moderate")
    d.K = -d.K
    bad = compfile.write(d, tmp_path / "unstable.yaml")
    rig = start(launcher, ros_node)
    try:
        r = mode(ros_node, "lqg", str(bad))
        assert not r.success and "unstable" in r.message and r.mode == "passive"
        good = compfile.write(presets.preset_design("moderate"), tmp_path / "good.yaml")
        assert mode(ros_node, "lqg", str(good)).success
        assert arm(ros_node).success
        for i in range(5):
            rig.step(i, 1e-3)
        cmd = rig.step(5, math.nan)
        assert cmd.motor_speed_rad_s == 0.0
        rig.step(6, float("nan"), valid=False)
        deadline = 200
        while not any(s.nan_measurements == 2 for s in rig.status) and deadline:
            rclpy.spin_once(ros_node, timeout_sec=0.05)
            deadline -= 1
        assert any(s.nan_measurements == 2 and s.armed for s in rig.status)
    finally:
        rig.close()


def test_node_started_with_a_bad_file_stays_passive_and_refuses_to_arm(launcher, ros_node, tmp_path):
    path = compfile.write(presets.preset_design("moderate"), tmp_path / "nan.yaml")
    lines = path.read_text().splitlines()
    i = lines.index("  K:")
    lines[i + 1] = "  - - .nan"
    path.write_text("\n".join(lines) + "\n")
    cfg = tmp_path / "compensator.yaml"
    cfg.write_text(f"compensator:\n  ros__parameters:\n    mode: lqg\n    preset: {path}\n")
    rig = start(launcher, ros_node, params_file=cfg)
    try:
        cmd = rig.step(0, 5e-3)
        assert cmd.motor_speed_rad_s == 0.0
        r = arm(ros_node)
        assert not r.success and "rejected" in r.message
    finally:
        rig.close()


def test_passive_mode_passes_the_excitation_and_reports_it(launcher, ros_node):
    rig = start(launcher, ros_node)
    try:
        rig.step(0, 0.0)
        _n, srv = service_of("set_excitation")
        r = call_service(ros_node, "set_excitation",
                         srv.Request(profile="sine", amplitude=5.0, frequency_hz=10.0), timeout_s=SERVICE_CALL_S)
        assert r.success, r.message
        assert r.start_sequence == 1
        cmds = [rig.step(k, 1e-3) for k in range(1, 40)]
        t = (np.arange(1, 40) - 1) * TS
        np.testing.assert_allclose([c.excitation_rad_s for c in cmds], 5.0 * np.sin(2 * np.pi * 10.0 * t), atol=1e-9)
        np.testing.assert_allclose([c.motor_speed_rad_s for c in cmds], [c.excitation_rad_s for c in cmds], atol=1e-12)
        too_big = call_service(ros_node, "set_excitation",
                               srv.Request(profile="sine", amplitude=1e4, frequency_hz=1.0), timeout_s=SERVICE_CALL_S)
        assert not too_big.success and "limit" in too_big.message
    finally:
        rig.close()


def test_the_status_comes_with_the_stream_and_from_the_timer_when_the_stream_is_silent(launcher, ros_node):
    """With readings flowing, the node's stream handler publishes the status after every
    ``status_rate_hz``·Ts-th answered reading (in the composed layout: the tick thread, not an
    executor callback the tick would wait for); with the stream silent the timer goes on."""
    rate_hz = compfile_free_cfg()["status_rate_hz"]
    every = round(1.0 / (rate_hz * TS))
    rig = start(launcher, ros_node)
    try:
        n = 5 * every
        for k in range(n):
            rig.step(k, 0.0)
        stream_statuses = set(range(every - 1, n, every))     # sequence of the every-th reading, and so on
        wait_until(lambda: stream_statuses <= {s.last_sequence for s in rig.status}, DISCOVERY_S,
                   lambda: rclpy.spin_once(ros_node, timeout_sec=0.05),
                   lambda: f"statuses for readings {sorted(stream_statuses)}; got "
                           f"{sorted({s.last_sequence for s in rig.status})}")
        before = len(rig.status)
        wait_until(lambda: len(rig.status) >= before + 3, 30 * every * TS + DISCOVERY_S,
                   lambda: rclpy.spin_once(ros_node, timeout_sec=0.05), "statuses from the timer")
        assert all(s.last_sequence == n - 1 for s in rig.status[before:])
    finally:
        rig.close()


def test_missing_readings_raise_the_stale_flag(launcher, ros_node):
    rig = start(launcher, ros_node)
    try:
        rig.step(0, 0.0)
        rig.step(5, 0.0)   # 4 readings missing
        deadline = 400
        while not any(s.stale_measurement and s.missed_samples == 4 for s in rig.status) and deadline:
            rclpy.spin_once(ros_node, timeout_sec=0.05)
            deadline -= 1
        assert any(s.stale_measurement and s.missed_samples == 4 for s in rig.status)
        refused = arm(ros_node)
        assert not refused.success and "stale" in refused.message
        # the refusal says how long the reading has been missing, against the watchdog (0.05 s default)
        age = re.search(r"no roll measurement for (\d+) ms, more than the 50 ms watchdog", refused.message)
        assert age and int(age.group(1)) > 50, refused.message
    finally:
        rig.close()


def test_arming_is_refused_while_the_readings_arrive_too_old_to_answer(launcher, ros_node):
    # a real-time process behind its stream from the start: readings are taken by the estimator
    # and none is answered, so an armed loop would send no command; arming says so, not "armed"
    import time
    from ahis_lqg.nodes.compensator import MAX_READING_AGE_NS
    # a watchdog longer than this test: the last arm comes one fresh reading after the others, and
    # a loaded machine can take longer than the 50 ms default between them (stale is another test's)
    rig = start(launcher, ros_node, watchdog_s=30.0)
    try:
        assert mode(ros_node, "lqg", "moderate").success
        old = LvdtReading(sequence=1, roll_angle_rad=1e-3, valid=True)
        old.header.stamp = stamp_from_ns(time.time_ns() - 2 * MAX_READING_AGE_NS)
        rig.pub.publish(old)
        for _ in range(200):
            rclpy.spin_once(ros_node, timeout_sec=0.05)
            if any(s.backlog_readings >= 1 for s in rig.status):
                break
        assert any(s.backlog_readings >= 1 for s in rig.status), "the old reading was not taken"
        assert 1 not in rig.commands                      # not answered
        refused = arm(ros_node)
        assert not refused.success and "behind the stream" in refused.message, refused.message
        fresh = LvdtReading(sequence=2, roll_angle_rad=1e-3, valid=True)
        fresh.header.stamp = stamp_from_ns(time.time_ns())
        rig.pub.publish(fresh)
        for _ in range(200):
            rclpy.spin_once(ros_node, timeout_sec=0.05)
            if 2 in rig.commands:
                break
        assert 2 in rig.commands                           # answered: caught up
        assert arm(ros_node).success
    finally:
        rig.close()
