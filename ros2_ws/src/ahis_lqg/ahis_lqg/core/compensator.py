"""The per-tick compensator (RIG.md §7): estimator update → control law → limits.

Hot path in plain numpy on preallocated arrays (no python-control), one call
per roll measurement. Model units inside (``input_unit`` / ``output_unit`` of
the design, normally command units and mrad); :meth:`Compensator.tick_si` does
the unit conversion at the edge so the node and the offline simulation run
exactly the same arithmetic.

Per tick k (current-estimate form, see ahis_lqg.core.design):

    e   = y_k − C x̂⁻                 x̂ = x̂⁻ + M e          u_law = −K x̂
    u_k = sat(u_law + bumpless offset + excitation)       (or 0: disarmed/tripped/NaN)
    x̂⁻ ← Ad x̂ + Bd u_k + Lw e        (fed the command actually applied)

Every law's state keeps tracking in every mode, so a mode change starts from a
consistent state; the step between the old and the new law's command is faded
out linearly over ``bumpless_ticks`` (bumpless transfer).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.signal as sig

from ahis_common.limits import MAX_CONTROLLER_MOTOR_SPEED_RAD_S
from ahis_common.paramfile import Field, load_parameters
from ahis_common.model_units import UNIT_TO_SI
from ahis_common.paths import config_dir

MODES = ("passive", "lqg", "pid", "integral")


class CompensatorError(ValueError):
    pass


class LqgLaw:
    """Current-estimate LQG law with its state x̂⁻ (a-priori estimate)."""

    def __init__(self, Ad, Bd, C, K, M, Lw):
        self.Ad = np.ascontiguousarray(Ad, dtype=float)
        self.Bd = np.ascontiguousarray(np.asarray(Bd, dtype=float).ravel())
        self.C = np.ascontiguousarray(np.asarray(C, dtype=float).ravel())
        self.K = np.ascontiguousarray(np.asarray(K, dtype=float).ravel())
        self.M = np.ascontiguousarray(np.asarray(M, dtype=float).ravel())
        self.Lw = np.ascontiguousarray(np.asarray(Lw, dtype=float).ravel())
        self.x_prior = np.zeros(self.Ad.shape[0])
        self.x_post = np.zeros(self.Ad.shape[0])
        self._e = 0.0

    def reset(self) -> None:
        """Zero the a-priori and a-posteriori estimates and the innovation."""
        self.x_prior[:] = 0.0
        self.x_post[:] = 0.0
        self._e = 0.0

    def update(self, y: float) -> float:
        """Measurement update x̂ = x̂⁻ + M e, e = y − C x̂⁻; returns the law's command −K x̂.

        Parameters
        ----------
        y : float
            Roll measurement y_k in the design's output unit (normally mrad), finite.

        Returns
        -------
        float
            u_law = −K x̂[k|k] in the design's input unit (normally command units), before limits.
        """
        self._e = y - float(self.C @ self.x_prior)
        np.multiply(self.M, self._e, out=self.x_post)
        self.x_post += self.x_prior
        return -float(self.K @ self.x_post)

    def predict_only(self) -> None:
        """No measurement (NaN): the a-posteriori estimate is the prior."""
        self._e = 0.0
        self.x_post[:] = self.x_prior

    def advance(self, u_applied: float) -> None:
        """Time update x̂⁻ ← Ad x̂ + Bd u + Lw e with the command actually applied.

        Parameters
        ----------
        u_applied : float
            Command applied this tick (after limits), in the design's input unit (normally command units).
        """
        self.x_prior = self.Ad @ self.x_post + self.Bd * u_applied + self.Lw * self._e

    @property
    def estimate(self) -> np.ndarray:
        return self.x_post


class PidLaw:
    """Velocity-form PID C(s) = s·Kp + Ki + s²·Kd on the elliptic-filtered roll (RIG.md §7).

    The filter is 2nd-order elliptic low pass, 0.1 dB ripple, cut-off 1 Hz (the
    source's notes); stop-band 40 dB (not given in the source). Discretised at
    the tick: s → backward difference. u = −plant_sign·C(s)·y, so with the
    negative command sign of eq 8.2 / the twin (plant_sign = −1) it is negative
    feedback.
    """

    def __init__(self, kp: float, ki: float, kd: float, ts: float, plant_sign: float = -1.0,
                 cutoff_hz: float = 1.0, ripple_db: float = 0.1, stop_db: float = 40.0):
        self.kp, self.ki, self.kd, self.ts, self.sign = kp, ki, kd, ts, plant_sign
        self.sos = sig.ellip(2, ripple_db, stop_db, cutoff_hz, btype="low", fs=1.0 / ts, output="sos")
        self.zi = np.zeros((self.sos.shape[0], 2))
        self.y1 = self.y2 = 0.0
        self._primed = 0

    def reset(self) -> None:
        """Zero the filter state and the derivative memory (the next update primes it again)."""
        self.zi[:] = 0.0
        self.y1 = self.y2 = 0.0
        self._primed = 0

    def update(self, y: float) -> float:
        """Filter ``y`` and return the PID command −plant_sign·(Kp·ẏf + Ki·yf + Kd·ÿf).

        Parameters
        ----------
        y : float
            Roll measurement in model output units (normally mrad), finite.

        Returns
        -------
        float
            Command in model input units (normally command units), before limits; the derivatives of the
            filtered roll yf are backward differences over ts (zero on the first call: no derivative kick).
        """
        yf = 0.0
        for i, (b0, b1, b2, _a0, a1, a2) in enumerate(self.sos):  # direct form II transposed
            z0, z1 = self.zi[i]
            yf = b0 * y + z0
            self.zi[i, 0] = b1 * y - a1 * yf + z1
            self.zi[i, 1] = b2 * y - a2 * yf
            y = yf
        if not self._primed:  # no derivative kick from the zero initial state
            self.y1 = self.y2 = yf
            self._primed = 1
        d1 = (yf - self.y1) / self.ts
        d2 = (yf - 2 * self.y1 + self.y2) / (self.ts * self.ts)
        self.y2, self.y1 = self.y1, yf
        return -self.sign * (self.kp * d1 + self.ki * yf + self.kd * d2)

    def predict_only(self) -> None:
        """No measurement (NaN): nothing to do; the filter and the derivative memory hold."""
        pass

    def advance(self, u_applied: float) -> None:
        """No-op: the PID has no model state to advance (same interface as :class:`LqgLaw`).

        Parameters
        ----------
        u_applied : float
            Command applied this tick, model input units (unused).
        """
        pass


@dataclass
class TickResult:
    motor_speed_rad_s: float        # command to publish (after limits) [rad/s]
    excitation_rad_s: float         # excitation part applied [rad/s]
    unsaturated_rad_s: float        # what the law + excitation asked for [rad/s]
    saturated: bool
    nan_measurement: bool
    command_model: float            # applied command in model units


class Compensator:
    """Mode switching, arming, limits, excitation and bumpless transfer around the laws."""

    def __init__(self, lqg: LqgLaw | None, pid: PidLaw | None, integral: PidLaw | None, ts: float,
                 input_unit: str = "command_unit", output_unit: str = "mrad",
                 max_motor_speed_rad_s: float = MAX_CONTROLLER_MOTOR_SPEED_RAD_S, bumpless_s: float = 0.1):
        try:
            self.cmd_scale = UNIT_TO_SI[input_unit]      # rad/s per model command unit
            self.roll_scale = UNIT_TO_SI[output_unit]    # rad per model roll unit
        except KeyError as exc:
            raise CompensatorError(f"unknown unit {exc.args[0]!r}; known: {', '.join(UNIT_TO_SI)}") from None
        self.laws = {"lqg": lqg, "pid": pid, "integral": integral}
        self.ts = ts
        self.set_command_limit(max_motor_speed_rad_s)
        self.mode = "passive"
        self.armed = False
        self.tripped = False
        self.bumpless_ticks = int(round(bumpless_s / ts))   # 0: no fade
        self._offset = 0.0
        self._offset_step = 0.0
        self._last_law_output = 0.0
        self._last_applied = 0.0
        self._pending_transfer = False
        self.saturation_count = 0
        self.nan_count = 0

    def set_command_limit(self, max_motor_speed_rad_s: float) -> None:
        """The clamp on the published command (law + excitation) [rad/s].

        Parameters
        ----------
        max_motor_speed_rad_s : float
            Clamp [rad/s], in (0, MAX_CONTROLLER_MOTOR_SPEED_RAD_S]; also kept in model input units as
            ``limit_model``.

        Raises
        ------
        CompensatorError
            For a limit outside that range.
        """
        if not 0 < max_motor_speed_rad_s <= MAX_CONTROLLER_MOTOR_SPEED_RAD_S * (1 + 1e-12):
            raise CompensatorError(f"motor-speed limit must be in (0, {MAX_CONTROLLER_MOTOR_SPEED_RAD_S:.6g}] rad/s "
                                   f"(ahis_common.limits.MAX_CONTROLLER_MOTOR_SPEED_RAD_S, below the safety "
                                   f"trip level), got {max_motor_speed_rad_s}")
        self.limit_model = max_motor_speed_rad_s / abs(self.cmd_scale)
        self.max_motor_speed_rad_s = max_motor_speed_rad_s

    # ---------------------------------------------------------------- modes
    def set_mode(self, mode: str, lqg: LqgLaw | None = None) -> None:
        """Change mode (bumpless). ``lqg``: a new LQG law for mode 'lqg' (starts from zero state).

        Parameters
        ----------
        mode : str
            One of MODES: 'passive', 'lqg', 'pid', 'integral'.
        lqg : LqgLaw or None
            A new LQG law to install (None: keep the current one). If its Ad, Bd and C equal the running
            law's, it takes over the running estimate; otherwise it keeps its own state.

        Raises
        ------
        CompensatorError
            For an unknown mode, or a law mode with no law configured (and no ``lqg`` given).
        """
        if mode not in MODES:
            raise CompensatorError(f"unknown mode {mode!r}; known: {', '.join(MODES)}")
        if mode in ("lqg", "pid", "integral") and self.laws[mode] is None \
                and not (mode == "lqg" and lqg is not None):
            raise CompensatorError(f"mode {mode!r} has no law configured")
        if lqg is not None:
            old = self.laws["lqg"]
            if old is not None and old.Ad.shape == lqg.Ad.shape and np.array_equal(old.Ad, lqg.Ad) \
                    and np.array_equal(old.Bd, lqg.Bd) and np.array_equal(old.C, lqg.C):
                # same model (e.g. moderate -> aggressive): the running estimate stays valid
                lqg.x_prior[:] = old.x_prior
                lqg.x_post[:] = old.x_post
            self.laws["lqg"] = lqg
        if mode != self.mode or lqg is not None:
            self._pending_transfer = True
        self.mode = mode

    def arm(self, armed: bool) -> None:
        """Arm or disarm the loop; a change starts a bumpless transfer.

        Parameters
        ----------
        armed : bool
            True: the active law's command reaches the plant; False: disarmed.

        Raises
        ------
        CompensatorError
            When arming while the safety is tripped.
        """
        if armed and self.tripped:
            raise CompensatorError("safety is tripped: reset the safety monitor before arming")
        if armed != self.armed:
            self._pending_transfer = True
        self.armed = armed

    def trip(self, tripped: bool) -> None:
        """Set the safety-trip state; a trip also disarms.

        Parameters
        ----------
        tripped : bool
            True: tripped (command 0, excitation off, disarmed); False clears the trip without re-arming.
        """
        self.tripped = tripped
        if tripped:
            self.armed = False

    # ---------------------------------------------------------------- tick
    def tick(self, y: float, excitation: float = 0.0) -> tuple[float, float, bool, bool]:
        """One tick in model units: (applied command, unsaturated command, saturated, nan).

        Parameters
        ----------
        y : float
            Roll measurement in model output units (normally mrad); not finite: no measurement (the
            estimators predict only and the command is 0).
        excitation : float
            Excitation added to the command, model input units (normally command units); applied only when
            not tripped and armed or in passive mode.

        Returns
        -------
        applied : float
            Command after the ±``limit_model`` clamp, model input units (0 on NaN, when tripped, or when
            disarmed in a law mode).
        requested : float
            The command before the clamp.
        saturated : bool
            The clamp changed the command.
        nan : bool
            ``y`` was not finite.
        """
        nan = not math.isfinite(y)
        outputs = {}
        for name, law in self.laws.items():
            if law is None:
                continue
            if nan:
                law.predict_only()
            else:
                outputs[name] = law.update(y)
        law_out = 0.0 if self.mode == "passive" else outputs.get(self.mode, 0.0)
        if self._pending_transfer and self.bumpless_ticks > 0:
            # start the fade from the command applied last tick
            self._offset = self._last_applied - law_out - (excitation if self._excitation_on() else 0.0)
            self._offset_step = self._offset / self.bumpless_ticks
            self._pending_transfer = False
        self._pending_transfer = False
        active = self.armed and not self.tripped and self.mode != "passive"
        exc_on = self._excitation_on()
        if nan or self.tripped or not (active or self.mode == "passive"):
            requested = 0.0
            self._offset = 0.0
        else:
            requested = (law_out if active else 0.0) + self._offset + (excitation if exc_on else 0.0)
            if self._offset != 0.0:
                self._offset -= self._offset_step
                if abs(self._offset) <= abs(self._offset_step) * 0.5:
                    self._offset = 0.0
        applied = min(max(requested, -self.limit_model), self.limit_model)
        saturated = applied != requested
        if saturated:
            self.saturation_count += 1
        if nan:
            self.nan_count += 1
        for law in self.laws.values():
            if law is not None:
                law.advance(applied)
        self._last_applied = applied
        self._last_law_output = law_out
        return applied, requested, saturated, nan

    def observe(self, y: float = math.nan) -> None:
        """A tick whose command is not sent: the estimators take the measurement ``y`` (model
        units; NaN: none) and step with the command the plant holds meanwhile (the last applied).

        For gaps in the reading sequence (:meth:`predict_through`) and for readings a caller
        does not answer: without it an estimator steps once per command it sends, not once per
        tick, and its model time falls behind the plant's (with 35 % of samples dropped in
        bursts the idle armed loop goes unstable: benchmarks/loop_delay_drop_study.py).

        Parameters
        ----------
        y : float, optional
            Roll measurement in model output units (normally mrad); NaN (default): none, predict only.
        """
        finite = math.isfinite(y)
        for law in self.laws.values():
            if law is not None:
                if finite:
                    law.update(y)
                else:
                    law.predict_only()
                law.advance(self._last_applied)

    def predict_through(self, missed_ticks: int) -> None:
        """Ticks whose measurement never arrived (a gap in the sequence): :meth:`observe` without one.

        Parameters
        ----------
        missed_ticks : int
            Number of ticks without a measurement; ≤ 0 does nothing.
        """
        for _ in range(max(0, int(missed_ticks))):
            self.observe()

    def _excitation_on(self) -> bool:
        """Excitation reaches the plant when armed, or in passive mode (open-loop identification)."""
        return not self.tripped and (self.armed or self.mode == "passive")

    def tick_si(self, roll_angle_rad: float, excitation_rad_s: float = 0.0) -> TickResult:
        """:meth:`tick` with SI in and out (the node and the offline simulation call this).

        Parameters
        ----------
        roll_angle_rad : float
            Roll measurement [rad]; not finite: no measurement.
        excitation_rad_s : float
            Excitation added to the motor-speed command [rad/s].

        Returns
        -------
        TickResult
            Applied (clamped) and unsaturated motor-speed commands [rad/s], the excitation passed on
            [rad/s] (0 when it does not reach the plant or on NaN), the saturated and NaN flags and the
            applied command in model units.
        """
        y = roll_angle_rad / self.roll_scale
        exc = excitation_rad_s / self.cmd_scale
        applied, requested, saturated, nan = self.tick(y, exc)
        exc_applied = excitation_rad_s if (self._excitation_on() and not nan) else 0.0
        return TickResult(applied * self.cmd_scale, exc_applied, requested * self.cmd_scale,
                          saturated, nan, applied)

    def observe_si(self, roll_angle_rad: float) -> None:
        """:meth:`observe` with the measurement in SI [rad].

        Parameters
        ----------
        roll_angle_rad : float
            Roll measurement [rad]; NaN: none.
        """
        self.observe(roll_angle_rad / self.roll_scale)

    @property
    def state_estimate(self) -> np.ndarray:
        law = self.laws.get("lqg")
        return law.estimate if law is not None else np.zeros(0)


def simulate(comp: Compensator, roll_angle_rad: np.ndarray, excitation_rad_s: np.ndarray | None = None) -> np.ndarray:
    """Offline run of a compensator over a recorded roll sequence: motor-speed commands [rad/s].

    Parameters
    ----------
    comp : Compensator
        The compensator, in the mode and arming wanted; its state carries on (it is not reset).
    roll_angle_rad : np.ndarray
        Roll measurement per tick [rad].
    excitation_rad_s : np.ndarray or None
        Excitation per tick [rad/s]; None: zero.

    Returns
    -------
    np.ndarray
        Applied motor-speed command per tick [rad/s] (as many as the shorter of the two sequences).
    """
    exc = np.zeros(len(roll_angle_rad)) if excitation_rad_s is None else excitation_rad_s
    return np.array([comp.tick_si(float(y), float(e)).motor_speed_rad_s for y, e in zip(roll_angle_rad, exc)])


# ------------------------------------------------------------ construction

CONFIG_SCHEMA = {
    "mode": Field("str", choices=MODES, doc="mode at start (RIG.md §7); change it with /compensator/set_mode"),
    "preset": Field("str", doc="LQG design preset at start (RIG.md §7.3)"),
    "q33": Field("float", check="positive", doc="LQR weight on the third state (RIG.md eq. 7.5)"),
    "noise": Field("str", choices=("sensor", "printed"), doc="Kalman noise covariances: from the sensor model or as printed in the research"),
    "pid_kp": Field("float", doc="PID proportional gain [rad/s per rad]"),
    "pid_ki": Field("float", doc="PID integral gain [rad/s per rad s]"),
    "pid_kd": Field("float", doc="PID derivative gain [rad/s per rad/s]"),
    "integral_ki": Field("float", doc="integral-only controller gain [rad/s per rad s]"),
    "plant_sign": Field("float", choices=(-1.0, 1.0), doc="sign of motor speed -> roll (RIG.md §8)"),
    "bumpless_s": Field("float", check="nonnegative", doc="ramp time of a mode change [s]"),
    "watchdog_s": Field("float", check="positive", doc="no roll reading this long: stale, disarm [s] (writable at run time)"),
    "status_rate_hz": Field("float", check="positive", doc="/compensator/status rate [Hz]"),
    "safety_timeout_s": Field("float", check="nonnegative",
                              doc="no /safety/status this long: arming and excitation refused, and an armed or "
                                  "exciting compensator trips (zero command); 0 = no safety monitor required [s]"),
    "max_motor_speed_rad_s": Field("float", check=lambda v: None if
                                   0 <= v <= MAX_CONTROLLER_MOTOR_SPEED_RAD_S else
                                   f"must be in [0, {MAX_CONTROLLER_MOTOR_SPEED_RAD_S:.6g}] rad/s "
                                   "(0 = ahis_common.limits.MAX_CONTROLLER_MOTOR_SPEED_RAD_S)",
                                   doc="command clamp [rad/s]; 0 = the rig's controller limit (RIG.md §6)"),
}
"""The compensator node's parameters: types, bounds; their defaults are the installed
ahis_lqg/config/compensator.yaml's (:func:`installed_config`)."""


