"""The digital twin of the real rig: the identified sub-models of RIG.md §8, in the
research's units (ahis_common.model_units: command unit, mm, mrad, bar, kN·m).

The twin is the chain  command →(u̇→u)→ actuator displacement u →(u→y)→ roll y,
plus w→y (roll moment → roll) and u→Δp (actuator displacement → differential
pressure). Its command→roll channel is therefore the product
(u̇→u)·(u→y) = −(74.67 s + 3366)/(s⁴ + 12.30 s³ + 180.4 s² + 1817 s): negative
in research units, the same sign as the eq 8.2 controller model
−(73.42 s + 5842)/(s⁴ + 14.46 s³ + 197.3 s² + 2332 s) the compensator is designed
on, and *opposite* to the printed direct fit u̇→y (eq 8.1), which the twin does
not use (RIG.md §7 notes: keep plant and compensator model sign-consistent).

u→Δp is improper (numerator degree 4 over 2). It is realised as
G_up(s) / (1 + s/ω_a)² with a double auxiliary pole at ω_a = 2π·1500 Hz, far
above the 10 Hz band: it changes |G_up| by < 0.001 dB and its phase by < 0.8°
below 10 Hz; exact ZOH discretisation keeps the fast mode stable (e^{-9.4} per tick).
"""
from __future__ import annotations

import math

import numpy as np

from ahis_common.model_units import DRIVE_POLE_RAD_S
from ahis_plant_sim.core.lti import TransferFunction, num_den, transfer_function


COMMAND_TO_DISPLACEMENT = transfer_function(
    (-5.95,), (1.0, 10.96, 5.859e-11), "motor_speed_command", "actuator_displacement_mm",
    "motor speed command -> actuator displacement")
DISPLACEMENT_TO_PRESSURE = transfer_function(
    (0.0004764, 0.01676, 0.6295, 2.639, 40.06), (1.0, 1.184, 169.6),
    "actuator_displacement_mm", "differential_pressure_bar", "actuator displacement -> differential pressure")
DISPLACEMENT_TO_ROLL = transfer_function(
    (12.55, 565.8), (1.0, 1.336, 165.8), "actuator_displacement_mm", "roll_mrad",
    "actuator displacement -> roll angle")
MOMENT_TO_ROLL = transfer_function(
    (-97.64, 1.063e4), (1.0, 1.547, 176.7), "roll_moment_kNm", "roll_mrad", "roll moment -> roll angle")
COMMAND_TO_ROLL_DIRECT = transfer_function(
    (100.5, 6330.0), (1.0, 14.58, 190.3, 2280.0, 24.69), "motor_speed_command", "roll_mrad",
    "motor speed command -> roll angle (the printed direct fit, eq 8-1)")  # no "." in a name
"""RIG.md §8 table. The direct u̇→y fit is kept for reference only (see the module note)."""

CONTROLLER_MODEL_EQ_8_2 = {
    "A": np.array([[-14.46, -12.33, -9.11, -5.21e-11], [16, 0, 0, 0], [0, 16, 0, 0], [0, 0, 1, 0]]),
    "B": np.array([[4.0], [0], [0], [0]]),
    "C": np.array([[0, 0, -0.07, -5.70]]),
    "D": np.zeros((1, 1)),
}
"""The source's controller model realisation (eq 8.2), research units."""

PRESSURE_AUXILIARY_POLE_RAD_S = 2 * math.pi * 1500.0
"""Double auxiliary pole making u→Δp proper (module note)."""

if abs(num_den(COMMAND_TO_DISPLACEMENT)[1][1] - DRIVE_POLE_RAD_S) > 1e-12:
    # the two tables state the actuator chain's drive pole twice; an edit to one alone is a bug
    raise RuntimeError("twin: COMMAND_TO_DISPLACEMENT's drive pole differs from DRIVE_POLE_RAD_S")


def pressure_channel_proper() -> TransferFunction:
    """G_up(s)/(1 + s/ω_a)², the realised u→Δp [bar/mm] (module note).

    Returns
    -------
    TransferFunction
        Proper SISO model, input actuator_displacement_mm, output differential_pressure_bar.
    """
    aux = transfer_function([1.0], np.polymul([1 / PRESSURE_AUXILIARY_POLE_RAD_S, 1.0],
                                              [1 / PRESSURE_AUXILIARY_POLE_RAD_S, 1.0]))
    return _named(DISPLACEMENT_TO_PRESSURE * aux, DISPLACEMENT_TO_PRESSURE, DISPLACEMENT_TO_PRESSURE,
                  "actuator displacement -> differential pressure, with the auxiliary poles")


def command_to_roll_chain() -> TransferFunction:
    """The twin's command→roll chain (u̇→u)·(u→y) [mrad per command unit].

    Returns
    -------
    TransferFunction
        SISO model, input motor_speed_command [command unit], output roll_mrad [mrad].
    """
    return _named(DISPLACEMENT_TO_ROLL * COMMAND_TO_DISPLACEMENT, COMMAND_TO_DISPLACEMENT, DISPLACEMENT_TO_ROLL,
                  "motor speed command -> roll angle (twin chain)")


def _named(product: TransferFunction, first: TransferFunction, last: TransferFunction,
           name: str) -> TransferFunction:
    num, den = num_den(product)
    return transfer_function(num, den, first.input_labels[0], last.output_labels[0], name)
