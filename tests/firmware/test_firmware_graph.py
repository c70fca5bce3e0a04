"""The real rig_bridge node against the host-built firmware on a pty (issue 19, "Done when").

- The whole rig graph (``real``: rig_bridge in place of the plant) with the firmware
  core behind the pty runs a stepped-sine sweep that identifies the same roll
  response, within noise, as the same graph with the Python fake device.
- Killing the bridge process (SIGKILL: no goodbye frame) → the firmware's own
  watchdog takes both DAC outputs to the zero codes within its 50 ms, seen in the
  firmware's log.
"""
from __future__ import annotations

import importlib.util
import json
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ahis_bringup.graph import graph
from ahis_common.topics import TICK_PERIOD_S
from ahis_rig_bridge.core import framing as fr
from harness import wait_until

pytestmark = [pytest.mark.ros, pytest.mark.solo]

TIMEOUT_S = 120.0
SEED = 5

# The sweep runner and its settings are the bridge whole-graph test's (one definition of that experiment).
_spec = importlib.util.spec_from_file_location(
    "bridge_whole_graph", Path(__file__).resolve().parents[1] / "bridge" / "test_bridge_whole_graph.py")
_whole = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_whole)
# This private copy of that module waits longer for a sweep: the firmware path has one more process
# in the lockstep loop (the analog front end), and a loaded 2-core machine runs it at a few % of real time.
_whole.TIMEOUT_S = 900.0


def _start_firmware(launcher, firmware_build, tmp_path: Path, *fw_args: str):
    link, log, stats = tmp_path / "fw_tty", tmp_path / "fw_log.jsonl", tmp_path / "fw_stats.json"
    proc = launcher.start("firmware", [sys.executable, "-m", "ahis_rig_bridge.analog_front_end", "--firmware",
                                       str(firmware_build.host), "--model", "identified", "--seed", str(SEED), "--",
                                       "--link", str(link), "--log", str(log), "--stats", str(stats), *fw_args],
                          nodes=())
    wait_until(link.exists, TIMEOUT_S, what="the firmware's pty link")
    return proc, link, log, stats


def _events(log: Path) -> list[dict]:
    return [json.loads(ln) for ln in log.read_text().splitlines() if ln.strip()]


@pytest.mark.slow
def test_sweep_through_the_firmware_identifies_the_same_model_as_through_the_fake_device(
        launcher, ros_node, tmp_path, firmware_build, shared_runs):
    missing = _whole._missing()
    if missing:
        pytest.skip(f"graph nodes not installed yet: {', '.join(missing)}")
    from ahis_sysid.core.identify import identify_bag

    # Both in emulated time (lockstep) so the comparison survives a loaded machine, with the bridge
    # set up as in the bridge's whole-graph test (whose fake-device run this compares against).
    # The firmware's own watchdog stays at its 50 ms of device time.
    fw_proc, link, log, stats = _start_firmware(launcher, firmware_build, tmp_path, "--lockstep", "0.5")
    fw_bag = _whole._run_sweep(launcher, ros_node, "real", tmp_path / "bags_firmware",
                               {"rig_bridge": dict(_whole.BRIDGE_LOCKSTEP, device=str(link))})
    fw_stats = json.loads(stats.read_text())
    fw_proc.stop(grace_s=5.0)
    launcher.procs.remove(fw_proc)
    fake_bag = _whole.fake_device_sweep(launcher, ros_node, tmp_path, shared_runs)

    print(f"firmware statistics after its sweep: {fw_stats}")
    assert fw_stats["fault"] == "none" and fw_stats["commands_accepted"] > 0
    assert fw_stats["decoder_crc_errors"] == 0 and fw_stats["commands_stale"] == 0
    channels = ("/rig/disturbance_command.roll_moment_nm", "/sensors/lvdt.roll_angle_rad")
    fw = identify_bag(fw_bag, *channels).table
    fake = identify_bag(fake_bag, *channels).table
    assert list(fw.freq_hz) == pytest.approx(list(fake.freq_hz))
    # Both runs see the same seeded emulator, amplifiers and converters, in emulated time with each
    # sample's commands applied together; what differs is the 30 dB sensor noise's realisation over
    # 4 recorded periods and the firmware's timing: it applies a command from the tick after it
    # arrives (RIG_BRIDGE_PROTOCOL.md §4), one tick later than the lockstep fake device, a phase lag
    # of 360° · f · Ts. Measured: magnitudes within 0.02 %, phases within 0.02° of that lag, under a
    # CPU hog. 3 % and 0.5° leave a wide margin and still catch a second tick of delay (1.4° at 4 Hz).
    one_tick_deg = -360.0 * np.asarray(fw.freq_hz) * TICK_PERIOD_S
    ratio = np.abs(fw.response) / np.abs(fake.response)
    dphase = np.degrees(np.angle(fw.response / fake.response))
    for f, a, b, q, d in zip(fw.freq_hz, np.abs(fw.response), np.abs(fake.response), ratio, dphase):
        print(f"w->roll at {f:.2f} Hz: |H| firmware {a:.5g}, fake device {b:.5g}, ratio {q:.4f}, "
              f"phase diff {d:+.2f} deg (one tick: {-360.0 * f * TICK_PERIOD_S:+.2f} deg)")
    assert np.all(np.abs(ratio - 1.0) < 0.03), f"magnitude ratio firmware/fake device {ratio}"
    assert np.all(np.abs(dphase - one_tick_deg) < 0.5), f"phase difference firmware - fake device {dphase} deg"


