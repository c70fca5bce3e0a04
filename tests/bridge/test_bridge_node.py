"""The rig_bridge node (real process) against the fake device (real process, pty): data, faults, unplug, trip."""
from __future__ import annotations

import json
import time

import pytest

from ahis_bringup.graph import graph
from ahis_bringup.procs import executable_path
from harness import wait_until

pytestmark = [pytest.mark.ros, pytest.mark.solo]

TIMEOUT_S = 60.0   # generous: the machine is shared and loaded


class Probe:
    """Test-side view of the graph: AdcFrames, bridge diagnostics, a command publisher."""

    def __init__(self, node):
        from ahis_common.ros import publisher, subscription
        self.node = node
        self.frames: list = []
        self.diag: dict[str, str] = {}
        self.diag_level = None
        self.diag_message = ""
        self.subs = [subscription(node, "adc", self.frames.append),
                     subscription(node, "diagnostics", self._on_diag)]
        self.motor_pub = publisher(node, "motor_command")
        self.safety_pub = publisher(node, "safety_status")
        self.motor_speed = 0.0
        self.timer = node.create_timer(0.01, self._send)

    def _on_diag(self, msg) -> None:
        for st in msg.status:
            if st.name == "rig_bridge: link":
                self.diag = {kv.key: kv.value for kv in st.values}
                self.diag_level, self.diag_message = st.level, st.message

    def _send(self) -> None:
        from ahis_msgs.msg import MotorSpeedCommand
        msg = MotorSpeedCommand()
        msg.sequence = self.frames[-1].sequence if self.frames else 0
        msg.motor_speed_rad_s = self.motor_speed
        self.motor_pub.publish(msg)

    def spin(self) -> None:
        import rclpy
        rclpy.spin_once(self.node, timeout_sec=0.01)

    def close(self) -> None:
        self.node.destroy_timer(self.timer)
        for s in self.subs:
            self.node.destroy_subscription(s)
        self.node.destroy_publisher(self.motor_pub)
        self.node.destroy_publisher(self.safety_pub)


@pytest.fixture
def rig(launcher, ros_node, tmp_path):
    link, ctl, stats = tmp_path / "rig_tty", tmp_path / "rig_ctl", tmp_path / "device.json"
    dev = launcher.start("fake_device", [str(executable_path("ahis_rig_bridge", "fake_device")),
                                         "--link", str(link), "--control", str(ctl), "--stats", str(stats)], nodes=())
    wait_until(lambda: link.exists() and ctl.exists(), TIMEOUT_S, what="fake device's pty link")
    spec = next(s for s in graph("real") if s.name == "rig_bridge")
    bridge = launcher.node(spec, device=str(link))
    probe = Probe(ros_node)

    def control(line: str) -> None:
        with open(ctl, "w") as fh:
            fh.write(line + "\n")

    def device() -> dict:
        try:
            return json.loads(stats.read_text())
        except (OSError, ValueError):
            return {}

    wait_until(lambda: len(probe.frames) > 50, TIMEOUT_S, probe.spin, what="AdcFrames from the bridge")
    yield probe, control, device, bridge, dev
    probe.close()


def test_bridge_publishes_the_device_frames_with_the_device_sequence(rig):
    probe, *_ = rig
    n0 = len(probe.frames)
    wait_until(lambda: len(probe.frames) > n0 + 200, TIMEOUT_S, probe.spin, what="200 more frames")
    seqs = [f.sequence for f in probe.frames]
    assert all(b > a for a, b in zip(seqs, seqs[1:])), "sequence must increase"
    import numpy as np
    recent = probe.frames[-200:]
    # At rest the emulated rig's pressure transducers read the 14 bar working pressure:
    # V = 14/25 + 1.036 (RIG.md §2, §9), the LVDTs 0 V. Tolerance: the mean of 200 samples with
    # the plant's 30 dB sensor noise (σ 6.3 mV pressure, 32 mV LVDT) is within ~4.5 σ/√200
    # (2 mV, 10 mV), plus half a 12-bit count.
    assert np.mean([f.pressure_left_v for f in recent]) == pytest.approx(14 / 25 + 1.036, abs=2e-3)
    assert abs(np.mean([f.lvdt_left_v for f in recent])) < 0.01
    assert all(f.saturated_channels == 0 for f in recent)
    assert recent[-1].header.stamp.sec > 0


def test_corrupted_partial_and_missing_frames_are_rejected_and_counted(rig):
    probe, control, *_ = rig
    wait_until(lambda: "decoder_frames" in probe.diag, TIMEOUT_S, probe.spin, what="bridge diagnostics")
    base = {k: int(probe.diag[f"decoder_{k}"]) for k in ("crc_errors", "partial_frames", "frames_lost")}
    control("corrupt 5")
    control("partial 3")
    control("gap 4")
    wait_until(lambda: int(probe.diag.get("decoder_crc_errors", 0)) >= base["crc_errors"] + 5
               and int(probe.diag.get("decoder_partial_frames", 0)) >= base["partial_frames"] + 3
               and int(probe.diag.get("decoder_frames_lost", 0)) >= base["frames_lost"] + 12,
               TIMEOUT_S, probe.spin, what="the injected faults in the bridge's counters")
    assert int(probe.diag["decoder_crc_errors"]) == base["crc_errors"] + 5
    assert int(probe.diag["decoder_partial_frames"]) == base["partial_frames"] + 3
    # every published frame still is a whole, valid one: sequences strictly increase
    seqs = [f.sequence for f in probe.frames]
    assert all(b > a for a, b in zip(seqs, seqs[1:]))


