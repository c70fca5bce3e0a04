"""The safety monitor's core: RIG.md §5 quantities vs the §6 limits, latched trips, peaks.

No rclpy here: the node feeds it plain numbers and the time, and publishes
what :meth:`SafetyMonitor.snapshot` returns.

What is measured, and why it is conservative
--------------------------------------------
The real rig has no actuator position sensor, so the actuator state comes from
the motor-speed *command* u (the drive filters it with a first-order lag,
RIG.md §1, before the ball screw turns it into actuator motion):

- actuator speed ``v_cmd = u·lead/(2π)`` (RIG.md §5, Ω = Δẋ_a/lead). The drive's
  first-order filter has unit DC gain and a non-negative impulse response, so
  the true speed is a weighted mean of past commands: ``|v_true| ≤ max |v_cmd|``
  over the past. Checking every command against a threshold below the limit
  therefore bounds the true speed (and flow a3·v, and power F_a·v) below it.
- actuator displacement ``x_cmd = Σ v_cmd·Ts`` (the integral of the command over
  the ticks, reset at a run start or by the reset service). For a first-order
  lag τ starting from rest, ``x_true(t) = x_cmd(t) − τ·v_true(t)``: the true
  displacement trails the integral while moving outwards, and where it peaks
  (v_true = 0) it equals it. A motor stopped through the drive filter coasts
  ``τ·v_true`` further — exactly to ``x_cmd``. So the only travel the integral
  does not already contain is what the commands still applied between the trip
  and the plant's stop add: the prediction ``x_cmd + v_cmd·horizon`` with a
  horizon covering that latency (a few ticks; 20 ms in safety.yaml) is the predictive
  check.
- differential pressure ΔP from /sensors/pressure, and from it the axial load
  F_a = ΔP·a3 and the motor torque T = F_a·lead/(2πη) (eq 2.10, η assumed 0.9,
  see ahis_common.limits). ΔP follows the actuator displacement (eq 4.27, S_h's
  third column), and the true displacement still has ``τ·v_true`` to go when the
  motor is stopped through the drive filter (plus the latency's worth of
  command). So the prediction is
  ``|ΔP| + k_p·(τ·|v̂_true| + |v_cmd|·horizon) + max(0, d|ΔP|/dt)·horizon``:
  v̂_true is the drive filter (τ = 1/DRIVE_POLE_RAD_S = 91 ms, RIG.md §8) run on
  the commands, k_p an upper bound of the quasi-static ΔP per actuator travel
  (4e7 Pa/m in safety.yaml: the identified u→Δp DC gain is 40.06/169.6 bar/mm =
  2.4e7 Pa/m, the physical model's ≈ 3.5e7 Pa/m), and the slope (least squares
  over a short window; ~30 dB SNR, RIG.md §9) covers fast measured dynamics
  over the latency. Without the coasting term the emulated rig's true ΔP
  overshoots the limit by ~6 % after a trip at 90 % (tests/safety/test_safety_vs_plant_truth.py).

Every quantity trips at ``trip_fraction`` (0.9 in safety.yaml) of its limit, warns at
``ahis_common.limits.WARN_FRACTION`` (0.8): the margin covers what the
prediction cannot (the body's own motion after the stop, sensor noise).

Watchdogs: a stale pressure or LVDT stream (no reading for ``stale_timeout_s``
while the system is armed or commanding; a stream not yet heard from counts from the
monitor's start, so one that discovery brings a moment after arming is not stale), a
motor-command stream that stops while the controller is armed and the rig is ticking,
and any non-finite value trip too.

Reset policy (decided here, documented in the node and the report)
------------------------------------------------------------------
The latch clears only through :meth:`SafetyMonitor.reset`. It is refused while
a measured quantity (ΔP, F_a, T) is still at or above its trip threshold,
while the last motor command is non-zero or non-finite (the compensator must be
disarmed first, it disarms itself on a trip), or while a sensor stream is stale.
An accepted reset zeroes the peaks and the displacement integral: on the real
rig nothing measures the actuator position, so after a displacement trip the
operator must re-centre the actuator before resetting (the integral cannot
know it moved).
While tripped the plant holds the motor at zero, so the integral integrates
zero speed.
"""
from __future__ import annotations