def test_killing_the_bridge_zeroes_the_firmware_outputs_within_its_watchdog(
        launcher, ros_node, tmp_path, firmware_build):
    from ahis_common.ros import publisher, subscription
    from ahis_common.topics import topic

    # Realtime, as on the board: the watchdog runs on the device's clock. The sample-age gate is
    # widened because this test's commands cross two ROS hops on a loaded machine (hundreds of ms);
    # what is under test here is the watchdog.
    _proc, link, log, stats = _start_firmware(launcher, firmware_build, tmp_path, "--max-command-lag", "5000")
    spec = next(s for s in graph("real") if s.name == "rig_bridge")
    bridge = launcher.node(spec, device=str(link), link_timeout_s=5.0, command_timeout_s=2.0)
    launcher.wait_ready(["rig_bridge"])

    latest = {"seq": None}
    sub = subscription(ros_node, "adc", lambda m: latest.__setitem__("seq", int(m.sequence)))
    pub_motor, pub_dist = publisher(ros_node, "motor_command"), publisher(ros_node, "disturbance_command")
    motor_msg, dist_msg = topic("motor_command").msg_class(), topic("disturbance_command").msg_class()
    motor_msg.motor_speed_rad_s, dist_msg.roll_moment_nm = 20.0, 300.0   # well inside the limits
    zero = json.loads(stats.read_text()) if stats.exists() else None

    def command_for(seconds: float | None, until=None) -> None:
        end = time.monotonic() + (seconds if seconds is not None else TIMEOUT_S)
        import rclpy
        while time.monotonic() < end:
            rclpy.spin_once(ros_node, timeout_sec=0.005)
            if latest["seq"] is not None:
                motor_msg.sequence = dist_msg.sequence = latest["seq"]
                pub_motor.publish(motor_msg)
                pub_dist.publish(dist_msg)
            if until is not None and until():
                return
        assert until is None, "the firmware never applied the commands"

    def driven() -> bool:
        st = json.loads(stats.read_text()) if stats.exists() else {}
        return bool(st.get("motor_enabled")) and st["motor_dac"] != st["motor_zero_code"] \
            and st["disturbance_dac"] != st["disturbance_zero_code"]

    command_for(None, until=driven)
    command_for(1.0)                            # a second of steady commanding through the bridge
    assert bridge.alive()
    os.kill(bridge.pid, signal.SIGKILL)
    kill_ns = time.time_ns()
    ros_node.destroy_subscription(sub)

    def last_drive_and_stop() -> tuple[dict, dict] | None:
        """The last output-state change to 'driven' and the watchdog's stop after it (the firmware's log)."""
        events = [e for e in _events(log) if e["event"] == "outputs"]
        driven = [e for e in events if e["motor_enabled"]]
        if not driven:
            return None
        stops = [e for e in events if e["watchdog"] and e["tick"] > driven[-1]["tick"]]
        return (driven[-1], stops[0]) if stops else None

    wait_until(lambda: last_drive_and_stop() is not None, 30.0, what="the firmware's watchdog event after the kill")
    before, after = last_drive_and_stop()
    assert before["wall_ns"] < kill_ns, "the firmware was not driven when the bridge died"
    st = json.loads(stats.read_text())
    assert (after["motor_dac"], after["disturbance_dac"]) == (st["motor_zero_code"], st["disturbance_zero_code"])
    assert after["flags"] & fr.DEV_FLAG_COMMAND_WATCHDOG and not after["motor_enabled"]
    age_ms = (after["t_us"] - after["last_command_t_us"]) / 1e3
    print(f"firmware outputs at zero {age_ms:.1f} ms (device clock) after the last command arrived, "
          f"{(after['wall_ns'] - kill_ns) / 1e6:.1f} ms (wall) after the SIGKILL; "
          f"{after['overruns'] - after['last_command_overruns']} late ticks meanwhile; load {os.getloadavg()}")
    # The firmware's bound is on its own clock: zero no later than 50 ms after the last valid command.
    # The simulated timer can run late on a loaded host (counted as overruns); then the late ticks add.
    if after["overruns"] == after["last_command_overruns"]:
        assert age_ms <= fr.DEVICE_WATCHDOG_S * 1e3
    else:
        assert age_ms <= fr.DEVICE_WATCHDOG_S * 1e3 + 1000.0
    # ...and they stay there: nothing reaches the board any more.
    time.sleep(0.3)
    st = json.loads(stats.read_text())
    assert st["watchdog"] and st["motor_dac"] == st["motor_zero_code"]
    assert zero is None or zero["fault"] == "none"