def test_unplug_stops_safely_and_replug_resumes_data_without_a_restart(rig, ros_node):
    from ahis_common.ros import call_service
    from std_srvs.srv import Trigger
    probe, control, device, bridge, _dev = rig
    probe.motor_speed = 30.0
    wait_until(lambda: abs(device().get("motor_speed_rad_s", 0.0) - 30.0) < 0.5, TIMEOUT_S, probe.spin,
               what="the device applying the commanded motor speed")
    control("unplug")
    wait_until(lambda: probe.diag.get("state") == "lost" or "LINK LOST" in probe.diag_message,
               TIMEOUT_S, probe.spin, what="LINK LOST status")
    from diagnostic_msgs.msg import DiagnosticStatus
    assert probe.diag_level == DiagnosticStatus.ERROR
    assert "zeroed" in probe.diag_message and probe.diag["link_stop_latched"] == "true"
    n_before = len(probe.frames)
    control("replug")
    wait_until(lambda: len(probe.frames) > n_before + 100, TIMEOUT_S, probe.spin, what="frames after re-plug")
    assert bridge.alive(), "the bridge must reconnect without a restart"
    # data flows, commands keep coming, but the motor stays stopped: re-arming is deliberate
    t_end = time.monotonic() + 0.5
    while time.monotonic() < t_end:
        probe.spin()
    assert device().get("motor_speed_rad_s") == 0.0
    assert probe.diag.get("link_stop_latched") == "true"
    resp = call_service(ros_node, "bridge_reset", Trigger.Request(), timeout_s=TIMEOUT_S)
    assert resp.success, resp.message
    wait_until(lambda: abs(device().get("motor_speed_rad_s", 0.0) - 30.0) < 0.5, TIMEOUT_S, probe.spin,
               what="motor speed applied again after the deliberate reset")


def test_tripped_safety_status_and_a_silent_device_both_zero_the_motor(rig):
    from ahis_msgs.msg import SafetyStatus
    probe, control, device, *_ = rig
    probe.motor_speed = -20.0
    wait_until(lambda: abs(device().get("motor_speed_rad_s", 0.0) + 20.0) < 0.5, TIMEOUT_S, probe.spin,
               what="the device applying the commanded motor speed")
    probe.safety_pub.publish(SafetyStatus(tripped=True, level=SafetyStatus.TRIP, trip_reason="test trip"))
    wait_until(lambda: device().get("motor_speed_rad_s") == 0.0, TIMEOUT_S, probe.spin,
               what="zero motor speed after the trip")
    probe.safety_pub.publish(SafetyStatus(tripped=False, level=SafetyStatus.OK))
    wait_until(lambda: abs(device().get("motor_speed_rad_s", 0.0) + 20.0) < 0.5, TIMEOUT_S, probe.spin,
               what="commands followed again once the safety monitor is reset")
    control("mute")            # the device stops streaming but keeps the tty open
    wait_until(lambda: "no valid frame" in probe.diag_message, TIMEOUT_S, probe.spin,
               what="link loss detected by the frame timeout")
    wait_until(lambda: device().get("motor_speed_rad_s") == 0.0, TIMEOUT_S, probe.spin,
               what="zero motor speed after the link loss")


def test_non_finite_commands_are_refused_and_the_bridge_keeps_running(rig):
    probe, _control, device, bridge, _dev = rig
    probe.motor_speed = 10.0
    wait_until(lambda: abs(device().get("motor_speed_rad_s", 0.0) - 10.0) < 0.5, TIMEOUT_S, probe.spin,
               what="the device applying the commanded motor speed")
    probe.motor_speed = float("nan")
    wait_until(lambda: int(probe.diag.get("rejected_commands", 0)) > 10, TIMEOUT_S, probe.spin,
               what="NaN commands counted as rejected")
    # only NaN arrives: the last good value is not renewed, the command watchdog zeros the motor
    wait_until(lambda: device().get("motor_speed_rad_s") == 0.0, TIMEOUT_S, probe.spin,
               what="zero motor speed when only bad commands arrive")
    assert bridge.alive()
    probe.motor_speed = 10.0
    wait_until(lambda: abs(device().get("motor_speed_rad_s", 0.0) - 10.0) < 0.5, TIMEOUT_S, probe.spin,
               what="valid commands followed again")


def test_a_bad_params_file_is_refused_at_start_naming_file_and_line(launcher, tmp_path):
    spec = next(s for s in graph("real") if s.name == "rig_bridge")
    bad = tmp_path / "rig_bridge.yaml"
    bad.write_text(spec.config_path().read_text().replace("command_timeout_s: 0.05", "command_timeout_s: -1"))
    proc = launcher.node(spec, params_file=bad)
    wait_until(lambda: not proc.alive(), TIMEOUT_S, what="the bridge to exit on a bad config")
    assert proc.popen.returncode == 2
    assert f"{bad}:" in proc.output() and "command_timeout_s" in proc.output() and "must be > 0" in proc.output()


def test_a_bad_parameter_is_refused_at_start_with_the_reason(launcher):
    spec = next(s for s in graph("real") if s.name == "rig_bridge")
    proc = launcher.node(spec, stamp_source="sideways")
    wait_until(lambda: not proc.alive(), TIMEOUT_S, what="the bridge to exit on a bad parameter")
    assert proc.popen.returncode == 2
    assert "stamp_source" in proc.output() and "must be one of host, device" in proc.output(), proc.output()
