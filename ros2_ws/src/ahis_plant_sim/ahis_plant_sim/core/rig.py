"""The emulated rig, stepped at the 1 kHz tick: actuator chain + roll-disturbance servo +
plant model (``physical`` or ``identified``) + sensor chain, discretised exactly.

The whole linear part is one continuous model (inputs: motor-speed command ω_cmd
[rad/s] and commanded roll moment M_cmd [N·m]) discretised once by ZOH
(lti.zoh_matrices), so a tick is x ← Φx + Γu. The nonlinear parts act between
ticks: NaN/inf commands are ignored (last value held) and counted, the command is
clipped at the limits, the actuator stops at ±100 mm (never integrated past),
and a stop (safety trip or command watchdog) forces a zero motor-speed command.

Outputs (SI, pressures about the working pressure P): see :data:`OUTPUTS`.
The identified twin has no bounce model (bounce reads 0) and splits Δp
symmetrically between the circuits (p_left = P + Δp/2, p_right = P − Δp/2).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ahis_common.limits import (ACTUATOR_AREA_M2, BALL_SCREW_EFFICIENCY, BALL_SCREW_LEAD_M,
                                MAX_MOTOR_SPEED_RAD_S, MAX_ROLL_MOMENT_NM, limit_bit, limit_value)
from ahis_common.model_units import BAR_PER_PA, KNM_PER_NM, MM_PER_M, MRAD_PER_RAD
from ahis_common.topics import TICK_PERIOD_S
from ahis_plant_sim.core import twin
from ahis_plant_sim.core.actuator import (DISPLACEMENT_LIMIT_M, DRIVE_TIME_CONSTANT_S, METRES_PER_RADIAN,
                                          actuator_chain_matrices)
from ahis_plant_sim.core.disturbance import DEFAULT_SERVO_BANDWIDTH_HZ, servo_matrices
from ahis_plant_sim.core.lti import StateSpace, discretise, linear_model, num_den, tf_model
from ahis_plant_sim.core.parameters import RigParameters
from ahis_plant_sim.core.physical import chamber_pressure_rows, his_state_space
from ahis_plant_sim.core.sensors import SensorChain, SensorConfig

PLANT_MODELS = ("physical", "identified")
INPUTS = ("motor_speed_command", "roll_moment_command")
OUTPUTS = ("roll_angle", "bounce", "lvdt_left", "lvdt_right", "differential_pressure",
           "pressure_left", "pressure_right", "actuator_displacement", "actuator_speed",
           "motor_speed", "roll_moment")
_O = {name: i for i, name in enumerate(OUTPUTS)}


def _base(drive_time_constant_s: float, servo_bandwidth_hz: float):
    Aa, Ba = actuator_chain_matrices(drive_time_constant_s)
    As, Bs = servo_matrices(servo_bandwidth_hz)
    return Aa, Ba, As, Bs


def identified_model(sensor_half_spacing_m: float = 0.7,
                     drive_time_constant_s: float = DRIVE_TIME_CONSTANT_S,
                     servo_bandwidth_hz: float = DEFAULT_SERVO_BANDWIDTH_HZ) -> StateSpace:
    """The digital twin (twin module) as one SI continuous model, inputs :data:`INPUTS`,
    outputs :data:`OUTPUTS`. States: ω, Δx_a, M, u→y (2), w→y (2), u→Δp (4).

    Parameters
    ----------
    sensor_half_spacing_m : float
        Half the LVDTs' lateral spacing s [m]: lvdt_left = −s·φ_s, lvdt_right = +s·φ_s (no bounce).
    drive_time_constant_s : float
        Time constant of the drive's speed filter [s] (see :func:`actuator_chain_matrices`), ahead of
        the twin's displacement channels.
    servo_bandwidth_hz : float
        Bandwidth of the roll actuator's servo [Hz], whose moment M feeds the twin's moment→roll channel.

    Returns
    -------
    StateSpace
        Continuous SI model, 11 states (3 actuator/servo, 8 twin), inputs ω_cmd [rad/s] and
        M_cmd [N·m], outputs :data:`OUTPUTS` (bounce row 0; p_left/p_right = ±Δp/2 about P [Pa]).
    """
    Aa, Ba, As, Bs = _base(drive_time_constant_s, servo_bandwidth_hz)
    uy = tf_model(*num_den(twin.DISPLACEMENT_TO_ROLL))
    wy = tf_model(*num_den(twin.MOMENT_TO_ROLL))
    up = tf_model(*num_den(twin.pressure_channel_proper()))
    blocks = [Aa, As, uy.A, wy.A, up.A]
    sizes = [b.shape[0] for b in blocks]
    off = np.cumsum([0] + sizes)
    n = int(off[-1])
    A = np.zeros((n, n))
    B = np.zeros((n, 2))
    for k, blk in enumerate(blocks):
        A[off[k]:off[k + 1], off[k]:off[k + 1]] = blk
    B[0:2, 0:1] = Ba
    B[2:3, 1:2] = Bs
    XA, M = 1, 2                                   # actuator displacement and moment states
    A[off[2]:off[3], XA] += uy.B[:, 0] * MM_PER_M  # u [mm] drives u→y
    A[off[3]:off[4], M] += wy.B[:, 0] * KNM_PER_NM  # w [kN·m] drives w→y
    A[off[4]:off[5], XA] += up.B[:, 0] * MM_PER_M  # u [mm] drives u→Δp
    C = np.zeros((len(OUTPUTS), n))
    roll = np.zeros(n)
    roll[off[2]:off[3]] = uy.C[0] / MRAD_PER_RAD
    roll[off[3]:off[4]] = wy.C[0] / MRAD_PER_RAD
    roll[XA] += uy.D[0, 0] * MM_PER_M / MRAD_PER_RAD
    roll[M] += wy.D[0, 0] * KNM_PER_NM / MRAD_PER_RAD
    dp = np.zeros(n)
    dp[off[4]:off[5]] = up.C[0] / BAR_PER_PA
    dp[XA] += up.D[0, 0] * MM_PER_M / BAR_PER_PA
    s = sensor_half_spacing_m
    C[_O["roll_angle"]] = roll
    C[_O["lvdt_left"]] = -s * roll
    C[_O["lvdt_right"]] = s * roll
    C[_O["differential_pressure"]] = dp
    C[_O["pressure_left"]] = 0.5 * dp
    C[_O["pressure_right"]] = -0.5 * dp
    _actuator_outputs(C)
    states = ("motor_speed", "actuator_displacement", "roll_moment") + tuple(
        f"{name}_{i}" for name, size in (("uy", 2), ("wy", 2), ("up", 4)) for i in range(size))
    return linear_model(A, B, C, np.zeros((len(OUTPUTS), 2)), INPUTS, OUTPUTS, states)


def _actuator_outputs(C: np.ndarray) -> None:
    C[_O["actuator_displacement"], 1] = 1.0
    C[_O["actuator_speed"], 0] = METRES_PER_RADIAN
    C[_O["motor_speed"], 0] = 1.0
    C[_O["roll_moment"], 2] = 1.0


def physical_model(p: RigParameters, sensor_half_spacing_m: float | None = None,
                   drive_time_constant_s: float = DRIVE_TIME_CONSTANT_S,
                   servo_bandwidth_hz: float = DEFAULT_SERVO_BANDWIDTH_HZ) -> StateSpace:
    """The active-HIS half-car (eqs 4.42–4.45) with the actuator chain and the servo, road
    input w = 0, f_r = M/(2b); chamber pressures from eq 4.27. States: ω, Δx_a, M, (x, ẋ).

    Parameters
    ----------
    p : RigParameters
        The half car's and the circuit's parameters, and the half track b for f_r = M/(2b).
    sensor_half_spacing_m : float or None
        Half the LVDTs' lateral spacing s [m] (lvdt = x_s ∓ s·φ_s); None uses the half track p.b.
    drive_time_constant_s : float
        Time constant of the drive's speed filter [s]; the chain's Δx_a is the HIS input.
    servo_bandwidth_hz : float
        Bandwidth of the roll actuator's servo [Hz]; its moment state enters the half car as f_r.

    Returns
    -------
    StateSpace
        Continuous SI model, 11 states (ω, Δx_a, M, then the half car's 8), inputs ω_cmd [rad/s]
        and M_cmd [N·m], outputs :data:`OUTPUTS` (pressures about P [Pa], Δp = p_left − p_right).
    """
    Aa, Ba, As, Bs = _base(drive_time_constant_s, servo_bandwidth_hz)
    his = his_state_space(p, active=True)
    n = 3 + 8
    A = np.zeros((n, n))
    B = np.zeros((n, 2))
    A[0:2, 0:2] = Aa
    A[2:3, 2:3] = As
    A[3:, 3:] = his.A
    A[3:, 1] = his.B[:, 3]                       # Δx_a
    A[3:, 2] = his.B[:, 2] / (2.0 * p.b)         # f_r = M/(2b)
    B[0:2, 0:1] = Ba
    B[2:3, 1:2] = Bs
    rows, col_x, col_v = chamber_pressure_rows(p)
    C = np.zeros((len(OUTPUTS), n))
    roll_row, bounce_row = his.C[3], his.C[2]
    s = p.b if sensor_half_spacing_m is None else sensor_half_spacing_m
    C[_O["roll_angle"], 3:] = roll_row
    C[_O["bounce"], 3:] = bounce_row
    C[_O["lvdt_left"], 3:] = bounce_row - s * roll_row
    C[_O["lvdt_right"], 3:] = bounce_row + s * roll_row
    for name, i in (("pressure_left", 0), ("pressure_right", 1)):
        C[_O[name], 3:] = rows[i]
        C[_O[name], 1] = col_x[i]
        C[_O[name], 0] = col_v[i] * METRES_PER_RADIAN
    C[_O["differential_pressure"]] = C[_O["pressure_left"]] - C[_O["pressure_right"]]
    _actuator_outputs(C)
    states = ("motor_speed", "actuator_displacement", "roll_moment") + tuple(his.state_labels)
    return linear_model(A, B, C, np.zeros((len(OUTPUTS), 2)), INPUTS, OUTPUTS, states)


def rig_model(plant_model: str, p: RigParameters, sensor_half_spacing_m: float = 0.7,
              servo_bandwidth_hz: float = DEFAULT_SERVO_BANDWIDTH_HZ) -> StateSpace:
    """The emulated rig's continuous model.

    Parameters
    ----------
    plant_model : {"identified", "physical"}
        The RIG.md §8 identified twin, or the first-principles model of §3–5.
    p : RigParameters
        Parameters of the physical model (unused by the twin).
    sensor_half_spacing_m : float
        Half the LVDTs' lateral spacing [m] (roll ↔ displacements).
    servo_bandwidth_hz : float
        Servo bandwidth [Hz], passed to either model (the drive keeps its default time constant).

    Returns
    -------
    StateSpace
        Inputs, outputs and states named as ``ahis_plant_sim.core.rig`` uses them (SI).

    Raises
    ------
    ValueError
        for an unknown ``plant_model``.
    """
    if plant_model == "identified":
        return identified_model(sensor_half_spacing_m, servo_bandwidth_hz=servo_bandwidth_hz)
    if plant_model == "physical":
        return physical_model(p, sensor_half_spacing_m, servo_bandwidth_hz=servo_bandwidth_hz)
    raise ValueError(f"plant_model must be one of {', '.join(PLANT_MODELS)}, got {plant_model!r}")


_DISPLACEMENT_BIT = limit_bit("actuator_displacement")


def _binding_command_bits() -> int:
    """Bits of the limits that bind when the motor-speed command is clipped."""
    speed = MAX_MOTOR_SPEED_RAD_S * METRES_PER_RADIAN
    bits = 0
    for name, value in (("motor_speed", MAX_MOTOR_SPEED_RAD_S), ("actuator_speed", speed),
                        ("volumetric_flow", ACTUATOR_AREA_M2 * speed)):
        if value >= limit_value(name) * (1 - 1e-9):
            bits |= limit_bit(name)
    return bits


_COMMAND_BITS = _binding_command_bits()


@dataclass
class RigTruth:
    """Ground truth of the last tick (what PlantTruth carries)."""

    roll_angle_rad: float = 0.0
    bounce_m: float = 0.0
    actuator_displacement_m: float = 0.0
    actuator_speed_m_s: float = 0.0
    motor_speed_rad_s: float = 0.0
    motor_speed_command_rad_s: float = 0.0
    roll_moment_nm: float = 0.0
    differential_pressure_pa: float = 0.0
    limit_flags: int = 0


_BITS = {name: limit_bit(name) for name in ("differential_pressure", "axial_load",
                                             "mechanical_power", "motor_torque")}


class RigEmulator:
    """Steps the emulated rig one tick at a time (deterministic for a given seed).

    Usage per tick k: :meth:`sample` (ADC voltages of the state at t_k), then
    :meth:`step` with the commands applied over [t_k, t_k+1). One tick is one
    matrix product [x_k+1; y_k+1] = [[Φ, Γ], [CΦ, CΓ]]·[x_k; u_k] plus scalar logic.
    """

    def __init__(self, plant_model: str, rig: RigParameters, sensors: SensorConfig,
                 seed: int = 0, Ts: float = TICK_PERIOD_S,
                 servo_bandwidth_hz: float = DEFAULT_SERVO_BANDWIDTH_HZ):
        self.plant_model = plant_model
        self.rig = rig
        self.model = rig_model(plant_model, rig, sensors.lvdt_half_spacing_m, servo_bandwidth_hz)
        self.discrete = discretise(self.model, Ts)
        self.Ts = Ts
        n = self.model.nstates
        self._n = n
        Phi, Gamma, C = self.discrete.A, self.discrete.B, self.model.C
        self._big = np.vstack([np.hstack([Phi, Gamma]), np.hstack([C @ Phi, C @ Gamma])])
        self._xu = np.zeros(n + 2)
        self._result = np.zeros(n + len(OUTPUTS))
        self._y: list[float] = [0.0] * len(OUTPUTS)
        self.sensors = SensorChain(sensors, np.random.default_rng(seed))
        self.working_pressure_pa = rig.P
        self.k = 0
        self.motor_speed_command_rad_s = 0.0     # latest accepted (finite) command
        self.roll_moment_command_nm = 0.0
        self.rejected_commands = 0
        self.stop_reason = ""
        self.truth = RigTruth()
        self._dp_limit = limit_value("differential_pressure")
        self._axial_limit = limit_value("axial_load")
        self._power_limit = limit_value("mechanical_power")
        self._torque_per_pa = ACTUATOR_AREA_M2 * BALL_SCREW_LEAD_M / (2 * math.pi * BALL_SCREW_EFFICIENCY)
        self._torque_limit = limit_value("motor_torque")
        self._outputs(0)

    # -- commands --------------------------------------------------------------
    def set_motor_speed_command(self, value_rad_s: float) -> bool:
        """Hold a new motor-speed command; NaN/inf is ignored (counted). Returns accepted.

        Parameters
        ----------
        value_rad_s : float
            Motor-speed command ω_cmd [rad/s]; clipped at the limits only in :meth:`step`.

        Returns
        -------
        bool
            True if ``value_rad_s`` is now the held command; False for NaN/inf, which keeps the last
            command and adds one to ``rejected_commands``.
        """
        if not math.isfinite(value_rad_s):
            self.rejected_commands += 1
            return False
        self.motor_speed_command_rad_s = float(value_rad_s)
        return True

    def set_roll_moment_command(self, value_nm: float) -> bool:
        """Hold a new roll-moment command [N·m]; NaN/inf is ignored (counted).

        Parameters
        ----------
        value_nm : float
            Commanded roll moment M_cmd [N·m]; held within ±MAX_ROLL_MOMENT_NM (the actuator's
            limit, ``ahis_common.limits``), whoever publishes it.

        Returns
        -------
        bool
            True if accepted (perhaps clipped to ±MAX_ROLL_MOMENT_NM); False for NaN/inf: the moment
            command stays as it was and ``rejected_commands`` grows by one.
        """
        if not math.isfinite(value_nm):
            self.rejected_commands += 1
            return False
        self.roll_moment_command_nm = min(max(float(value_nm), -MAX_ROLL_MOMENT_NM), MAX_ROLL_MOMENT_NM)
        return True

    @property
    def stopped(self) -> bool:
        return bool(self.stop_reason)

    @property
    def state(self) -> np.ndarray:
        return self._xu[:self._n].copy()

    # -- ticking ---------------------------------------------------------------
    def sample(self) -> list[float]:
        """ADC voltages (lvdt_left, lvdt_right, pressure_left, pressure_right) at t_k;
        ``self.sensors.saturated_channels`` has the clip bits.

        Returns
        -------
        list of float
            The four quantised ADC voltages [V] (``self.sensors.voltages``, reused each tick).
        """
        y = self._y
        P = self.working_pressure_pa
        return self.sensors.sample(y[2], y[3], P + y[5], P + y[6])

    def step(self) -> None:
        """Advance from t_k to t_k+1 with the held commands (limits and stops applied)."""
        n = self._n
        xu = self._xu
        y = self._y
        flags = 0
        command = 0.0 if self.stop_reason else self.motor_speed_command_rad_s
        if command > MAX_MOTOR_SPEED_RAD_S:
            command = MAX_MOTOR_SPEED_RAD_S
            flags |= _COMMAND_BITS
        elif command < -MAX_MOTOR_SPEED_RAD_S:
            command = -MAX_MOTOR_SPEED_RAD_S
            flags |= _COMMAND_BITS
        # end stop: never drive further into the ±100 mm limit
        x_a = y[7]
        if x_a >= DISPLACEMENT_LIMIT_M and command >= 0.0:
            command = 0.0
            if y[9] > 0.0:
                xu[0] = 0.0
            flags |= _DISPLACEMENT_BIT
        elif x_a <= -DISPLACEMENT_LIMIT_M and command <= 0.0:
            command = 0.0
            if y[9] < 0.0:
                xu[0] = 0.0
            flags |= _DISPLACEMENT_BIT
        xu[n] = command
        xu[n + 1] = self.roll_moment_command_nm
        res = self._result
        np.dot(self._big, xu, out=res)
        xu[:n] = res[:n]
        self._y = y = res[n:].tolist()
        if y[7] > DISPLACEMENT_LIMIT_M or y[7] < -DISPLACEMENT_LIMIT_M:
            xu[1] = DISPLACEMENT_LIMIT_M if y[7] > 0 else -DISPLACEMENT_LIMIT_M
            xu[0] = 0.0
            flags |= _DISPLACEMENT_BIT
            self._y = np.dot(self.model.C, xu[:n]).tolist()
        self.k += 1
        self._outputs(flags)

    def _outputs(self, flags: int) -> None:
        if flags == 0 and self.k == 0:
            self._y = np.dot(self.model.C, self._xu[:self._n]).tolist()
        y = self._y
        t = self.truth
        t.roll_angle_rad = y[0]
        t.bounce_m = y[1]
        dp = y[4]
        t.differential_pressure_pa = dp
        t.actuator_displacement_m = y[7]
        t.actuator_speed_m_s = y[8]
        t.motor_speed_rad_s = y[9]
        t.roll_moment_nm = y[10]
        t.motor_speed_command_rad_s = self.motor_speed_command_rad_s
        adp = abs(dp)
        if adp >= self._dp_limit:
            flags |= _BITS["differential_pressure"]
        if adp * ACTUATOR_AREA_M2 >= self._axial_limit:
            flags |= _BITS["axial_load"]
        if abs(dp * ACTUATOR_AREA_M2 * y[8]) >= self._power_limit:
            flags |= _BITS["mechanical_power"]
        if adp * self._torque_per_pa >= self._torque_limit:
            flags |= _BITS["motor_torque"]
        t.limit_flags = flags

    def output(self, name: str) -> float:
        """Current value of one of :data:`OUTPUTS` (SI, pressures about P).

        Parameters
        ----------
        name : str
            An output name from :data:`OUTPUTS`.

        Returns
        -------
        float
            The output at the current tick [rad, m, Pa, m/s, rad/s or N·m, by output].

        Raises
        ------
        KeyError
            For a name not in :data:`OUTPUTS`.
        """
        return float(self._y[_O[name]])
