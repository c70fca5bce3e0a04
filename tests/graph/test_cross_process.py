"""A custom message and a service call cross real process boundaries over DDS."""
from __future__ import annotations

import os

import pytest
import rclpy

from ahis_bringup.graphcheck import wait_for_publishers
from ahis_common.ros import call_service, subscription
from ahis_common.topics import service as service_of, topic
from conftest import HELPERS
from timeouts import DISCOVERY_S

pytestmark = pytest.mark.ros


def test_custom_message_crosses_processes_in_order(launcher, ros_node):
    proc = launcher.python("talker", HELPERS / "talker.py")
    launcher.wait_ready(["talker"])
    assert wait_for_publishers(ros_node, topic("adc").name, timeout_s=DISCOVERY_S)
    received = []
    sub = subscription(ros_node, "adc", received.append)
    try:
        while len(received) < 20:
            rclpy.spin_once(ros_node, timeout_sec=0.5)
            assert proc.alive(), launcher.logs()
    finally:
        ros_node.destroy_subscription(sub)
    assert type(received[0]).__name__ == "AdcFrame"
    seqs = [m.sequence for m in received]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), "reliable stream lost or reordered samples"
    assert received[-1].lvdt_left_v == pytest.approx(0.001 * seqs[-1])


def test_service_answered_across_processes(launcher, ros_node):
    launcher.python("mode_server", HELPERS / "mode_server.py")
    launcher.wait_ready(["mode_server"])
    _name, srv = service_of("set_mode")
    ok = call_service(ros_node, "set_mode", srv.Request(mode="lqg"))
    assert ok.success and ok.mode == "lqg"
    bad = call_service(ros_node, "set_mode", srv.Request(mode="warp"))
    assert not bad.success and "unknown mode" in bad.message and bad.mode == "lqg"


def test_isolated_domain_is_not_the_default(ros_env):
    assert ros_env["ROS_DOMAIN_ID"] != "42"
    assert ros_env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert os.environ["ROS_DOMAIN_ID"] == ros_env["ROS_DOMAIN_ID"]
