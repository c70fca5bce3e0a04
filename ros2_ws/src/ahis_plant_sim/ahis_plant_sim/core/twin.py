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
from dataclasses import dataclass

import numpy as np

from ahis_common.model_units import DRIVE_POLE_RAD_S


@dataclass(frozen=True)
class IdentifiedTF:
    """One identified channel num(s)/den(s) (coefficients highest power first)."""

    name: str
    num: tuple[float, ...]
    den: tuple[float, ...]
    input_unit: str
    output_unit: str

    def response(self, freq_hz: np.ndarray) -> np.ndarray:
        s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
        return np.polyval(self.num, s) / np.polyval(self.den, s)


COMMAND_TO_DISPLACEMENT = IdentifiedTF("motor speed command -> actuator displacement",
                                       (-5.95,), (1.0, 10.96, 5.859e-11), "command_unit", "mm")
DISPLACEMENT_TO_PRESSURE = IdentifiedTF("actuator displacement -> differential pressure",
                                        (0.0004764, 0.01676, 0.6295, 2.639, 40.06),
                                        (1.0, 1.184, 169.6), "mm", "bar")
DISPLACEMENT_TO_ROLL = IdentifiedTF("actuator displacement -> roll angle",
                                    (12.55, 565.8), (1.0, 1.336, 165.8), "mm", "mrad")
MOMENT_TO_ROLL = IdentifiedTF("roll moment -> roll angle",
                              (-97.64, 1.063e4), (1.0, 1.547, 176.7), "kN·m", "mrad")
COMMAND_TO_ROLL_DIRECT = IdentifiedTF("motor speed command -> roll angle (direct fit, eq 8.1)",
                                      (100.5, 6330.0), (1.0, 14.58, 190.3, 2280.0, 24.69),
                                      "command_unit", "mrad")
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

assert abs(COMMAND_TO_DISPLACEMENT.den[1] - DRIVE_POLE_RAD_S) < 1e-12  # the actuator chain's drive pole


def pressure_channel_proper() -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of G_up(s)/(1 + s/ω_a)², the realised u→Δp [bar/mm]."""
    aux = np.polymul([1 / PRESSURE_AUXILIARY_POLE_RAD_S, 1.0], [1 / PRESSURE_AUXILIARY_POLE_RAD_S, 1.0])
    return np.asarray(DISPLACEMENT_TO_PRESSURE.num, float), np.polymul(DISPLACEMENT_TO_PRESSURE.den, aux)


def command_to_roll_chain() -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of the twin's command→roll chain (u̇→u)·(u→y) [mrad per command unit]."""
    return (np.polymul(COMMAND_TO_DISPLACEMENT.num, DISPLACEMENT_TO_ROLL.num),
            np.polymul(COMMAND_TO_DISPLACEMENT.den, DISPLACEMENT_TO_ROLL.den))
