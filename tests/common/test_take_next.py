"""``ahis_common.ros.take_next`` beside an executor that also serves the subscription.

The compensator takes the safety statuses queued for it before it judges the monitor's silence,
in a callback of its own executor (tests/safety/test_monitor_loss.py); in the real-time
container that executor is rclpy's EventsExecutor, which had already been told that a message
is ready. What is taken must not be delivered a second time, and the executor must go on.
"""
from __future__ import annotations

import time

import pytest

pytestmark = pytest.mark.ros


@pytest.mark.parametrize("executor", ["events", "single"])
def test_a_message_taken_outside_the_executor_is_not_delivered_again(executor, ros_node):
    import rclpy
    from std_msgs.msg import Int32

    from ahis_common.ros import EXECUTORS, take_next
    node = rclpy.create_node(f"take_next_{executor}", context=ros_node.context)
    ex = EXECUTORS[executor]()
    got: list[int] = []
    sub = node.create_subscription(Int32, "take_next_probe", lambda m: got.append(m.data), 10)
    pub = node.create_publisher(Int32, "take_next_probe", 10)
    try:
        ex.add_node(node)
        assert take_next(sub) is None, "nothing published yet"
        pub.publish(Int32(data=1))
        deadline = time.monotonic() + 10
        taken = None
        while taken is None and time.monotonic() < deadline:   # intra-participant delivery is not instant
            time.sleep(0.01)
            taken = take_next(sub)
        assert taken is not None and taken[0].data == 1
        for _ in range(5):
            ex.spin_once(timeout_sec=0.05)
        assert got == [], "the executor delivered the taken message again"
        pub.publish(Int32(data=2))
        deadline = time.monotonic() + 10
        while not got and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        assert got == [2], "the executor goes on with the next message"
    finally:
        ex.shutdown()
        node.destroy_node()
