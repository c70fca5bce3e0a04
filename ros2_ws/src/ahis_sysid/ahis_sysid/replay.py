"""Replay of a bag on ROS: every message republished as its recorded CDR bytes, at its recorded time.

The bag is read with :meth:`ahis_sysid.bag.BagReader.messages` (log-time order);
each topic gets a publisher of its recorded type with the QoS of
``ahis_common.topics`` (the topic's own definition; reliable, depth 200 for
unknown topics), and ``Publisher.publish(bytes)`` sends the bytes unchanged
(rclpy's raw publishing), so nothing is decoded or re-encoded. Message k is
sent at wall time t₀ + (log_time_k − log_time_0)/rate.
"""
from __future__ import annotations

import importlib
import math
import sys
import time
from pathlib import Path
from typing import Iterable, Optional

from ahis_sysid.bag import BagError, BagReader


def _msg_class(type_name: str):
    pkg, _, name = type_name.replace("/msg/", "/").partition("/")
    try:
        return getattr(importlib.import_module(f"{pkg}.msg"), name)
    except (ImportError, AttributeError):
        raise BagError(f"message type {type_name} is not available in this environment "
                       f"(is the package {pkg} built and sourced?)") from None


def replay_bag(bag: str | Path, *, rate: float = 1.0, topics: Optional[Iterable[str]] = None,
               wait_for_subscribers_s: float = 0.0, quiet: bool = False, namespace: str = "/",
               clock_hz: float = 0.0) -> int:
    """Publish the bag's messages with their recorded timing (the graph's topics in ``namespace``);
    returns the number published.

    ``clock_hz`` > 0: also publish /clock (rosgraph_msgs/Clock) at that rate of bag time, holding
    the bag's log time, as ``ros2 bag play --clock`` does: nodes with ``use_sim_time`` then run in
    the recorded experiment's time (a lockstep bag's log times are its emulated time), at ``rate``.
    """
    if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
        raise BagError(f"--rate must be a positive number, not {rate!r}")
    if not (math.isfinite(clock_hz) and 0 <= clock_hz <= 1000):
        raise BagError(f"--clock rate must be in [0, 1000] Hz, not {clock_hz!r}")
    wanted = None if topics is None else list(topics)
    with BagReader(bag, wanted) as reader:
        messages = list(reader.messages())
    present = {ch.topic for ch, _t, _d in messages}
    if wanted:
        absent = [t for t in wanted if t not in present]
        if absent:
            raise BagError(f"{bag}: no messages on {', '.join(absent)} (topics with messages: "
                           f"{', '.join(sorted(present)) or 'none'})")
    if not messages:
        raise BagError(f"{bag}: no messages to replay")

    import rclpy
    from ahis_common import topics as topic_defs
    from ahis_common.ros import client_node, qos_profile

    rclpy.init(args=[])
    node = client_node("ahis_replay", namespace)
    try:
        pubs = {}
        for ch, _t, _d in messages:
            if ch.topic in pubs:
                continue
            try:   # a topic of the graph: under its relative name, in the replay node's namespace
                known = topic_defs.by_name(ch.topic)
                spec, name = known.qos, known.ros_name
            except KeyError:
                spec, name = topic_defs.STREAM_QOS, ch.topic
            pubs[ch.topic] = node.create_publisher(_msg_class(ch.type_name), name, qos_profile(spec))
        clock_pub, clock_period_ns = None, 0
        if clock_hz > 0:
            from rosgraph_msgs.msg import Clock
            from ahis_common.ros import stamp_from_ns
            clock_topic = topic_defs.topic("clock")
            clock_pub = node.create_publisher(Clock, clock_topic.ros_name, qos_profile(clock_topic.qos))
            clock_period_ns = int(round(1e9 / clock_hz))
        if wait_for_subscribers_s > 0:
            waited = list(pubs.values()) + ([clock_pub] if clock_pub is not None else [])
            deadline = time.monotonic() + wait_for_subscribers_s
            while time.monotonic() < deadline and any(p.get_subscription_count() == 0 for p in waited):
                time.sleep(0.02)
        t_bag0 = messages[0][1]
        t_wall0 = time.monotonic()

        def sleep_until(bag_ns: int) -> None:
            delay = t_wall0 + (bag_ns - t_bag0) * 1e-9 / rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)

        next_clock_ns = t_bag0
        for ch, log_time, data in messages:
            # the clock ticks on its own schedule of bag time, also between sparse messages
            while clock_pub is not None and next_clock_ns <= log_time:
                sleep_until(next_clock_ns)
                clock_pub.publish(Clock(clock=stamp_from_ns(next_clock_ns)))
                next_clock_ns += clock_period_ns
            sleep_until(log_time)
            pubs[ch.topic].publish(data)
        from rclpy.duration import Duration
        for p in pubs.values():  # reliable streams: let the last messages be acknowledged
            p.wait_for_all_acked(Duration(seconds=5.0))
        if not quiet:
            print(f"replayed {len(messages)} messages on {len(pubs)} topics in "
                  f"{time.monotonic() - t_wall0:.2f} s (rate {rate:g})", file=sys.stderr)
        return len(messages)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
