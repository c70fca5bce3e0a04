"""lvdt_sensor: AdcFrame → LvdtReading (RIG.md §9 LVDT calibration; roll and bounce, §3)."""
from __future__ import annotations

import math

from rclpy.node import Node

from ahis_common.ros import publisher, run_node, subscription
from ahis_plant_sim.core.sensors import SENSORS_SCHEMA, sensor_config
from ahis_plant_sim.nodes._params import load_node_config


class LvdtSensorNode(Node):
    def __init__(self, **node_options) -> None:
        """``node_options``: rclpy Node keywords (a container passes ``cli_args``, ``use_global_arguments``)."""
        super().__init__("lvdt_sensor", **node_options)
        # the sensor chain's calibration, shared with the plant's emulation of it: declared read-only
        values, path = load_node_config(self, "sensors.yaml", SENSORS_SCHEMA)
        self.config = sensor_config(values, path)
        self._pub = publisher(self, "lvdt")
        self._sub = subscription(self, "adc", self._on_frame)
        from ahis_msgs.msg import LvdtReading
        self._out = LvdtReading()

    def _on_frame(self, frame) -> None:
        c = self.config
        out = self._out
        left = c.lvdt_displacement(frame.lvdt_left_v)
        right = c.lvdt_displacement(frame.lvdt_right_v)
        roll, bounce = c.roll_and_bounce(left, right)
        out.header = frame.header
        out.sequence = frame.sequence
        out.left_displacement_m = left
        out.right_displacement_m = right
        out.roll_angle_rad = roll
        out.bounce_m = bounce
        out.valid = (frame.saturated_channels & 0b0011) == 0 and math.isfinite(roll) and math.isfinite(bounce)
        self._pub.publish(out)


def main(args: list[str] | None = None) -> int:
    return run_node(LvdtSensorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
