"""The rig's limits (RIG.md §6, table 5.1) and the monitored quantities (RIG.md §5).

The one definition of every limit, in SI units. The compensator saturates its
command against them, the plant enforces them as saturation, the safety monitor
trips on them, and the simulation studies tabulate peaks against them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

BALL_SCREW_LEAD_M = 5e-3
"""SFU1605 ball-screw lead: actuator travel per motor revolution [m/rev] (RIG.md §1)."""
ACTUATOR_AREA_M2 = 1.2e-3
"""a3, actuator cylinder annular area [m²] (RIG.md §2)."""
BALL_SCREW_EFFICIENCY = 0.9
"""η in T = F_a·lead/(2π·η) (RIG.md §5, eq 2.10): assumed, the source gives none."""
RPM_TO_RAD_S = 2.0 * math.pi / 60.0
BAR_TO_PA = 1e5
LITRE_PER_MIN_TO_M3_S = 1e-3 / 60.0

WARN_FRACTION = 0.8
"""Warning threshold as a fraction of each limit."""


@dataclass(frozen=True)
class Limit:
    name: str          # monitored quantity (RIG.md §5)
    unit: str          # SI unit of the limit value
    limit: float       # absolute-value limit (RIG.md §6), SI
    label: str         # human text

    @property
    def warn(self) -> float:
        return WARN_FRACTION * self.limit


LIMITS: tuple[Limit, ...] = (
    Limit("actuator_displacement", "m", 100e-3, "actuator displacement (±100 mm)"),
    Limit("actuator_speed", "m/s", 1000e-3, "actuator speed (1000 mm/s)"),
    Limit("axial_load", "N", 10e3, "ball-screw axial load (10 kN)"),
    Limit("mechanical_power", "W", 1.0e3, "mechanical power (1.0 kW)"),
    Limit("motor_speed", "rad/s", 4000 * RPM_TO_RAD_S, "motor speed (4000 rpm)"),
    Limit("motor_torque", "N·m", 3.2, "motor torque (3.2 N·m)"),
    Limit("volumetric_flow", "m³/s", 20 * LITRE_PER_MIN_TO_M3_S, "volumetric flow (20 L/min)"),
    Limit("differential_pressure", "Pa", 28 * BAR_TO_PA, "differential pressure (28 bar)"),
)
"""Every limit, in the order used by bit flags and status arrays."""

LIMIT_BY_NAME: dict[str, Limit] = {lim.name: lim for lim in LIMITS}


def limit_value(name: str) -> float:
    return LIMIT_BY_NAME[name].limit


def limit_bit(name: str) -> int:
    """Bit of ``name`` in ``PlantTruth.limit_flags``."""
    return 1 << [lim.name for lim in LIMITS].index(name)


def motor_speed_from_actuator_speed(actuator_speed_m_s: float) -> float:
    """Ω = Δẋ_a / lead, in rad/s (RIG.md §5)."""
    return actuator_speed_m_s / BALL_SCREW_LEAD_M * 2.0 * math.pi


def actuator_speed_from_motor_speed(motor_speed_rad_s: float) -> float:
    return motor_speed_rad_s / (2.0 * math.pi) * BALL_SCREW_LEAD_M


MAX_MOTOR_SPEED_RAD_S = min(
    LIMIT_BY_NAME["motor_speed"].limit,
    motor_speed_from_actuator_speed(LIMIT_BY_NAME["actuator_speed"].limit),
    motor_speed_from_actuator_speed(LIMIT_BY_NAME["volumetric_flow"].limit / ACTUATOR_AREA_M2),
)
"""The largest motor speed that respects the speed, actuator-speed and flow limits [rad/s].

Flow a3·Δẋ_a ≤ 20 L/min gives Δẋ_a ≤ 0.278 m/s, the binding one (≈ 3333 rpm).
The plant's drive (and the real-rig bridge) clip at this value.
"""

CONTROLLER_COMMAND_FRACTION = 0.85
"""The compensator's command clamp as a fraction of MAX_MOTOR_SPEED_RAD_S.

Above the warning level (WARN_FRACTION, so a saturated controller shows as a
warning) and below the safety monitor's trip level (``trip_fraction``, default
0.9, which must exceed this), so a saturated command is saturation, not a trip.
"""

MAX_CONTROLLER_MOTOR_SPEED_RAD_S = CONTROLLER_COMMAND_FRACTION * MAX_MOTOR_SPEED_RAD_S
"""The largest motor speed the compensator (law + excitation) commands [rad/s] (≈ 2833 rpm)."""

MAX_ROLL_MOMENT_NM = 500.0
"""The roll-disturbance actuator's amplitude limit, |offset| + peak of any profile [N·m].

RIG.md gives no limit for the roll actuator; this is the emulated actuator's. The
roll actuator node refuses a configuration above it, the sweep manager plans below it.
"""


def monitored_quantities(actuator_displacement_m: float, actuator_speed_m_s: float,
                         differential_pressure_pa: float) -> dict[str, float]:
    """The RIG.md §5 quantities (signed) from the actuator state and the pressure.

    F_a = ΔP·a3; Ω = Δẋ_a/lead; T = F_a·lead/(2π·η) (eq 2.10, η assumed 0.9);
    power = F_a·Δẋ_a; flow = a3·Δẋ_a.
    """
    axial_load = differential_pressure_pa * ACTUATOR_AREA_M2
    return {
        "actuator_displacement": actuator_displacement_m,
        "actuator_speed": actuator_speed_m_s,
        "axial_load": axial_load,
        "mechanical_power": axial_load * actuator_speed_m_s,
        "motor_speed": motor_speed_from_actuator_speed(actuator_speed_m_s),
        "motor_torque": axial_load * BALL_SCREW_LEAD_M / (2.0 * math.pi * BALL_SCREW_EFFICIENCY),
        "volumetric_flow": ACTUATOR_AREA_M2 * actuator_speed_m_s,
        "differential_pressure": differential_pressure_pa,
    }