def test_a_board_limit_fault_is_latched_by_the_firmware_and_reported_by_the_bridge(
        launcher, ros_node, tmp_path, firmware_build):
    """Host and board disagree about the drive amplifier: the board's own limit catches it."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticStatus

    from ahis_common.limits import MAX_MOTOR_SPEED_RAD_S
    from ahis_common.ros import publisher, subscription
    from ahis_common.topics import topic
    from ahis_rig_bridge.fake_device import default_config_path

    # The host believes the drive amplifier has gain 0.3 (the board was built for 0.25): its
    # full-speed code, 4095, is past the board's limit code 3754 for MAX_MOTOR_SPEED_RAD_S.
    text = default_config_path().read_text()
    wrong = text.replace("motor_drive:\n      gain: 0.25", "motor_drive:\n      gain: 0.3")
    assert wrong != text
    config = tmp_path / "rig_bridge_wrong_gain.yaml"
    config.write_text(wrong)
    _proc, link, log, stats = _start_firmware(launcher, firmware_build, tmp_path, "--max-command-lag", "5000")
    spec = next(s for s in graph("real") if s.name == "rig_bridge")
    launcher.node(spec, params_file=config, device=str(link), link_timeout_s=5.0, command_timeout_s=2.0)
    launcher.wait_ready(["rig_bridge"])

    seen = {"seq": None, "diag": {}, "level": None, "message": ""}

    def on_diag(msg) -> None:
        for st in msg.status:
            if st.name == "rig_bridge: link":
                seen["diag"] = {kv.key: kv.value for kv in st.values}
                seen["level"], seen["message"] = st.level, st.message

    subs = [subscription(ros_node, "adc", lambda m: seen.__setitem__("seq", int(m.sequence))),
            subscription(ros_node, "diagnostics", on_diag)]
    pub = publisher(ros_node, "motor_command")
    msg = topic("motor_command").msg_class()
    msg.motor_speed_rad_s = MAX_MOTOR_SPEED_RAD_S          # at the host's limit: the host's gate passes it
    deadline = time.monotonic() + TIMEOUT_S
    while seen["diag"].get("device_fault_latched") != "true":
        assert time.monotonic() < deadline, f"no device fault on /diagnostics: {seen['diag']}"
        rclpy.spin_once(ros_node, timeout_sec=0.005)
        if seen["seq"] is not None:
            msg.sequence = seen["seq"]
            pub.publish(msg)
    for s in subs:
        ros_node.destroy_subscription(s)
    assert seen["level"] == DiagnosticStatus.ERROR and "DEVICE FAULT LATCHED" in seen["message"]
    # The firmware rewrites its statistics file every 100 ms; the bridge reports the fault from the
    # very next ADC frame, so the file can still hold the state from before the fault.
    wait_until(lambda: json.loads(stats.read_text())["fault"] != "none", TIMEOUT_S,
               what="the fault in the firmware's statistics file")
    st = json.loads(stats.read_text())
    assert st["fault"] == "motor_limit"
    assert st["motor_dac"] == st["motor_zero_code"] and st["disturbance_dac"] == st["disturbance_zero_code"]
    faults = [e for e in _events(log) if e["event"] == "outputs" and e["fault"] != "none"]
    assert faults and faults[0]["motor_dac"] == st["motor_zero_code"]


def test_ahis_up_graph_real_runs_the_bridge_on_the_firmwares_pty(launcher, ros_env, tmp_path, firmware_build):
    """The documented command line: ``bin/ahis up --graph real -p rig_bridge.device=<the firmware's pty>``."""
    import subprocess
    ahis = Path(__file__).resolve().parents[2] / "bin" / "ahis"
    _proc, link, log, stats = _start_firmware(launcher, firmware_build, tmp_path)
    env = dict(ros_env, AHIS_RUN_DIR=str(tmp_path / "run"))
    env.pop("AHIS_DOMAIN_ID", None)

    def run(*args: str):
        return subprocess.run([str(ahis), *args], capture_output=True, text=True, env=env, timeout=300)

    up = run("up", "--graph", "real", "-p", f"rig_bridge.device={link}", "--timeout", "120")
    try:
        assert up.returncode == 0, up.stdout + up.stderr
        out = run("status", "--json").stdout
        # Fast DDS may print a transport error line on stdout before the JSON on a loaded machine.
        status = json.loads(out[out.index("\n{") + 1:] if not out.startswith("{") else out)
        assert "rig_bridge" in {n for p in status["processes"] for n in p["nodes"]}
        bridge_log = Path(next(p["log"] for p in status["processes"] if "rig_bridge" in p["nodes"]))
        wait_until(lambda: "frames flowing" in bridge_log.read_text(), 120, what="the bridge's 'frames flowing'")
        # The graph's compensator answers through the bridge: the firmware takes its command frames.
        wait_until(lambda: stats.exists() and json.loads(stats.read_text())["commands_accepted"] > 100, 120,
                   what="command frames accepted by the firmware")
        st = json.loads(stats.read_text())
        assert st["fault"] == "none" and st["decoder_crc_errors"] == 0
    finally:
        down = run("down")
    assert down.returncode == 0
