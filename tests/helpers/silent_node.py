"""Test helper process: a node that joins the graph but never announces readiness.

Usage: ``silent_node.py NAME`` (node name). Stands for a node stuck before its readiness
announcement, or a process that reuses a name a ghost left in the graph.
"""
import sys

import rclpy
from rclpy.executors import ExternalShutdownException


def main() -> int:
    rclpy.init(args=sys.argv)
    node = rclpy.create_node(sys.argv[1])
    print(f"{node.get_name()}: up, announcing nothing", flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