import math
import operator
from collections import deque
from dataclasses import dataclass, field, replace

from ahis_common import limits as L
from ahis_common.paramfile import Field, load_parameters
from ahis_common.paths import config_dir
from ahis_common.scheduling import PRIORITY_BOUNDS
from ahis_common.topics import TICK_PERIOD_S, topic

LEVEL_OK, LEVEL_WARN, LEVEL_TRIP = 0, 1, 2
"""As SafetyStatus.OK/WARN/TRIP."""

MEASURED = ("axial_load", "motor_torque", "differential_pressure")
"""Quantities that come from the pressure measurement (the rest from the command)."""


class SafetyConfigError(ValueError):
    """The safety monitor's configuration is inconsistent."""


def trip_fraction_error(value: float) -> str | None:
    """Why ``value`` cannot be the trip fraction, or None.

    Parameters
    ----------
    value : float
        Candidate trip fraction of each limit (dimensionless).

    Returns
    -------
    str or None
        Why it is invalid (it must lie in (CONTROLLER_COMMAND_FRACTION, 1]), or None when it is valid.
    """
    if L.CONTROLLER_COMMAND_FRACTION < value <= 1.0:
        return None
    return (f"must be in ({L.CONTROLLER_COMMAND_FRACTION}, 1] (above the compensator's command clamp, "
            f"ahis_common.limits.CONTROLLER_COMMAND_FRACTION, so saturation is not a trip), got {value}")


SCHEMA = {
    "trip_fraction": Field("float", check=trip_fraction_error,
                           doc="trip at this fraction of each limit (writable at run time)"),
    "prediction_horizon_s": Field("float", check="nonnegative", doc="predictive check x + v*h, |dP| + slope*h: covers the trip -> plant-stop latency [s]"),
    "pressure_slope_window": Field("int", check="positive", doc="samples in the least-squares slope of |dP|"),
    "stale_timeout_s": Field("float", check="positive", doc="no valid reading (or armed motor command) for this long -> trip [s]"),
    "drive_time_constant_s": Field("float", check="positive", doc="drive speed-filter time constant"),
    "pressure_per_displacement_pa_per_m": Field("float", check="nonnegative", doc="bound on quasi-static dP per actuator travel [Pa/m]"),
    "watchdog_rate_hz": Field("float", check="positive", doc="how often the stale-stream watchdog runs [Hz]"),
    "status_rate_hz": Field("float", check="positive", doc="SafetyStatus rate (also at once on every trip and reset) [Hz]"),
    "diagnostics_rate_hz": Field("float", check="positive", doc="/diagnostics rate [Hz]"),
    "stream_period_s": Field("float", bounds=(0.0005, 0.005),
                             doc="how often the monitor's stream thread takes what arrived on the 1 kHz streams "
                                 "(adds up to this to a trip's latency; shorter costs CPU) [s]"),
    "scheduling_priority": Field("int", bounds=PRIORITY_BOUNDS,
                                 doc="SCHED_FIFO priority of the whole monitor process, below the rig loop's "
                                     "(ahis_common.scheduling); 0 = normal scheduling"),
}
"""The safety monitor node's parameters; their defaults are the installed config/safety.yaml's."""
WRITABLE = ("trip_fraction",)
"""Keys ``ros2 param set`` may change while running (the others are read-only)."""


