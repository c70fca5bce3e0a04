"""Units of the identified models (RIG.md §7, §8), written down once.

The source does not state the units of its identified transfer functions. They
are consistent with (RIG.md §8 note):

- actuator displacement u in **mm**,
- roll angle y in **mrad**,
- HIS differential pressure in **bar**,
- roll-moment disturbance w in **kN·m** (w→y DC gain ≈ 60 mrad per kN·m, close to
  the physical model's roll compliance),
- motor-speed command u̇ in the drive's **command unit** defined below.

The identified u̇→u channel, −5.95/(s² + 10.96 s), is the drive's first-order
filter (pole 10.96 rad/s) times an integrator with velocity gain −5.95/10.96 =
−0.543 mm/s per command unit. The ball screw moves 5 mm per motor revolution,
so one command unit is 0.543 mm/s / 5 mm · 2π = 0.682 rad/s of motor speed, and
the minus sign says a positive command retracts the actuator. We keep SI
(+ extends) on every topic and fold that sign into the conversion, so the
research's command convention lives only here.
"""
from __future__ import annotations

import math

from ahis_common.limits import BALL_SCREW_LEAD_M

DRIVE_POLE_RAD_S = 10.96
"""Drive speed-filter pole identified in u̇→u (RIG.md §8): time constant 91 ms."""
IDENTIFIED_VELOCITY_GAIN_MM_S = -5.95 / DRIVE_POLE_RAD_S
"""Actuator speed per command unit in steady state [mm/s] (negative: research sign)."""

MOTOR_RAD_S_PER_COMMAND_UNIT = (
    IDENTIFIED_VELOCITY_GAIN_MM_S * 1e-3 / BALL_SCREW_LEAD_M * 2.0 * math.pi
)
"""SI motor speed [rad/s] for one research command unit (≈ −0.682)."""

MRAD_PER_RAD = 1e3
MM_PER_M = 1e3
BAR_PER_PA = 1e-5
KNM_PER_NM = 1e-3


def command_units_from_motor_speed(motor_speed_rad_s: float) -> float:
    return motor_speed_rad_s / MOTOR_RAD_S_PER_COMMAND_UNIT


def motor_speed_from_command_units(command: float) -> float:
    return command * MOTOR_RAD_S_PER_COMMAND_UNIT


UNIT_TO_SI: dict[str, float] = {
    "rad": 1.0, "mrad": 1e-3,
    "rad/s": 1.0, "command_unit": MOTOR_RAD_S_PER_COMMAND_UNIT,
    "m": 1.0, "mm": 1e-3,
    "N·m": 1.0, "N*m": 1.0, "kN·m": 1e3, "kN*m": 1e3,
    "Pa": 1.0, "bar": 1e5,
}
"""SI value of one of each unit a model file may name (``input_unit``/``output_unit``)."""

RESEARCH_UNITS = {
    "motor_speed": "command_unit", "roll_angle": "mrad", "actuator_displacement": "mm",
    "differential_pressure": "bar", "roll_moment": "kN·m",
}
"""The units of the research's identified models (RIG.md §7, §8), per quantity."""


def to_si(value: float, unit: str) -> float:
    """``value`` in ``unit`` expressed in SI."""
    try:
        return value * UNIT_TO_SI[unit]
    except KeyError:
        raise ValueError(f"unknown unit {unit!r}; known: {', '.join(UNIT_TO_SI)}") from None


def from_si(value: float, unit: str) -> float:
    return value / to_si(1.0, unit)