def load_config(path: str | Path) -> dict:
    """A compensator parameter file (``compensator: ros__parameters:``), checked against
    CONFIG_SCHEMA (every key); ParameterFileError names the bad line.

    Parameters
    ----------
    path : str or Path
        The compensator parameter file (YAML).

    Returns
    -------
    dict
        The parameters by CONFIG_SCHEMA name.
    """
    return load_parameters(path, CONFIG_SCHEMA, section="compensator")


def installed_config() -> dict:
    """The installed compensator.yaml: the node's defaults (the one place they are written).

    Returns
    -------
    dict
        Every CONFIG_SCHEMA key with the installed file's value.
    """
    return load_config(config_dir("ahis_lqg") / "compensator.yaml")


def lqg_law_for(preset: str, ts: float, q33: float = 1.0, noise: str = "sensor") -> tuple[LqgLaw, dict]:
    """The LQG law of a runnable preset or of a compensator parameter file, and its description.

    Raises presets.UnknownPresetError / ParameterFileError / CompensatorError with the reason.

    Parameters
    ----------
    preset : str
        A runnable preset ('moderate', 'aggressive') or the path of a compensator parameter file
        (ending .yaml/.yml or containing '/'), which must be in command_unit/mrad.
    ts : float
        Tick period [s]; a file must have been designed for it (within 1e-12 s).
    q33 : float
        A preset's LQR weight on the third state (RIG.md eq. 7.5); unused for a file.
    noise : str
        A preset's Kalman noise, 'sensor' or 'printed'; unused for a file.

    Returns
    -------
    law : LqgLaw
        The law, in model units.
    info : dict
        'preset', 'input_unit', 'output_unit', 'ts' [s]; for a file also 'max_motor_speed_rad_s' [rad/s].
    """
    from ahis_lqg.core import compfile, presets
    if preset in presets.PRESETS:
        if preset not in presets.RUNNABLE_PRESETS:
            raise CompensatorError(f"preset {preset!r} commands actuator displacement (chapter-4 design on the "
                                   "physical model); the rig's drive takes a motor speed, so it cannot run here")
        d = presets.preset_design(preset, ts=ts, q33=q33, noise=noise)
        return LqgLaw(d.Ad, d.Bd, d.C, d.K, d.M, d.Lw), {"preset": preset, "input_unit": d.input_unit,
                                                         "output_unit": d.output_unit, "ts": ts}
    if not (preset.endswith(".yaml") or preset.endswith(".yml") or "/" in preset):
        raise presets.UnknownPresetError(f"unknown preset {preset!r}; known: {', '.join(presets.RUNNABLE_PRESETS)} "
                                         "or a compensator parameter file path (.yaml)")
    p = compfile.load(preset)
    if abs(p["ts"] - ts) > 1e-12:
        raise CompensatorError(f"{preset}: designed for Ts = {p['ts']} s, the rig ticks at {ts} s")
    if (p["input_unit"], p["output_unit"]) != ("command_unit", "mrad"):
        # the node's conversions are per compensator; keep one unit pair per running compensator
        raise CompensatorError(f"{preset}: units {p['input_unit']}/{p['output_unit']}; the node runs "
                               "command_unit/mrad compensators (research units)")
    return LqgLaw(p["Ad"], p["Bd"], p["C"], p["K"], p["M"], p["Lw"]), {
        "preset": preset, "input_unit": p["input_unit"], "output_unit": p["output_unit"], "ts": p["ts"],
        "max_motor_speed_rad_s": p["max_motor_speed_rad_s"]}


