"""Test helper process: publishes AdcFrame on /rig/adc at 200 Hz with rising sequence numbers."""
import rclpy
from rclpy.node import Node

from ahis_common.ros import publisher, run_node
from ahis_common.topics import topic


class Talker(Node):
    def __init__(self):
        super().__init__("talker")
        self.pub = publisher(self, "adc")
        self.seq = 0
        self.create_timer(0.005, self.tick)

    def tick(self):
        msg = topic("adc").msg_class()
        msg.sequence = self.seq
        msg.lvdt_left_v = 0.001 * self.seq
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub.publish(msg)
        self.seq += 1


if __name__ == "__main__":
    raise SystemExit(run_node(Talker))