@dataclass(frozen=True)
class SafetyConfig:
    """Thresholds and watchdog times. The installed values are :func:`installed_config`'s
    (config/safety.yaml, the one place they are written); change one with
    ``dataclasses.replace(installed_config(), ...)``."""

    trip_fraction: float
    """Trip at this fraction of each limit (above the warning and the controller clamp)."""
    prediction_horizon_s: float
    """Look-ahead of the predictive check: the trip → plant-stop latency it covers."""
    pressure_slope_window: int
    """Samples in the least-squares slope of |ΔP| used for its prediction (≥ 2)."""
    stale_timeout_s: float
    """A sensor or (armed) command stream silent this long trips."""
    watchdog_period_s: float
    """How often the caller runs :meth:`SafetyMonitor.check_watchdogs`; at most a quarter of
    ``stale_timeout_s``, because a check more than half the timeout after the previous one only
    re-arms (a slower watchdog would never trip)."""
    drive_time_constant_s: float
    """τ of the drive's first-order speed filter (RIG.md §1, identified pole §8)."""
    pressure_per_displacement_pa_per_m: float
    """k_p: upper bound of the quasi-static ΔP per actuator travel (module note)."""
    command_deadband_rad_s: float = 1e-9
    """|u| above this counts as 'commanding' for the stale-sensor watchdog (no parameter: a
    numerical zero, not a tuning)."""

    @classmethod
    def from_parameters(cls, values: dict) -> "SafetyConfig":
        """The configuration that the node's parameter values set.

        Parameters
        ----------
        values : dict
            The :data:`SCHEMA` keys' values (SI units; ``watchdog_rate_hz`` in Hz).

        Returns
        -------
        SafetyConfig

        Raises
        ------
        SafetyConfigError
            The values are inconsistent (e.g. a watchdog slower than a quarter of the stale timeout).
        """
        return cls(trip_fraction=values["trip_fraction"], prediction_horizon_s=values["prediction_horizon_s"],
                   pressure_slope_window=values["pressure_slope_window"], stale_timeout_s=values["stale_timeout_s"],
                   watchdog_period_s=1.0 / values["watchdog_rate_hz"],
                   drive_time_constant_s=values["drive_time_constant_s"],
                   pressure_per_displacement_pa_per_m=values["pressure_per_displacement_pa_per_m"])

    def __post_init__(self) -> None:
        err = trip_fraction_error(self.trip_fraction)
        if err:
            raise SafetyConfigError(f"trip_fraction {err}")
        if not (0.0 <= self.prediction_horizon_s <= 1.0):
            raise SafetyConfigError(f"prediction_horizon_s must be in [0, 1] s, got {self.prediction_horizon_s}")
        if self.pressure_slope_window < 2:
            raise SafetyConfigError(f"pressure_slope_window must be ≥ 2 samples, got {self.pressure_slope_window}")
        if not (self.drive_time_constant_s > 0.0):
            raise SafetyConfigError(f"drive_time_constant_s must be > 0, got {self.drive_time_constant_s}")
        if not (self.pressure_per_displacement_pa_per_m >= 0.0):
            raise SafetyConfigError("pressure_per_displacement_pa_per_m must be >= 0, got "
                                    f"{self.pressure_per_displacement_pa_per_m}")
        if not (self.stale_timeout_s > 0.0):
            raise SafetyConfigError(f"stale_timeout_s must be > 0, got {self.stale_timeout_s}")
        if not (0.0 < self.watchdog_period_s <= self.stale_timeout_s / 4):
            raise SafetyConfigError(
                f"watchdog_period_s (1/watchdog_rate_hz) must be in (0, stale_timeout_s/4 = "
                f"{self.stale_timeout_s / 4 * 1e3:.4g} ms], got {self.watchdog_period_s * 1e3:.4g} ms: a check later "
                "than half the stale timeout only re-arms, so a slower watchdog would never trip")


def installed_config() -> SafetyConfig:
    """The installed safety.yaml's configuration.

    Returns
    -------
    SafetyConfig
        What the node runs with unless its parameters say otherwise.
    """
    path = config_dir("ahis_safety") / "safety.yaml"
    return SafetyConfig.from_parameters(load_parameters(path, SCHEMA, "safety_monitor"))


