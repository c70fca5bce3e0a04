"""Active-HIS actuator chain (RIG.md §1, §6): motor-speed command → drive's first-order
speed filter → ball screw (5 mm/rev) → actuator displacement Δx_a.

The drive filter's time constant is the identified drive pole of u̇→u (RIG.md §8,
ahis_common.model_units.DRIVE_POLE_RAD_S = 10.96 rad/s, τ = 91.2 ms): the
research's own identified actuator channel is exactly this chain.

Limits (ahis_common.limits) act as saturation that is reported:
- the command is clipped at MAX_MOTOR_SPEED_RAD_S (motor speed, actuator speed and
  flow limits, whichever binds: 20 L/min at a3 → 3333 rpm);
- the displacement stops at ±100 mm: at the end stop the drive state is zeroed and
  the displacement clamped, so it is never integrated past the limit.
"""
from __future__ import annotations

import math

import numpy as np

from ahis_common.limits import BALL_SCREW_LEAD_M, MAX_MOTOR_SPEED_RAD_S, limit_value
from ahis_common.model_units import DRIVE_POLE_RAD_S

DRIVE_TIME_CONSTANT_S = 1.0 / DRIVE_POLE_RAD_S
"""τ of the drive's first-order speed filter [s] (91.2 ms, RIG.md §8 u̇→u pole)."""
METRES_PER_RADIAN = BALL_SCREW_LEAD_M / (2.0 * math.pi)
"""Actuator travel per motor radian [m/rad] (5 mm/rev ball screw)."""
DISPLACEMENT_LIMIT_M = limit_value("actuator_displacement")

ACTUATOR_STATES = ("motor_speed", "actuator_displacement")


def actuator_chain_matrices(drive_time_constant_s: float = DRIVE_TIME_CONSTANT_S
                            ) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of ω̇ = (ω_cmd − ω)/τ, Δẋ_a = ω·lead/2π; state (ω [rad/s], Δx_a [m]), input ω_cmd.

    Parameters
    ----------
    drive_time_constant_s : float
        Time constant τ of the drive's first-order speed filter [s]; must be > 0.

    Returns
    -------
    A : numpy.ndarray
        State matrix, shape (2, 2), of the state (ω [rad/s], Δx_a [m]).
    B : numpy.ndarray
        Input matrix, shape (2, 1), of the input ω_cmd [rad/s].

    Raises
    ------
    ValueError
        If ``drive_time_constant_s`` is not > 0.
    """
    if not drive_time_constant_s > 0:
        raise ValueError(f"drive time constant must be > 0 s, got {drive_time_constant_s}")
    A = np.array([[-1.0 / drive_time_constant_s, 0.0], [METRES_PER_RADIAN, 0.0]])
    B = np.array([[1.0 / drive_time_constant_s], [0.0]])
    return A, B


def saturate_motor_command(command_rad_s: float) -> tuple[float, bool]:
    """Clip the motor-speed command at ±MAX_MOTOR_SPEED_RAD_S; (value, saturated).

    Parameters
    ----------
    command_rad_s : float
        Requested motor-speed command [rad/s].

    Returns
    -------
    value : float
        The command clipped to [−MAX_MOTOR_SPEED_RAD_S, MAX_MOTOR_SPEED_RAD_S] [rad/s].
    saturated : bool
        True when the command was clipped.
    """
    if command_rad_s > MAX_MOTOR_SPEED_RAD_S:
        return MAX_MOTOR_SPEED_RAD_S, True
    if command_rad_s < -MAX_MOTOR_SPEED_RAD_S:
        return -MAX_MOTOR_SPEED_RAD_S, True
    return command_rad_s, False
