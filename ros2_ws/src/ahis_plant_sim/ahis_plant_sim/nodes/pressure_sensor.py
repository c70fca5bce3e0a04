"""pressure_sensor: AdcFrame → PressureReading (RIG.md §9 AST4100 calibrations)."""
from __future__ import annotations

import math

from rclpy.node import Node

from ahis_common.ros import publisher, run_node, subscription
from ahis_plant_sim.core.sensors import SENSORS_SCHEMA, sensor_config
from ahis_plant_sim.nodes._params import load_node_config


class PressureSensorNode(Node):
    def __init__(self, **node_options) -> None:
        """``node_options``: rclpy Node keywords (a container passes ``cli_args``, ``use_global_arguments``)."""
        super().__init__("pressure_sensor", **node_options)
        # the sensor chain's calibration, shared with the plant's emulation of it: declared read-only
        values, path = load_node_config(self, "sensors.yaml", SENSORS_SCHEMA)
        self.config = sensor_config(values, path)
        self._pub = publisher(self, "pressure")
        self._sub = subscription(self, "adc", self._on_frame)
        from ahis_msgs.msg import PressureReading
        self._out = PressureReading()

    def _on_frame(self, frame) -> None:
        c = self.config
        out = self._out
        left = c.pressure(frame.pressure_left_v, "left")
        right = c.pressure(frame.pressure_right_v, "right")
        out.header = frame.header
        out.sequence = frame.sequence
        out.left_pa = left
        out.right_pa = right
        out.differential_pa = left - right
        out.valid = (frame.saturated_channels & 0b1100) == 0 and math.isfinite(left) and math.isfinite(right)
        self._pub.publish(out)


def main(args: list[str] | None = None) -> int:
    return run_node(PressureSensorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
