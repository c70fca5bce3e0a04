"""lvdt_sensor: AdcFrame → LvdtReading (RIG.md §9 LVDT calibration; roll and bounce, §3)."""
from __future__ import annotations

import math

from ahis_common.ros import run_loop_node
from ahis_plant_sim.nodes._sensor_node import SensorNode


class LvdtSensorNode(SensorNode):
    NODE_NAME = "lvdt_sensor"
    OUTPUT = "lvdt"

    def convert(self, config, frame, out) -> None:
        left = config.lvdt_displacement(frame.lvdt_left_v)
        right = config.lvdt_displacement(frame.lvdt_right_v)
        roll, bounce = config.roll_and_bounce(left, right)
        out.left_displacement_m = left
        out.right_displacement_m = right
        out.roll_angle_rad = roll
        out.bounce_m = bounce
        out.valid = (frame.saturated_channels & 0b0011) == 0 and math.isfinite(roll) and math.isfinite(bounce)


def main(args: list[str] | None = None) -> int:
    return run_loop_node(LvdtSensorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
