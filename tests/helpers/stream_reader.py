"""Test helper process: an outside observer of the loop, as `ahis monitor` or ``ros2 topic echo`` is.

    stream_reader.py

Subscribes to every 1 kHz stream of the graph (``Topic.tick_stream``) with the topic's own
QoS, takes each message and drops it, until SIGINT (how an operator leaves: Ctrl-C).
"""
import rclpy

from ahis_common.ros import subscription
from ahis_common.topics import TOPICS


def main() -> int:
    rclpy.init()
    node = rclpy.create_node("stream_reader")
    subs = [subscription(node, key, lambda _m: None) for key, t in TOPICS.items() if t.tick_stream]
    try:
        while rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.05)
    except (KeyboardInterrupt, RuntimeError):   # rclpy raises either on SIGINT
        pass
    del subs
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
