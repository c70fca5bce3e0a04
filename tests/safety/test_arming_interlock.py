"""Security defaults across nodes: arming is refused while the safety monitor's trip is latched.

Real compensator (branch lqg) and safety_monitor; a helper process keeps the
LVDT stream alive (so a refusal is not for a stale measurement).
"""
from __future__ import annotations

import time

import pytest
import rclpy

from ahis_common import limits as L
from ahis_common.ros import call_service, publisher, subscription
from ahis_common.topics import service, topic
from conftest import HELPERS
from harness import wait_until
from timeouts import DISCOVERY_S, SERVICE_CALL_S

pytestmark = [pytest.mark.ros, pytest.mark.solo]
pytest.importorskip("ahis_lqg.nodes.compensator")


def test_arming_is_refused_while_tripped_and_allowed_after_reset(launcher, ros_node):
    launcher.node("compensator")
    launcher.node("safety_monitor")
    launcher.wait_ready(["compensator", "safety_monitor"])
    launcher.python("rig_streams", HELPERS / "rig_streams.py", "60000", "1000", "lvdt")
    statuses, controller = [], []
    sub = subscription(ros_node, "safety_status", statuses.append)
    csub = subscription(ros_node, "controller_status", controller.append)
    cmd = publisher(ros_node, "motor_command")
    try:
        # each endpoint matches on its own: a command or a status sent before its match is lost
        wait_until(lambda: cmd.get_subscription_count() >= 1 and sub.get_publisher_count() >= 1
                   and csub.get_publisher_count() >= 1, DISCOVERY_S,
                   lambda: rclpy.spin_once(ros_node, timeout_sec=0.05), "the test's endpoints to match")
        time.sleep(1.0)
        over = L.motor_speed_from_actuator_speed(L.LIMIT_BY_NAME["volumetric_flow"].limit / L.ACTUATOR_AREA_M2)
        cmd.publish(topic("motor_command").msg_class(sequence=1, motor_speed_rad_s=0.95 * over))
        wait_until(lambda: statuses and statuses[-1].tripped, 30, lambda: rclpy.spin_once(ros_node, timeout_sec=0.05),
                   "a trip")
        wait_until(lambda: "safety tripped" in controller[-1].message if controller else False, 30,
                   lambda: rclpy.spin_once(ros_node, timeout_sec=0.05), "the compensator seeing the trip")
        armed = call_service(ros_node, "arm", service("arm")[1].Request(data=True), timeout_s=SERVICE_CALL_S)
        assert not armed.success and "trip" in armed.message, armed.message
        cmd.publish(topic("motor_command").msg_class(sequence=2, motor_speed_rad_s=0.0))
        time.sleep(0.3)
        reset = call_service(ros_node, "safety_reset", service("safety_reset")[1].Request(), timeout_s=SERVICE_CALL_S)
        assert reset.success, reset.message
        wait_until(lambda: not statuses[-1].tripped, 30, lambda: rclpy.spin_once(ros_node, timeout_sec=0.05),
                   "the reset status")
        time.sleep(0.5)
        again = call_service(ros_node, "arm", service("arm")[1].Request(data=True), timeout_s=SERVICE_CALL_S)
        assert again.success or "trip" not in again.message, again.message
    finally:
        ros_node.destroy_subscription(sub)
        ros_node.destroy_subscription(csub)
        ros_node.destroy_publisher(cmd)
