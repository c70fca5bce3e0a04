"""ahis_common.ros in-process delivery (the composed layout's path through the container).

One process, one context, real rclpy nodes: a publisher made by ``publisher()`` after
``enable_in_process()`` delivers synchronously, in the publisher's thread, to in-process
subscribers (once, not again from DDS), and still publishes to DDS for a reader in
another context (standing in for an outside process).
"""
from __future__ import annotations

import threading
import time

import pytest

pytestmark = pytest.mark.ros


@pytest.fixture
def contexts(two_contexts):
    from ahis_common import ros
    inside, outside = two_contexts
    bus = ros.enable_in_process(inside)
    yield inside, outside, bus
    ros._BUSES.pop(id(inside), None)


def test_in_process_delivery_is_synchronous_single_and_also_reaches_dds(contexts):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from ahis_common.ros import publisher, subscription
    from ahis_msgs.msg import LvdtReading
    inside, outside, bus = contexts
    consumer = rclpy.create_node("consumer", context=inside)
    producer = rclpy.create_node("producer", context=inside)
    observer = rclpy.create_node("observer", context=outside)
    got: list[tuple[int, str]] = []
    # subscribed before the publisher exists: a DDS subscription first, dropped by seal()
    subscription(consumer, "lvdt", lambda m: got.append((m.sequence, threading.current_thread().name)))
    pub = publisher(producer, "lvdt")
    late: list[int] = []
    assert subscription(consumer, "lvdt", lambda m: late.append(m.sequence)) is None  # publisher known: no DDS
    bus.seal()
    seen_outside: list[int] = []
    subscription(observer, "lvdt", lambda m: seen_outside.append(m.sequence))
    ex_in = SingleThreadedExecutor(context=inside)
    ex_in.add_node(consumer)
    ex_in.add_node(producer)
    ex_out = SingleThreadedExecutor(context=outside)
    ex_out.add_node(observer)
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        ex_out.spin_once(timeout_sec=0.05)
    assert pub.get_subscription_count() == 1, "only the outside reader is a DDS subscriber"
    for k in range(50):
        pub.publish(LvdtReading(sequence=k))
        assert got[-1] == (k, threading.current_thread().name), "delivered inside publish(), same thread"
    deadline = time.monotonic() + 30
    while len(seen_outside) < 50 and time.monotonic() < deadline:
        ex_out.spin_once(timeout_sec=0.05)
        ex_in.spin_once(timeout_sec=0.0)       # would hand DDS copies to the consumer, if it had any
    assert seen_outside == list(range(50))
    assert [s for s, _ in got] == list(range(50)), "each message once (no second copy from DDS)"
    assert late == list(range(50))
    for n in (consumer, producer, observer):
        n.destroy_node()


def test_a_failing_in_process_subscriber_does_not_reach_the_publisher(contexts):
    import rclpy
    from ahis_common.ros import publisher, subscription
    from ahis_msgs.msg import LvdtReading
    inside, _outside, bus = contexts
    node = rclpy.create_node("both", context=inside)
    pub = publisher(node, "lvdt")
    after: list[int] = []
    subscription(node, "lvdt", lambda m: 1 / 0)
    subscription(node, "lvdt", lambda m: after.append(m.sequence))
    pub.publish(LvdtReading(sequence=7))
    assert after == [7], "later subscribers still get it"
    assert bus.callback_errors == 1
    node.destroy_node()
