"""Run a scenario on a study system: one exact-ZOH discretisation at the 1 kHz tick.

Open-loop systems and the physical_lqr loop are linear time-invariant: the run
is z[k+1] = Φ z[k] + Γ u[k] with (Φ, Γ) = ahis_plant_sim.core.lti.zoh_matrices(F, E, Ts)
and the disturbances held over each tick (ZOH), exact for the sampled inputs.

Per-tick compensators (LQG presets, compensator files) run like on the rig: at
tick k the roll angle is measured, converted to the compensator's model units
(ahis_common.model_units), the compensator returns a motor-speed command, which
is converted to SI, saturated at the rig limit (ahis_plant_sim.core.actuator.
saturate_motor_command) and held over [t_k, t_k+1) into the drive filter. At the
±100 mm end stop the displacement is clamped and the drive state zeroed (the
plant core's end-stop rule). Sensors are ideal (no noise) unless asked.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

from ahis_common.limits import limit_value
from ahis_plant_sim.core.actuator import saturate_motor_command
from ahis_plant_sim.core.lti import zoh_matrices

from ahis_studies.core.results import SimulationResult
from ahis_studies.core.scenarios import Scenario, TICK_SECONDS
from ahis_studies.core.systems import StudySystem

DISPLACEMENT_LIMIT_M = limit_value("actuator_displacement")


class Compensator(Protocol):
    """Per-tick controller: roll angle [rad] in, motor-speed command [rad/s] out (SI at this boundary).

    An optional ``notes()`` method returns lines for the result's notes (e.g. its own clamping).
    """

    def step(self, roll_angle: float) -> float:
        """One tick of the controller.

        Parameters
        ----------
        roll_angle : float
            Measured roll angle φ_s of this tick [rad].

        Returns
        -------
        float
            Motor-speed command [rad/s], held over the tick.
        """
        ...


class StudyError(RuntimeError):
    """A run went wrong (diverged, non-finite state)."""


def _signal_series(system: StudySystem, Z: np.ndarray, U: np.ndarray, name: str) -> np.ndarray:
    rz, ru = system.signals[name]
    return Z @ rz + U @ ru


def _assemble(system: StudySystem, scenario: Scenario, Z: np.ndarray, U: np.ndarray,
              notes: list[str]) -> SimulationResult:
    n = Z.shape[0]
    get = lambda name: _signal_series(system, Z, U, name) if name in system.signals else np.zeros(n)  # noqa: E731
    pressures = np.column_stack([get(f"p{i}") for i in range(1, 5)])
    if not np.all(np.isfinite(Z)):
        raise StudyError(f"{system.name} on {scenario.name}: the simulated state is not finite (unstable loop?)")
    return SimulationResult(
        system=system.name, scenario=scenario.name, time=scenario.time,
        roll_angle=get("roll_angle"), bounce=get("bounce"),
        actuator_displacement=get("actuator_displacement"), actuator_speed=get("actuator_speed"),
        pressures=pressures, roll_force=scenario.roll_force,
        lateral_acceleration=scenario.lateral_acceleration,
        road_left=scenario.road_left, road_right=scenario.road_right,
        roll_rate=Z @ system.derivative("roll_angle")[0],
        has_hydraulics=system.has_hydraulics, notes=list(system.notes) + notes)


def simulate_open(system: StudySystem, scenario: Scenario, sample_time: float = TICK_SECONDS) -> SimulationResult:
    """Run an LTI system (no per-tick compensator) from rest.

    Parameters
    ----------
    system : StudySystem
        System without a command input.
    scenario : Scenario
        Disturbance inputs (w1, w2, f_r) per tick.
    sample_time : float
        ZOH step Ts [s]; should be the scenario's sample time (default TICK_SECONDS, 1 ms).

    Returns
    -------
    SimulationResult
        The signals of ``system`` on the scenario's time grid.

    Raises
    ------
    StudyError
        If the system has a command input, or the simulated state is not finite.
    """
    if system.has_command_input:
        raise StudyError(f"{system.name} needs a compensator (simulate_closed)")
    Phi, Gamma = zoh_matrices(system.F, system.E, sample_time)
    U = scenario.inputs
    n = U.shape[0]
    Z = np.zeros((n, Phi.shape[0]))
    GU = U @ Gamma.T
    z = np.zeros(Phi.shape[0])
    PhiT = Phi.T
    for k in range(n - 1):
        z = z @ PhiT + GU[k]
        Z[k + 1] = z
    return _assemble(system, scenario, Z, U, [])


def simulate_closed(system: StudySystem, scenario: Scenario, compensator: Compensator,
                    sample_time: float = TICK_SECONDS) -> SimulationResult:
    """Run the plant + actuator chain with a per-tick compensator from rest.

    Parameters
    ----------
    system : StudySystem
        System with a motor-speed command input and ``actuator_state_index``.
    scenario : Scenario
        Disturbance inputs (w1, w2, f_r) per tick.
    compensator : Compensator
        Called once per tick with the roll angle [rad]; returns the motor-speed command [rad/s],
        saturated at the rig limit before it is applied.
    sample_time : float
        ZOH step Ts [s]; should be the scenario's sample time (default TICK_SECONDS, 1 ms).

    Returns
    -------
    SimulationResult
        The signals of ``system``; the notes count saturated ticks and ticks at the ±100 mm end stop.

    Raises
    ------
    StudyError
        If the system has no command input, or the simulated state is not finite.
    """
    if not system.has_command_input or system.actuator_state_index is None:
        raise StudyError(f"{system.name} has no motor-speed command input")
    Phi, Gamma = zoh_matrices(system.F, system.E, sample_time)
    D = scenario.inputs
    n = D.shape[0]
    nz = Phi.shape[0]
    Z = np.zeros((n, nz))
    U = np.zeros((n, D.shape[1] + 1))
    U[:, :-1] = D
    i_w, i_x = system.actuator_state_index
    roll_row = system.signals["roll_angle"][0]
    g_d, g_c = Gamma[:, :-1], Gamma[:, -1]
    GD = D @ g_d.T
    z = np.zeros(nz)
    saturated = end_stop = 0
    for k in range(n):
        Z[k] = z
        command, sat = saturate_motor_command(float(compensator.step(float(roll_row @ z))))
        saturated += sat
        U[k, -1] = command
        if k == n - 1:
            break
        z = Phi @ z + GD[k] + g_c * command
        if abs(z[i_x]) > DISPLACEMENT_LIMIT_M:
            z[i_x] = np.sign(z[i_x]) * DISPLACEMENT_LIMIT_M
            z[i_w] = 0.0
            end_stop += 1
    notes = []
    notes.extend(getattr(compensator, "notes", lambda: [])())
    if saturated:
        notes.append(f"motor-speed command saturated at the rig limit on {saturated} ticks")
    if end_stop:
        notes.append(f"actuator at the ±100 mm end stop on {end_stop} ticks")
    return _assemble(system, scenario, Z, U, notes)


@dataclass
class DiscreteCompensator:
    """A discrete compensator ξ[k+1] = Ac ξ + Bc y, u = Cc ξ + Dc y in model units, wrapped to SI.

    ``roll_to_model`` converts rad to the model's output unit; ``model_to_motor`` the model's
    command unit to rad/s (ahis_common.model_units).
    """

    Ac: np.ndarray
    Bc: np.ndarray
    Cc: np.ndarray
    Dc: np.ndarray
    roll_to_model: float
    model_to_motor: float

    def __post_init__(self) -> None:
        self.state = np.zeros(self.Ac.shape[0])
        self._bc = np.asarray(self.Bc, float).ravel()
        self._cc = np.asarray(self.Cc, float).ravel()
        self._dc = float(np.asarray(self.Dc).ravel()[0])

    def step(self, roll_angle: float) -> float:
        """Output u = Cc ξ + Dc y for this tick, then advance ξ ← Ac ξ + Bc y.

        Parameters
        ----------
        roll_angle : float
            Measured roll angle [rad]; y = roll_angle · roll_to_model.

        Returns
        -------
        float
            Motor-speed command u · model_to_motor [rad/s].
        """
        y = roll_angle * self.roll_to_model
        u = float(self._cc @ self.state) + self._dc * y
        self.state = self.Ac @ self.state + self._bc * y
        return u * self.model_to_motor


CompensatorFactory = Callable[[], Compensator]
