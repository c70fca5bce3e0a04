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


def _matched_writer(writer, key):
    from ahis_common.ros import publisher
    pub = publisher(writer, key)
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.02)
    assert pub.get_subscription_count() == 1
    return pub


def test_every_message_arrives_once_in_order_in_the_polling_thread(two_contexts):
    import rclpy
    from ahis_common.ros import PolledStreams
    reader_ctx, writer_ctx = two_contexts
    owner = rclpy.create_node("owner", namespace="/rig_a", context=reader_ctx)
    writer = rclpy.create_node("writer", namespace="/rig_a", context=writer_ctx)
    got: list[tuple[int, str]] = []
    streams = PolledStreams(owner, 0.01)
    streams.subscribe("adc", lambda m: got.append((m.sequence, threading.current_thread().name)))
    assert streams.node.get_fully_qualified_name() == "/rig_a/owner_streams"
    pub = _matched_writer(writer, "adc")   # the private node's reader matched the writer in its namespace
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
    from ahis_common.ros import PolledStreams
    reader_ctx, writer_ctx = two_contexts
    owner = rclpy.create_node("owner", context=reader_ctx)
    writer = rclpy.create_node("writer", context=writer_ctx)
    got: list[int] = []
    streams = PolledStreams(owner, 1.0)
    streams.subscribe("lvdt", lambda m: got.append(m.sequence))
    pub = _matched_writer(writer, "lvdt")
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


def test_raw_subscriptions_hand_the_serialized_bytes_and_after_poll_follows_each_round(two_contexts):
    """after_poll runs in the polling thread once per round, after the round's messages (a
    watchdog there judges the readings just taken)."""
    import rclpy
    from rclpy.serialization import deserialize_message
    from ahis_common.ros import PolledStreams
    reader_ctx, writer_ctx = two_contexts
    owner = rclpy.create_node("owner", context=reader_ctx)
    writer = rclpy.create_node("writer", context=writer_ctx)
    events: list = []
    streams = PolledStreams(owner, 0.005, after_poll=lambda: events.append(("round", threading.current_thread().name)))
    streams.subscribe("pressure", lambda data: events.append(("msg", data)), raw=True)
    pub = _matched_writer(writer, "pressure")
    streams.start()
    for k in range(50):
        pub.publish(pub.msg_type(sequence=k, differential_pa=float(k)))
        time.sleep(0.001)
    deadline = time.monotonic() + 20
    while sum(e[0] == "msg" for e in events) < 50 and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.05)
    streams.close()
    msgs = [deserialize_message(data, pub.msg_type) for kind, data in events if kind == "msg"]
    assert all(isinstance(data, bytes) for kind, data in events if kind == "msg")
    assert [m.sequence for m in msgs] == list(range(50)) and msgs[7].differential_pa == 7.0
    rounds = [name for kind, name in events if kind == "round"]
    assert len(rounds) > 10 and set(rounds) == {"owner-streams"}
    assert events[-1][0] == "round", "each round's messages come before its after_poll"
    writer.destroy_node()
    owner.destroy_node()


def test_a_callback_that_raises_ends_the_thread_and_stops_the_owner(two_contexts):
    """Outside run_node, 'stops' means the owner's context is shut down (request_shutdown)."""
    import rclpy
    from ahis_common.ros import PolledStreams
    reader_ctx, writer_ctx = two_contexts
    owner = rclpy.create_node("owner", context=reader_ctx)
    writer = rclpy.create_node("writer", context=writer_ctx)

    def refuse(_msg):
        raise RuntimeError("refused (test)")

    streams = PolledStreams(owner, 0.005)
    streams.subscribe("lvdt", refuse)
    pub = _matched_writer(writer, "lvdt")
    streams.start()
    pub.publish(pub.msg_type())
    deadline = time.monotonic() + 20
    while reader_ctx.ok() and time.monotonic() < deadline:
        time.sleep(0.02)
    assert not reader_ctx.ok(), "the owner's context was shut down"
    streams._thread.join(timeout=5)
    assert not streams._thread.is_alive()
    writer.destroy_node()


def test_a_period_that_is_not_positive_is_refused(two_contexts):
    import rclpy
    from ahis_common.ros import PolledStreams
    owner = rclpy.create_node("owner", context=two_contexts[0])
    for period in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="must be > 0 s"):
            PolledStreams(owner, period)
    owner.destroy_node()
