"""pressure_sensor: AdcFrame → PressureReading (RIG.md §9 AST4100 calibrations)."""
from __future__ import annotations

import math

from ahis_common.ros import run_loop_node
from ahis_plant_sim.nodes._sensor_node import SensorNode


class PressureSensorNode(SensorNode):
    NODE_NAME = "pressure_sensor"
    OUTPUT = "pressure"

    def convert(self, config, frame, out) -> None:
        left = config.pressure(frame.pressure_left_v, "left")
        right = config.pressure(frame.pressure_right_v, "right")
        out.left_pa = left
        out.right_pa = right
        out.differential_pa = left - right
        out.valid = (frame.saturated_channels & 0b1100) == 0 and math.isfinite(left) and math.isfinite(right)


def main(args: list[str] | None = None) -> int:
    return run_loop_node(PressureSensorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