def command_limit(cfg_limit_rad_s: float, law_info: dict | None = None) -> float:
    """The motor-speed clamp in force: the smallest of the rig's controller limit, the node
    configuration's (0 = none) and the loaded compensator file's [rad/s].

    Parameters
    ----------
    cfg_limit_rad_s : float
        The configuration's ``max_motor_speed_rad_s`` [rad/s]; 0: none of its own.
    law_info : dict or None
        What :func:`lqg_law_for` returned; its ``max_motor_speed_rad_s`` [rad/s] applies when present
        and non-zero.

    Returns
    -------
    float
        The clamp [rad/s].
    """
    limit = MAX_CONTROLLER_MOTOR_SPEED_RAD_S
    if cfg_limit_rad_s:
        limit = min(limit, cfg_limit_rad_s)
    if law_info and law_info.get("max_motor_speed_rad_s"):
        limit = min(limit, float(law_info["max_motor_speed_rad_s"]))
    return limit


def build(cfg: dict, ts: float, lqg: LqgLaw | None, law_info: dict | None = None) -> Compensator:
    """A Compensator from the node's configuration (the node and the offline simulation use this).

    ``law_info`` is what :func:`lqg_law_for` returned with ``lqg``: a compensator
    file's own ``max_motor_speed_rad_s`` lowers the clamp (see :func:`command_limit`).

    Parameters
    ----------
    cfg : dict
        The node configuration by CONFIG_SCHEMA name (a missing key: the installed file's); used here:
        pid_kp, pid_ki, pid_kd, integral_ki, plant_sign, max_motor_speed_rad_s, bumpless_s.
    ts : float
        Tick period [s].
    lqg : LqgLaw or None
        The LQG law (None: no 'lqg' mode).
    law_info : dict or None
        What :func:`lqg_law_for` returned with ``lqg``.

    Returns
    -------
    Compensator
        In 'passive' mode, disarmed, units command_unit/mrad, with the PID and integral laws.
    """
    c = {**installed_config(), **cfg}
    pid = PidLaw(c["pid_kp"], c["pid_ki"], c["pid_kd"], ts, c["plant_sign"])
    integral = PidLaw(0.0, c["integral_ki"], 0.0, ts, c["plant_sign"])
    limit = command_limit(c["max_motor_speed_rad_s"], law_info)
    return Compensator(lqg, pid, integral, ts, max_motor_speed_rad_s=limit, bumpless_s=c["bumpless_s"])