@dataclass
class Trip:
    """Why and when the monitor tripped."""

    reason: str
    stamp_ns: int
    quantity: str = ""          # limit name, or "" for a watchdog / non-finite trip
    value: float = math.nan
    threshold: float = math.nan


@dataclass
class Snapshot:
    """Everything SafetyStatus and /diagnostics carry (SI, limits order)."""

    level: int
    tripped: bool
    trip: Trip | None
    names: list[str]
    units: list[str]
    values: list[float]
    predicted: list[float]
    peaks: list[float]
    warn_levels: list[float]
    trip_levels: list[float]
    limits: list[float]
    warnings: list[str]
    stale: list[str]
    displacement_m: float
    run_name: str


@dataclass
class ResetAnswer:
    success: bool
    message: str


@dataclass
class _Stream:
    last_s: float | None = None
    """Arrival of the last *valid* message [s]: an invalid one is silence to the watchdog."""
    count: int = 0
    invalid: int = 0


class SafetyMonitor:
    """Latched limit monitor for the active-HIS actuator (RIG.md §5, §6).

    Feed it :meth:`on_motor_command`, :meth:`on_pressure`, :meth:`on_lvdt`,
    :meth:`on_controller` and :meth:`check_watchdogs` (times in seconds of a
    monotonic clock, stamps in ns); each returns a :class:`Trip` the moment it
    trips (None otherwise) so the caller can publish at once.
    """

    def __init__(self, config: SafetyConfig | None = None, started_s: float | None = None):
        """``started_s``: when the monitor started (the callers' clock); a stream never heard
        from is stale ``stale_timeout_s`` after it. None: such a stream is stale at once."""
        self.config = config or installed_config()
        self._started_s = started_s
        self.names = [lim.name for lim in L.LIMITS]
        self.limits = {lim.name: lim.limit for lim in L.LIMITS}
        self.warn = {lim.name: lim.warn for lim in L.LIMITS}
        self.trip_level: dict[str, float] = {}
        self.set_trip_fraction(self.config.trip_fraction)
        self.trip: Trip | None = None
        self.run_name = ""
        self._displacement_m = 0.0
        self._speed_m_s = 0.0
        self._true_speed_estimate_m_s = 0.0   # the drive filter run on the applied commands
        self._drive_alpha = math.exp(-TICK_PERIOD_S / self.config.drive_time_constant_s)
        self._command_rad_s = 0.0
        self._last_cmd_seq: int | None = None
        self._dp_pa = 0.0
        self._dp_history: deque[float] = deque(maxlen=self.config.pressure_slope_window)
        self._dp_slope_pa_s = 0.0   # least-squares slope of |ΔP| over the history, set per reading
        # the slope's weights per history length n: w_i = (i - mean i) / Σ(i - mean i)², with
        # Σ(i - mean i)² = n(n² - 1)/12, so that slope = Σ w_i p_i (as Σ(i - mean i) = 0, the
        # mean of p drops out)
        self._slope_weights = {n: [(i - (n - 1) / 2.0) * 12.0 / (n * (n * n - 1)) for i in range(n)]
                               for n in range(2, self.config.pressure_slope_window + 1)}
        self._values = dict.fromkeys(self.names, 0.0)
        self._predicted = dict.fromkeys(self.names, 0.0)
        self._peaks = dict.fromkeys(self.names, 0.0)
        self._streams = {"pressure": _Stream(), "lvdt": _Stream(), "motor_command": _Stream()}
        self._armed = False
        self._last_watchdog_s: float | None = None
        self.trip_count = 0

    # ------------------------------------------------------------------ inputs
    @property
    def tripped(self) -> bool:
        return self.trip is not None

    def on_motor_command(self, motor_speed_rad_s: float, sequence: int, now_s: float,
                         stamp_ns: int = 0) -> Trip | None:
        """One MotorSpeedCommand: integrate the displacement, check the command side.

        The command k is applied by the plant over [t_k, t_k+1), so each command
        adds ``v·Ts·(sequence − previous sequence)`` (a gap holds the last value,
        as the plant does).

        Parameters
        ----------
        motor_speed_rad_s : float
            Commanded motor speed u [rad/s]; a non-finite value trips.
        sequence : int
            The command's tick sequence (the ADC sample it answers).
        now_s : float
            Arrival time [s] on the monitor's monotonic clock (stream liveness).
        stamp_ns : int, optional
            Stamp recorded in a resulting trip [ns].

        Returns
        -------
        Trip or None
            The trip this command latched, or None (no trip, or already tripped).
        """
        self._heard("motor_command", now_s, True)
        if not math.isfinite(motor_speed_rad_s):
            self._command_rad_s = motor_speed_rad_s
            return self._latch(f"non-finite motor speed command ({motor_speed_rad_s}) at sequence {sequence}",
                               stamp_ns)
        ticks = 1 if self._last_cmd_seq is None or sequence <= self._last_cmd_seq else sequence - self._last_cmd_seq
        self._last_cmd_seq = sequence
        if self.tripped:
            applied = 0.0  # the plant holds the motor at zero while tripped
        else:
            applied = self._speed_m_s
        # latest-value-held: the previous command ran over the ticks up to this one
        self._displacement_m += applied * TICK_PERIOD_S * (ticks - 1)
        self._drive_filter(applied, ticks - 1)
        self._command_rad_s = motor_speed_rad_s
        self._speed_m_s = 0.0 if self.tripped else L.actuator_speed_from_motor_speed(motor_speed_rad_s)
        self._displacement_m += self._speed_m_s * TICK_PERIOD_S
        self._drive_filter(self._speed_m_s, 1)
        self._update_measured_quantities()
        self._update_command_quantities()
        return self._check(stamp_ns, self.names)

    def on_pressure(self, differential_pa: float, now_s: float, stamp_ns: int = 0,
                    valid: bool = True) -> Trip | None:
        """One PressureReading: ΔP and its derived quantities, with the slope prediction.

        Parameters
        ----------
        differential_pa : float
            Differential pressure ΔP [Pa] (its magnitude is checked); a non-finite value trips.
        now_s : float
            Arrival time [s] on the monitor's monotonic clock (stream liveness).
        stamp_ns : int, optional
            Stamp recorded in a resulting trip [ns].
        valid : bool, optional
            False when a transducer channel clipped. Its ΔP is still checked (a clipped reading
            understates the magnitude on the clipped side), but it does not keep the stream alive:
            a transducer that stays out of range while armed or commanding trips as stale.

        Returns
        -------
        Trip or None
            The trip this reading latched, or None (no trip, or already tripped).
        """
        self._heard("pressure", now_s, valid)
        if not math.isfinite(differential_pa):
            return self._latch(f"non-finite differential pressure ({differential_pa}) from /sensors/pressure",
                               stamp_ns)
        self._dp_pa = differential_pa
        hist = self._dp_history
        hist.append(abs(differential_pa))
        if len(hist) >= 2:
            self._dp_slope_pa_s = sum(map(operator.mul, self._slope_weights[len(hist)], hist)) / TICK_PERIOD_S
        self._update_measured_quantities()
        return self._check(stamp_ns, MEASURED + ("mechanical_power",))

    def on_lvdt(self, roll_angle_rad: float, left_m: float, right_m: float, now_s: float,
                stamp_ns: int = 0, valid: bool = True) -> Trip | None:
        """One LvdtReading: only the stream's liveness and finiteness matter here.

        Parameters
        ----------
        roll_angle_rad : float
            Roll angle [rad].
        left_m : float
            Left LVDT displacement [m].
        right_m : float
            Right LVDT displacement [m].
        now_s : float
            Arrival time [s] on the monitor's monotonic clock (stream liveness).
        stamp_ns : int, optional
            Stamp recorded in a resulting trip [ns].
        valid : bool, optional
            False when an LVDT channel clipped: the reading does not keep the stream alive, so an
            LVDT that stays out of range while armed or commanding trips as stale.

        Returns
        -------
        Trip or None
            The trip latched by a non-finite value, or None.
        """
        self._heard("lvdt", now_s, valid)
        for name, value in (("roll angle", roll_angle_rad), ("left displacement", left_m),
                            ("right displacement", right_m)):
            if not math.isfinite(value):
                return self._latch(f"non-finite LVDT {name} ({value}) from /sensors/lvdt", stamp_ns)
        return None

    def _heard(self, key: str, now_s: float, valid: bool) -> None:
        stream = self._streams[key]
        stream.count += 1
        if valid:
            stream.last_s = now_s
        else:
            stream.invalid += 1

    def on_controller(self, armed: bool) -> None:
        """The controller's armed state (the stale-stream watchdogs apply while armed).

        Parameters
        ----------
        armed : bool
            Whether the compensator is armed.
        """
        self._armed = bool(armed)

    def check_watchdogs(self, now_s: float, stamp_ns: int = 0) -> Trip | None:
        """Stale streams (call it periodically, at least every stale_timeout_s/2, e.g. at 100 Hz).

        A check that comes late (more than half the timeout after the previous one) only
        re-arms: the monitor was stalled itself, and the streams' messages may be waiting unread.

        Parameters
        ----------
        now_s : float
            Current time [s] on the monitor's monotonic clock.
        stamp_ns : int, optional
            Stamp recorded in a resulting trip [ns].

        Returns
        -------
        Trip or None
            The trip latched on the first stale stream, or None (none stale, already tripped, or a late check).
        """
        if self.tripped:
            return None
        last, self._last_watchdog_s = self._last_watchdog_s, now_s
        if last is not None and now_s - last > 0.5 * self.config.stale_timeout_s:
            # the monitor itself was not running (descheduled on a loaded machine): messages may be
            # queued unread, so silence cannot be judged now; the next check, after they are read, can
            return None
        stale = self.stale_streams(now_s)
        if stale:
            return self._latch(f"stale sensor stream: {stale[0]} (no valid message for more "
                               f"than {self.config.stale_timeout_s * 1e3:.0f} ms while armed or commanding"
                               f"{self._invalid_note(stale[0])})", stamp_ns)
        return None

    def _invalid_note(self, name: str) -> str:
        invalid = {topic(key).name: stream.invalid for key, stream in self._streams.items()}.get(name, 0)
        return f"; {invalid} invalid (clipped) readings so far" if invalid else ""

    def stale_streams(self, now_s: float) -> list[str]:
        """Streams that count as stale now (only while the system is active).

        Parameters
        ----------
        now_s : float
            Current time [s] on the monitor's monotonic clock.

        Returns
        -------
        list of str
            Topic names: pressure and LVDT silent for more than ``stale_timeout_s`` while armed or
            commanding; the motor command while armed and a sensor stream is alive.
        """
        timeout = self.config.stale_timeout_s
        commanding = (not math.isfinite(self._command_rad_s)
                      or abs(self._command_rad_s) > self.config.command_deadband_rad_s)
        out = []
        if self._armed or commanding:
            for key in ("pressure", "lvdt"):
                last = self._streams[key].last_s
                if last is None:
                    last = self._started_s
                if last is None or now_s - last > timeout:
                    out.append(topic(key).name)
        cmd = self._streams["motor_command"]
        sensors_alive = any(self._streams[k].last_s is not None and now_s - self._streams[k].last_s <= timeout
                            for k in ("pressure", "lvdt"))
        if self._armed and sensors_alive and cmd.last_s is not None and now_s - cmd.last_s > timeout:
            out.append(f"{topic('motor_command').name} (controller armed, rig ticking)")
        return out

    # ------------------------------------------------------------- run / reset
    def start_run(self, run_name: str) -> None:
        """A new experiment: peaks and the displacement integral start from zero.

        Parameters
        ----------
        run_name : str
            The experiment's name (reported in snapshots and diagnostics).
        """
        self.run_name = run_name
        self._peaks = dict.fromkeys(self.names, 0.0)
        self._displacement_m = 0.0
        self._update_command_quantities()

    def set_trip_fraction(self, fraction: float) -> None:
        """Trip at ``fraction`` of each limit from now on (a running monitor's setting, e.g. a ROS parameter).

        Parameters
        ----------
        fraction : float
            Trip fraction of each RIG.md §6 limit, in (CONTROLLER_COMMAND_FRACTION, 1].

        Raises
        ------
        SafetyConfigError
            When ``fraction`` is out of that range (the trip levels are then unchanged).
        """
        self.config = replace(self.config, trip_fraction=fraction)   # SafetyConfigError when out of range
        self.trip_level = {lim.name: fraction * lim.limit for lim in L.LIMITS}

    def reset(self, now_s: float) -> ResetAnswer:
        """The reset service: clear the latch if it is safe (see the module's reset policy).

        Parameters
        ----------
        now_s : float
            Current time [s] on the monitor's monotonic clock (for the stale-stream check).

        Returns
        -------
        ResetAnswer
            Success and a message: refused with the blockers; accepted, with the peaks and the displacement
            integral zeroed; when not tripped, success with only the peaks cleared.
        """
        if not self.tripped:
            self._peaks = dict.fromkeys(self.names, 0.0)
            return ResetAnswer(True, "not tripped; peaks cleared")
        blockers = []
        for name in MEASURED:
            if self._values[name] >= self.trip_level[name]:
                blockers.append(f"{name} {self._values[name]:.4g} ≥ trip level {self.trip_level[name]:.4g} "
                                f"{L.LIMIT_BY_NAME[name].unit}")
        if not math.isfinite(self._command_rad_s) or abs(self._command_rad_s) > self.config.command_deadband_rad_s:
            blockers.append(f"motor speed command is {self._command_rad_s} rad/s (disarm the compensator first)")
        stale = self.stale_streams(now_s)
        if stale:
            blockers.append("stale: " + ", ".join(stale))
        if self._dp_history and not math.isfinite(self._dp_pa):
            blockers.append("differential pressure is non-finite")
        if blockers:
            return ResetAnswer(False, "reset refused: " + "; ".join(blockers))
        old = self.trip
        self.trip = None
        self._peaks = dict.fromkeys(self.names, 0.0)
        self._displacement_m = 0.0
        self._update_command_quantities()
        return ResetAnswer(True, f"trip cleared (was: {old.reason if old else ''}); peaks and actuator "
                                 "displacement estimate zeroed - re-centre the actuator first on the real rig")

    # ----------------------------------------------------------------- outputs
    def snapshot(self, now_s: float | None = None) -> Snapshot:
        """Everything SafetyStatus and /diagnostics carry, as of now.

        Parameters
        ----------
        now_s : float or None, optional
            Current time [s] on the monitor's monotonic clock, for the stale list; None: ``stale`` is empty.

        Returns
        -------
        Snapshot
            Level, latch, and per limit (SI, limits order) value, prediction, peak, warning and trip levels.
        """
        level = LEVEL_TRIP if self.tripped else (LEVEL_WARN if self.warnings() else LEVEL_OK)
        lims = L.LIMIT_BY_NAME
        return Snapshot(
            level=level, tripped=self.tripped, trip=self.trip,
            names=list(self.names), units=[lims[n].unit for n in self.names],
            values=[self._values[n] for n in self.names],
            predicted=[self._predicted[n] for n in self.names],
            peaks=[self._peaks[n] for n in self.names],
            warn_levels=[self.warn[n] for n in self.names],
            trip_levels=[self.trip_level[n] for n in self.names],
            limits=[self.limits[n] for n in self.names],
            warnings=self.warnings(),
            stale=self.stale_streams(now_s) if now_s is not None else [],
            displacement_m=self._displacement_m, run_name=self.run_name)

    def warnings(self) -> list[str]:
        """Quantities now at or above their warning level (WARN_FRACTION of the limit).

        Returns
        -------
        list of str
            Their names, in limits order.
        """
        return [n for n in self.names if self._values[n] >= self.warn[n]]

    # ---------------------------------------------------------------- internal
    def _update_command_quantities(self) -> None:
        q = L.monitored_quantities(self._displacement_m, self._speed_m_s, self._dp_pa)
        for name in ("actuator_displacement", "actuator_speed", "motor_speed", "volumetric_flow",
                     "mechanical_power"):
            self._values[name] = abs(q[name])
        h = self.config.prediction_horizon_s
        self._predicted["actuator_displacement"] = abs(self._displacement_m + self._speed_m_s * h)
        for name in ("actuator_speed", "motor_speed", "volumetric_flow"):
            self._predicted[name] = self._values[name]  # the command leads the true speed
        self._predicted["mechanical_power"] = self._predicted_dp() * L.ACTUATOR_AREA_M2 * abs(self._speed_m_s)
        self._track_peaks()

    def _drive_filter(self, speed_m_s: float, ticks: int) -> None:
        if ticks > 0:
            a = self._drive_alpha ** ticks
            self._true_speed_estimate_m_s = a * self._true_speed_estimate_m_s + (1.0 - a) * speed_m_s

    def pending_travel_m(self) -> float:
        """Actuator travel still to come if the motor is stopped now: τ·|v̂_true| + |v_cmd|·horizon.

        Returns
        -------
        float
            The travel [m] (non-negative).
        """
        return (self.config.drive_time_constant_s * abs(self._true_speed_estimate_m_s)
                + abs(self._speed_m_s) * self.config.prediction_horizon_s)

    def _predicted_dp(self) -> float:
        coast = self.config.pressure_per_displacement_pa_per_m * self.pending_travel_m()
        return abs(self._dp_pa) + coast + max(0.0, self._dp_slope_pa_s) * self.config.prediction_horizon_s

    def _update_measured_quantities(self) -> None:
        dp_pred = self._predicted_dp()
        for name, dp in (("values", abs(self._dp_pa)), ("predicted", dp_pred)):
            target = self._values if name == "values" else self._predicted
            q = L.monitored_quantities(0.0, 0.0, dp)
            for m in MEASURED:
                target[m] = abs(q[m])
        self._values["mechanical_power"] = abs(self._dp_pa) * L.ACTUATOR_AREA_M2 * abs(self._speed_m_s)
        self._predicted["mechanical_power"] = dp_pred * L.ACTUATOR_AREA_M2 * abs(self._speed_m_s)
        self._track_peaks()

    def _track_peaks(self) -> None:
        for n in self.names:
            if self._values[n] > self._peaks[n]:
                self._peaks[n] = self._values[n]

    def _check(self, stamp_ns: int, names) -> Trip | None:
        """Latch on the quantity whose prediction is furthest past its trip level, if any."""
        if self.tripped:
            return None
        over = [n for n in names if self._predicted[n] >= self.trip_level[n]]
        if not over:
            return None
        n = max(over, key=lambda name: self._predicted[name] / self.trip_level[name])
        lim = L.LIMIT_BY_NAME[n]
        pred, now = self._predicted[n], self._values[n]
        return self._latch(
            f"{n} predicted {pred:.4g} {lim.unit} (now {now:.4g}) ≥ trip level "
            f"{self.trip_level[n]:.4g} {lim.unit} ({self.config.trip_fraction:.0%} of the "
            f"{lim.label} limit)", stamp_ns, n, pred, self.trip_level[n])

    def _latch(self, reason: str, stamp_ns: int, quantity: str = "", value: float = math.nan,
               threshold: float = math.nan) -> Trip | None:
        if self.tripped:
            return None
        self.trip = Trip(reason, stamp_ns, quantity, value, threshold)
        self.trip_count += 1
        self._speed_m_s = 0.0  # the plant stops the motor from here on
        return self.trip
