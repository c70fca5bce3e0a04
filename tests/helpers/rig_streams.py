"""Test helper process: publishes the rig's 1 kHz streams with rising sequence numbers.

    rig_streams.py TICKS [RATE_HZ] [TOPIC_KEYS(comma)]

Waits until every topic has a subscriber (the recorder), publishes TICKS
messages per topic paced at RATE_HZ (0 = as fast as possible), waits until
every message is acknowledged (reliable QoS), prints one line
``published <key>=<count> ...`` and exits. The readings are zeros, marked invalid unless
``RIG_STREAMS_VALID=1``; ``RIG_STREAMS_DEPTH`` overrides the topics' history depth.
"""
import os
import sys
import time

import rclpy

from ahis_common.ros import publisher, stamp_from_ns
from ahis_common.topics import topic

STREAMS = ("adc", "motor_command", "disturbance_command", "truth", "lvdt", "pressure")


def main() -> int:
    ticks = int(sys.argv[1])
    rate = float(sys.argv[2]) if len(sys.argv) > 2 else 1000.0
    keys = sys.argv[3].split(",") if len(sys.argv) > 3 else list(STREAMS)
    rclpy.init()
    node = rclpy.create_node("rig_streams")
    depth = int(os.environ.get("RIG_STREAMS_DEPTH", "0"))   # 0 = the topic's own QoS (ahis_common.topics)
    if depth:
        from ahis_common.ros import qos_profile
        from rclpy.qos import QoSProfile
        def make(k):
            q = qos_profile(topic(k).qos)
            q = QoSProfile(history=q.history, depth=depth, reliability=q.reliability, durability=q.durability)
            return node.create_publisher(topic(k).msg_class, topic(k).name, q)
        pubs = {k: make(k) for k in keys}
    else:
        pubs = {k: publisher(node, k) for k in keys}
    msgs = {k: topic(k).msg_class() for k in keys}
    if os.environ.get("RIG_STREAMS_VALID") == "1":   # readings of a rig at rest, not "no measurement"
        for msg in msgs.values():
            if hasattr(msg, "valid"):
                msg.valid = True
    deadline = time.monotonic() + 60
    while any(p.get_subscription_count() < 1 for p in pubs.values()):
        if time.monotonic() > deadline:
            print("no subscriber", flush=True)
            return 1
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(0.5)  # let reliable matching settle on both sides
    counts = dict.fromkeys(keys, 0)
    t0 = time.monotonic()
    for k in range(ticks):
        if rate > 0:
            wait = t0 + k / rate - time.monotonic()
            if wait > 0:
                time.sleep(wait)
        stamp = stamp_from_ns(k * 1_000_000)
        for key, msg in msgs.items():
            msg.header.stamp = stamp
            msg.sequence = k
            pubs[key].publish(msg)
            counts[key] += 1
    elapsed = time.monotonic() - t0
    for p in pubs.values():
        p.wait_for_all_acked(rclpy.duration.Duration(seconds=30))
    print("published " + " ".join(f"{k}={c}" for k, c in counts.items()) + f" elapsed={elapsed:.3f}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
