"""ahis_common.ros.PolledStreams: a node's stream subscriptions taken by a thread of their own.

Real rclpy nodes in two contexts of this process (the writer's stands in for another process):
every message arrives once, in order, in the polling thread and not through any executor; the
private node carries the owner's name and namespace; close() ends the thread and the node.
"""
from __future__ import annotations

import threading
import time

import pytest

pytestmark = pytest.mark.ros


def _seen(node, name_ns: tuple[str, str], present: bool, timeout_s: float = 15.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if (name_ns in node.get_node_names_and_namespaces()) == present:
            return True
        time.sleep(0.05)
    return False


def test_every_message_arrives_once_in_order_in_the_polling_thread(two_contexts):
    import rclpy
    from ahis_common.ros import PolledStreams, publisher
    reader_ctx, writer_ctx = two_contexts
    owner = rclpy.create_node("owner", namespace="/rig_a", context=reader_ctx)
    writer = rclpy.create_node("writer", namespace="/rig_a", context=writer_ctx)
    got: list[tuple[int, str]] = []
    streams = PolledStreams(owner, 0.01)
    streams.subscribe("adc", lambda m: got.append((m.sequence, threading.current_thread().name)))
    assert streams.node.get_fully_qualified_name() == "/rig_a/owner_streams"
    pub = publisher(writer, "adc")
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.02)
    assert pub.get_subscription_count() == 1, "the private node's reader matched the writer in its namespace"
    streams.start()
    msg = pub.msg_type()
    for k in range(300):
        msg.sequence = k
        pub.publish(msg)
        time.sleep(0.001)
    deadline = time.monotonic() + 20
    while len(got) < 300 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _seen(writer, ("owner_streams", "/rig_a"), True), "the private node is in the graph while open"
    streams.close()
    assert [k for k, _ in got] == list(range(300)), "reliable stream, deep history: all, once, in order"
    assert {name for _, name in got} == {"owner-streams"}, "callbacks run in the polling thread"
    assert not streams._thread.is_alive(), "close() ends the thread"
    assert _seen(writer, ("owner_streams", "/rig_a"), False), "close() destroys the private node"
    writer.destroy_node()
    owner.destroy_node()


def test_poll_without_the_thread_takes_what_is_queued_and_returns_the_count(two_contexts):
    import rclpy
    from ahis_common.ros import PolledStreams, publisher
    reader_ctx, writer_ctx = two_contexts
    owner = rclpy.create_node("owner", context=reader_ctx)
    writer = rclpy.create_node("writer", context=writer_ctx)
    got: list[int] = []
    streams = PolledStreams(owner, 1.0)
    streams.subscribe("lvdt", lambda m: got.append(m.sequence))
    pub = publisher(writer, "lvdt")
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.02)
    assert streams.poll() == 0, "nothing published yet"
    msg = pub.msg_type()
    for k in range(20):
        msg.sequence = k
        pub.publish(msg)
    taken = 0
    deadline = time.monotonic() + 20
    while taken < 20 and time.monotonic() < deadline:
        taken += streams.poll()
        time.sleep(0.02)
    assert taken == 20 and got == list(range(20))
    streams.close()   # never started: only the node goes
    writer.destroy_node()
    owner.destroy_node()
