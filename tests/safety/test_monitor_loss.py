"""The compensator without a live safety monitor (compensator.yaml ``safety_timeout_s``).

Real compensator and safety_monitor processes; a helper process plays the sensors (the LVDT
and pressure streams at 1 kHz), so neither node refuses or trips for a stale measurement.

- With no monitor running, arming and an excitation are refused, and the answer says why.
- With one, the compensator arms and its excitation reaches the motor command; SIGKILL the
  monitor and the compensator trips itself: disarmed, excitation stopped, every command after
  the trip exactly zero, the reason in its status.
- A monitor started again clears that trip; the old excitation does not come back on its own,
  and arming works again.
"""
from __future__ import annotations

import os
import signal
import sys
import time

import pytest
import rclpy

from ahis_bringup.graph import graph
from ahis_bringup.graphcheck import wait_for_subscribers
from ahis_common.ros import call_service, subscription
from ahis_common.topics import service, topic
from conftest import HELPERS
from harness import wait_until
from timeouts import DISCOVERY_S, SERVICE_CALL_S

pytestmark = [pytest.mark.ros, pytest.mark.solo]
pytest.importorskip("ahis_lqg.nodes.compensator")
pytest.importorskip("ahis_safety.nodes.safety_monitor")

STALE_TIMEOUT_S = 5.0
EXCITATION_RAD_S = 50.0   # well inside the clamp and every limit: the monitor has nothing to trip on


def _timeout_s() -> float:
    from ahis_lqg.core.compensator import installed_config
    return installed_config()["safety_timeout_s"]


def _arm_until(arm, spin, timeout_s: float, what: str) -> None:
    last = {}

    def armed() -> bool:
        last["r"] = arm()
        return last["r"].success
    wait_until(armed, timeout_s, spin, lambda: f"{what} (last answer: {last['r'].message!r})")


def test_a_lost_safety_monitor_disarms_stops_the_excitation_and_zeroes_the_command(launcher, ros_node):
    timeout_s = _timeout_s()
    assert timeout_s > 0, "the shipped compensator.yaml requires a safety monitor"
    launcher.node("compensator")
    launcher.wait_ready(["compensator"])
    launcher.start("rig_streams", ["env", "RIG_STREAMS_VALID=1", sys.executable, str(HELPERS / "rig_streams.py"),
                                   "120000", "1000", "lvdt,pressure"])
    controller, commands, safety = [], [], []
    subs = [subscription(ros_node, "controller_status", controller.append),
            subscription(ros_node, "motor_command", commands.append),
            subscription(ros_node, "safety_status", safety.append),
            subscription(ros_node, "pressure", lambda _m: None)]   # rig_streams starts once each stream has a reader
    spin = lambda: rclpy.spin_once(ros_node, timeout_sec=0.05)  # noqa: E731
    arm = lambda on=True: call_service(ros_node, "arm", service("arm")[1].Request(data=on),  # noqa: E731
                                       timeout_s=SERVICE_CALL_S)
    excite = lambda: call_service(ros_node, "set_excitation", service("set_excitation")[1].Request(  # noqa: E731
        profile="sine", amplitude=EXCITATION_RAD_S, frequency_hz=2.0), timeout_s=SERVICE_CALL_S)
    try:
        assert wait_for_subscribers(ros_node, topic("lvdt").name, timeout_s=DISCOVERY_S), launcher.logs()
        wait_until(lambda: len(commands) > 100, 60, spin, "the compensator answering the readings")
        time.sleep(timeout_s)
        refused = arm()
        assert not refused.success and "no safety status yet" in refused.message, refused.message
        assert controller and controller[-1].safety_status_age_s == -1.0     # none yet, as its status says
        refused = excite()
        assert not refused.success and "safety monitor" in refused.message, refused.message

        # a stream that reaches a new monitor later than its stale timeout after arming is stale to it:
        # this test is about the monitor's own silence, so its stale timeout is long
        monitor = launcher.node("safety_monitor", stale_timeout_s=STALE_TIMEOUT_S)
        wait_until(lambda: safety, 60, spin, "the safety monitor's status")
        _arm_until(arm, spin, 30, "arming with the monitor running")
        # a status published since the arm (one from before it may still be on its way to the probe)
        wait_until(lambda: controller and controller[-1].armed, 30, spin, "an armed compensator's status")
        assert 0.0 <= controller[-1].safety_status_age_s <= timeout_s
        r = excite()
        assert r.success, r.message
        wait_until(lambda: len(commands) > 200 and abs(commands[-1].motor_speed_rad_s) > 1.0, 30, spin,
                   lambda: f"the excitation in the motor command (last: {commands[-1] if commands else None}, "
                           f"compensator: {controller[-1].message if controller else None!r}, "
                           f"safety: {safety[-1].trip_reason if safety else None!r})")
        assert not safety[-1].tripped, safety[-1].trip_reason

        os.kill(monitor.pid, signal.SIGKILL)
        killed = time.monotonic()
        monitor.popen.wait(timeout=10)
        wait_until(lambda: controller and "safety monitor silent" in controller[-1].message, 30, spin,
                   lambda: f"the compensator to notice (last status: {controller[-1].message if controller else None!r})")
        noticed_s = time.monotonic() - killed
        trip_message = controller[-1].message
        assert controller[-1].safety_status_age_s > timeout_s       # the silence it tripped on, in its status
        assert not controller[-1].armed
        tripped_at = controller[-1].last_sequence
        n = len(commands)
        wait_until(lambda: len(commands) > n + 200, 30, spin, "commands after the trip")
        after = [c.motor_speed_rad_s for c in commands if c.sequence > tripped_at]
        assert after and all(v == 0.0 for v in after), sorted(set(after))[:5]
        assert not arm().success
        print(f"\nmonitor SIGKILL -> compensator tripped after {noticed_s:.2f} s "
              f"(safety_timeout_s {timeout_s:g} s): {trip_message!r}")

        n_status = len(safety)
        launcher.node("safety_monitor", stale_timeout_s=STALE_TIMEOUT_S)
        wait_until(lambda: len(safety) > n_status + 5, 60, spin, "the restarted monitor's status")
        n = len(commands)
        wait_until(lambda: len(commands) > n + 300, 30, spin, "commands after the monitor's return")
        # the trip is cleared, the compensator passive and disarmed: the old excitation must not come back
        assert all(c.motor_speed_rad_s == 0.0 for c in commands[n:]), "the excitation resumed on its own"
        _arm_until(arm, spin, 60, "arming after the monitor's restart")
    finally:
        for s in subs:
            ros_node.destroy_subscription(s)


def test_a_graph_without_a_monitor_arms_only_when_the_compensator_is_told_so(launcher, ros_node):
    """``ahis_bringup.graph.COMPENSATOR_WITHOUT_MONITOR`` is what tests of the loop alone use."""
    from ahis_bringup.graph import COMPENSATOR_WITHOUT_MONITOR
    spec = next(s for s in graph("emulated") if s.name == "compensator")
    launcher.start("compensator", spec.argv(COMPENSATOR_WITHOUT_MONITOR))
    launcher.wait_ready(["compensator"])
    r = call_service(ros_node, "arm", service("arm")[1].Request(data=True), timeout_s=SERVICE_CALL_S)
    assert r.success, r.message
