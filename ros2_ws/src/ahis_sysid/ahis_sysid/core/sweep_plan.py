"""Planning of forced-vibration experiments in ticks (no rclpy).

RIG.md §10: excite one channel with a sine, let the transient die out, then
record an integer number of periods so the Fourier coefficient at the
excitation frequency has no leakage. At the 1 kHz tick a window of ``P``
periods of frequency ``f`` holds ``P·fs/f`` samples, generally not an
integer; each frequency is therefore *snapped* to

    N = round(P·fs/f),   f_actual = P·fs/N                                (1)

so the window holds exactly ``P`` periods in exactly ``N`` samples (the DFT bin
``P`` of the window is the excitation). The plan records ``f_actual``; a
frequency whose snap moves it by more than ``max_snap_error`` (relative) or
that has fewer than ``min_samples_per_period`` samples per period is refused
as one the sampling cannot support.

The multisine run excites every line ``k·f0`` of the band at once with
Schroeder phases (flat spectrum, low crest factor)

    φ_k = −π·k·(k − 1)/K,   k = 1..K                                      (2)

with ``f0`` snapped so one period is a whole number of samples
(``N0 = round(fs/f0)``, ``f0 = fs/N0``); the record holds ``P`` whole
periods, so every line falls on a DFT bin.

Bounds (:class:`PlanRules`, checked before anything large is built, each refusal
naming the field and the bound): frequencies in [min_frequency_hz, fs/min_samples_per_period]
(0.001..50 Hz at 1 kHz), at most ``max_steps`` (2000) frequencies, settle_time_s
≤ 3600 s, settle_cycles and record_periods ≤ 10000, and the whole plan (a drop
test: hold + record) ≤ ``max_duration_s`` (24 h) of experiment time.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Sequence

import numpy as np

from ahis_common.checks import finite
from ahis_common.limits import BALL_SCREW_LEAD_M, LIMIT_BY_NAME, MAX_CONTROLLER_MOTOR_SPEED_RAD_S
from ahis_common.topics import TICK_RATE_HZ
from ahis_plant_sim.core.profiles import schroeder_phases  # one definition, shared with the excitation profiles

KINDS = ("stepped_sine", "multisine")
CHANNELS = ("disturbance", "motor_speed")
CONTROLLER_MODES = ("", "passive", "lqg", "pid", "integral")

DEFAULT_START_HZ = 0.1
DEFAULT_STOP_HZ = 10.0
DEFAULT_STEP_HZ = 0.1
DEFAULT_SETTLE_TIME_S = 2.0
DEFAULT_SETTLE_CYCLES = 3
DEFAULT_RECORD_PERIODS = 5
"""Defaults of StartSweep.srv (its comments)."""


class SweepRequestError(ValueError):
    """An experiment request that cannot be run; the text says which field and why."""


@dataclass(frozen=True)
class ChannelLimits:
    """Amplitude rules of the excitation channels (SI: N·m and rad/s)."""

    disturbance_max_nm: float
    disturbance_default_nm: float
    motor_speed_max_rad_s: float = MAX_CONTROLLER_MOTOR_SPEED_RAD_S   # the compensator clamps its command there
    motor_speed_default_rad_s: float = 20.0
    actuator_displacement_max_m: float = LIMIT_BY_NAME["actuator_displacement"].limit

    def max_amplitude(self, channel: str) -> float:
        """The largest excitation amplitude of a channel; :func:`plan_sweep` refuses a request above it.

        Parameters
        ----------
        channel : str
            Channel whose ceiling is read: ``"disturbance"`` selects the roll-moment limit, any
            other value the motor-speed clamp (that is, ``"motor_speed"``).

        Returns
        -------
        float
            The ceiling: ``disturbance_max_nm`` [N·m] or ``motor_speed_max_rad_s`` [rad/s].
        """
        return self.disturbance_max_nm if channel == "disturbance" else self.motor_speed_max_rad_s

    def default_amplitude(self, channel: str) -> float:
        """The amplitude used when a request gives none (0); like :meth:`max_amplitude`, but the
        default fields instead of the ceilings.

        Parameters
        ----------
        channel : str
            Channel to fill in: the disturbance default for ``"disturbance"``, else the motor-speed one.

        Returns
        -------
        float
            ``disturbance_default_nm`` [N·m] or ``motor_speed_default_rad_s`` [rad/s]; not checked
            against the ceiling here (:func:`plan_sweep` does that).
        """
        return self.disturbance_default_nm if channel == "disturbance" else self.motor_speed_default_rad_s

    def unit(self, channel: str) -> str:
        """The unit of a channel's amplitude, for the refusal messages of :func:`plan_sweep`.

        Parameters
        ----------
        channel : str
            Channel named in the message; a roll moment for ``"disturbance"``, otherwise a motor speed.

        Returns
        -------
        str
            ``"N·m"`` or ``"rad/s"``.
        """
        return "N·m" if channel == "disturbance" else "rad/s"


@dataclass(frozen=True)
class PlanRules:
    sample_rate_hz: float = TICK_RATE_HZ
    min_samples_per_period: int = 20
    max_snap_error: float = 0.01
    ramp_time_s: float = 0.5
    max_steps: int = 2000
    max_settle_time_s: float = 3600.0      # per step
    max_settle_cycles: int = 10000         # per step
    max_record_periods: int = 10000        # per step
    max_duration_s: float = 24 * 3600.0    # whole planned experiment (drop test: hold + record)
    min_frequency_hz: float = 1e-3         # a period of at most 1000 s


@dataclass(frozen=True)
class RunSettings:
    """The fields every experiment request shares (StartSweep.srv, RunDropTest.srv and their
    action goals): the controller to run under ("" = leave it as it is) and the run's name
    ("" = generated)."""

    controller_mode: str = ""
    controller_preset: str = ""
    run_name: str = ""


@dataclass(frozen=True)
class SweepRequest(RunSettings):
    """StartSweep.srv fields (zero/empty = default)."""

    kind: str = ""
    channel: str = ""
    frequencies_hz: Sequence[float] = ()
    start_hz: float = 0.0
    stop_hz: float = 0.0
    step_hz: float = 0.0
    amplitude: float = 0.0
    settle_time_s: float = 0.0
    settle_cycles: int = 0
    record_periods: int = 0


def request_from(cls: type, fields_of) -> RunSettings:
    """A request (``SweepRequest`` or ``DropTestRequest``) read by field name from ``fields_of``:
    the service request or the action goal, which carry the same fields. A sequence field
    (``float64[]`` arrives as an ``array.array``) is kept as a tuple.

    Parameters
    ----------
    cls : type
        ``SweepRequest`` or ``DropTestRequest``.
    fields_of : object
        Anything with an attribute per field of ``cls``.

    Returns
    -------
    RunSettings
        An instance of ``cls``; nothing is checked yet (:func:`plan_sweep`, :func:`plan_drop_test`).
    """
    values = {}
    for f in fields(cls):
        value = getattr(fields_of, f.name)
        values[f.name] = tuple(value) if isinstance(f.default, tuple) else value
    return cls(**values)


@dataclass(frozen=True)
class Step:
    """One excitation of the plan, in ticks from the step's own start (profile t = 0)."""

    index: int
    requested_hz: float
    frequency_hz: float                 # snapped, eq (1) / multisine fundamental
    periods: int
    settle_samples: int
    record_samples: int
    frequencies_hz: tuple[float, ...]   # multisine: every line; else (frequency_hz,)
    ramp_s: float

    @property
    def samples(self) -> int:
        return self.settle_samples + self.record_samples


@dataclass(frozen=True)
class SweepPlan:
    kind: str
    channel: str
    amplitude: float
    controller_mode: str
    controller_preset: str
    run_name: str
    steps: tuple[Step, ...]
    sample_rate_hz: float
    phases_rad: tuple[float, ...] = field(default=())   # multisine Schroeder phases, eq (2)

    @property
    def total_samples(self) -> int:
        return sum(s.samples for s in self.steps)

    @property
    def duration_s(self) -> float:
        """Experiment time of the excitation (settling + recording of every step)."""
        return self.total_samples / self.sample_rate_hz


def _finite(name: str, value: float) -> float:
    return finite(name, value, SweepRequestError)


def _check_controller_mode(mode: str) -> None:
    if mode not in CONTROLLER_MODES:
        known = ", ".join(repr(m) for m in CONTROLLER_MODES)
        raise SweepRequestError(f"controller_mode {mode!r} unknown; use one of {known}")


def snap_frequency(f_hz: float, periods: int, fs: float) -> tuple[float, int]:
    """Eq (1): (f_actual, N) with exactly ``periods`` periods in N whole samples.

    Parameters
    ----------
    f_hz : float
        Requested frequency [Hz].
    periods : int
        Whole periods P the window must hold.
    fs : float
        Sample rate [Hz].

    Returns
    -------
    tuple of (float, int)
        f_actual = P·fs/N [Hz] and N = round(P·fs/f) samples (at least 1).
    """
    n = max(1, int(round(periods * fs / f_hz)))
    return periods * fs / n, n


def frequency_list(req: SweepRequest, rules: PlanRules = PlanRules()) -> list[float]:
    """The requested frequencies: the explicit list, or start..stop in step (inclusive).

    At most ``rules.max_steps`` frequencies, each in (0, fs/min_samples_per_period]
    (checked before the list is built, so a huge band cannot stall the caller).

    Parameters
    ----------
    req : SweepRequest
        ``frequencies_hz`` when not empty, else ``start_hz``, ``stop_hz``, ``step_hz`` [Hz]
        (0 = the defaults 0.1, 10 and 0.1 Hz).
    rules : PlanRules
        The bounds (sample rate, samples per period, max steps, min frequency).

    Returns
    -------
    list of float
        The frequencies [Hz], in request order (explicit list) or ascending (band).

    Raises
    ------
    SweepRequestError
        Naming the field at fault.
    """
    f_max = rules.sample_rate_hz / rules.min_samples_per_period
    if req.frequencies_hz:
        if len(req.frequencies_hz) > rules.max_steps:
            raise SweepRequestError(f"{len(req.frequencies_hz)} frequencies: at most {rules.max_steps} per run")
        freqs = [_finite("frequencies_hz[%d]" % i, f) for i, f in enumerate(req.frequencies_hz)]
        for i, f in enumerate(freqs):
            if f <= 0:
                raise SweepRequestError(f"frequencies_hz[{i}] = {f} Hz: frequencies must be > 0")
            if f < rules.min_frequency_hz:
                raise SweepRequestError(f"frequencies_hz[{i}] = {f:g} Hz: at least {rules.min_frequency_hz:g} Hz")
        return freqs
    start = _finite("start_hz", req.start_hz) or DEFAULT_START_HZ
    stop = _finite("stop_hz", req.stop_hz) or DEFAULT_STOP_HZ
    step = _finite("step_hz", req.step_hz) or DEFAULT_STEP_HZ
    if start <= 0:
        raise SweepRequestError(f"start_hz = {start} Hz: must be > 0 (0 = default {DEFAULT_START_HZ})")
    if step <= 0:
        raise SweepRequestError(f"step_hz = {step} Hz: must be > 0 (0 = default {DEFAULT_STEP_HZ})")
    if stop <= start:
        raise SweepRequestError(f"stop_hz = {stop} Hz must be above start_hz = {start} Hz")
    if start < rules.min_frequency_hz:
        raise SweepRequestError(f"start_hz = {start:g} Hz: at least {rules.min_frequency_hz:g} Hz")
    for name, f in (("start_hz", start), ("stop_hz", stop)):
        if f > f_max:
            raise SweepRequestError(f"{name} = {f:g} Hz is beyond what {rules.sample_rate_hz:g} Hz sampling supports "
                                    f"(at most {f_max:g} Hz: {rules.min_samples_per_period} samples per period)")
    if req.step_hz and step > stop - start:
        raise SweepRequestError(f"step_hz = {step:g} Hz is wider than the band {start:g}..{stop:g} Hz")
    n = int(math.floor((stop - start) / step + 1e-9)) + 1
    if n > rules.max_steps:
        raise SweepRequestError(f"{start:g}..{stop:g} Hz in steps of {step:g} Hz is {n} frequencies: at most "
                                f"{rules.max_steps} per run (raise step_hz or narrow the band)")
    return [round(start + i * step, 12) for i in range(n)]


def multisine(t_s: np.ndarray, frequencies_hz: Sequence[float], peak: float,
              phases_rad: Sequence[float] | None = None) -> np.ndarray:
    """Σ a·cos(2π f_k t + φ_k), a chosen so the peak of one period is ``peak``.

    Parameters
    ----------
    t_s : numpy.ndarray
        (N,) sample times [s]; the peak is normalised over these samples.
    frequencies_hz : sequence of float
        (K,) line frequencies f_k [Hz].
    peak : float
        Peak |value| of the result over ``t_s`` (the channel's unit).
    phases_rad : sequence of float, optional
        (K,) phases φ_k [rad]; default: Schroeder phases, eq (2).

    Returns
    -------
    numpy.ndarray
        (N,) the signal.
    """
    f = np.asarray(frequencies_hz, float)
    ph = schroeder_phases(len(f)) if phases_rad is None else np.asarray(phases_rad, float)
    unit = np.cos(2 * np.pi * np.outer(t_s, f) + ph).sum(axis=1)
    scale = np.max(np.abs(unit)) if unit.size else 1.0
    return peak * unit / (scale or 1.0)


def plan_sweep(req: SweepRequest, limits: ChannelLimits, rules: PlanRules = PlanRules()) -> SweepPlan:
    """Validate a StartSweep request and turn it into whole-sample steps.

    Raises SweepRequestError naming the field at fault.

    Parameters
    ----------
    req : SweepRequest
        The request (zero/empty fields take the defaults).
    limits : ChannelLimits
        Amplitude limits of the channels and the actuator's displacement limit [m].
    rules : PlanRules
        Sampling and size bounds.

    Returns
    -------
    SweepPlan
        One step per frequency (stepped sine, each snapped by eq (1)) or one multisine step.
    """
    fs = rules.sample_rate_hz
    kind = req.kind or "stepped_sine"
    if kind not in KINDS:
        raise SweepRequestError(f"kind {kind!r} unknown; use one of {', '.join(KINDS)}")
    channel = req.channel or "disturbance"
    if channel not in CHANNELS:
        raise SweepRequestError(f"channel {channel!r} unknown; use one of {', '.join(CHANNELS)}")
    _check_controller_mode(req.controller_mode)
    amplitude = _finite("amplitude", req.amplitude)
    if amplitude < 0:
        raise SweepRequestError(f"amplitude = {amplitude}: must be > 0 (0 = channel default)")
    amplitude = amplitude or limits.default_amplitude(channel)
    unit = limits.unit(channel)
    if amplitude > limits.max_amplitude(channel):
        raise SweepRequestError(f"amplitude {amplitude} {unit} is beyond the {channel} channel's limit "
                                f"{limits.max_amplitude(channel):.4g} {unit}")
    settle_time = _finite("settle_time_s", req.settle_time_s)
    if settle_time < 0:
        raise SweepRequestError(f"settle_time_s = {settle_time}: must be >= 0")
    if settle_time > rules.max_settle_time_s:
        raise SweepRequestError(f"settle_time_s = {settle_time:g} s: at most {rules.max_settle_time_s:g} s per step")
    settle_time = settle_time or DEFAULT_SETTLE_TIME_S
    for name, value, top in (("settle_cycles", req.settle_cycles, rules.max_settle_cycles),
                             ("record_periods", req.record_periods, rules.max_record_periods)):
        if not isinstance(value, (int, np.integer)) or value < 0 or value > top:
            raise SweepRequestError(f"{name} = {value!r}: must be a whole number in 0..{top} (0 = default)")
    settle_cycles = int(req.settle_cycles) or DEFAULT_SETTLE_CYCLES
    periods = int(req.record_periods) or DEFAULT_RECORD_PERIODS
    freqs = frequency_list(req, rules)
    if not freqs:
        raise SweepRequestError("the frequency list is empty")
    f_max = fs / rules.min_samples_per_period
    for f in freqs:
        if f > f_max:
            raise SweepRequestError(f"{f} Hz is beyond what {fs:g} Hz sampling supports "
                                    f"(at most {f_max:g} Hz: {rules.min_samples_per_period} samples per period)")
    if len(freqs) > rules.max_steps:
        raise SweepRequestError(f"{len(freqs)} frequencies: at most {rules.max_steps} per run")
    if channel == "motor_speed":
        # a sine of speed amplitude A moves the actuator by A·lead/(2π)/(2π f): worst at the lowest f
        f_low = min(freqs)
        x_amp = amplitude / (2 * math.pi) * BALL_SCREW_LEAD_M / (2 * math.pi * f_low)
        if x_amp > limits.actuator_displacement_max_m:
            raise SweepRequestError(
                f"amplitude {amplitude} rad/s at {f_low} Hz moves the actuator ±{x_amp * 1e3:.1f} mm, beyond its "
                f"±{limits.actuator_displacement_max_m * 1e3:.0f} mm limit; lower the amplitude or raise the lowest frequency")

    steps: list[Step] = []
    phases: tuple[float, ...] = ()
    if kind == "stepped_sine":
        for i, f in enumerate(freqs):
            f_act, n = snap_frequency(f, periods, fs)
            if abs(f_act - f) > rules.max_snap_error * f:
                raise SweepRequestError(f"{f} Hz cannot be recorded as {periods} whole periods at {fs:g} Hz "
                                        f"(nearest {f_act:.6g} Hz); choose another frequency or more periods")
            settle_s = max(settle_time, settle_cycles / f_act)
            settle_n = int(math.ceil(settle_s * fs - 1e-9))
            steps.append(Step(i, f, f_act, periods, settle_n, n, (f_act,), min(rules.ramp_time_s, settle_s / 2)))
    else:
        ordered = sorted(set(freqs))
        f0_req = ordered[0] if len(ordered) == 1 else min(
            [ordered[0]] + [b - a for a, b in zip(ordered, ordered[1:])])
        n0 = int(round(fs / f0_req))
        f0 = fs / n0
        lines = sorted({max(1, int(round(f / f0))) for f in ordered})
        for f in ordered:
            k = max(1, int(round(f / f0)))
            if abs(k * f0 - f) > rules.max_snap_error * f:
                raise SweepRequestError(f"{f} Hz is not a multiple of the multisine fundamental {f0:.6g} Hz; "
                                        f"use an evenly spaced band (start/stop/step)")
        line_f = tuple(k * f0 for k in lines)
        phases = tuple(float(p) for p in schroeder_phases(len(lines)))
        settle_periods = max(1, int(math.ceil(settle_time * f0 - 1e-9)))
        steps.append(Step(0, f0_req, f0, periods, settle_periods * n0, periods * n0, line_f,
                          min(rules.ramp_time_s, settle_periods / f0 / 2)))
    plan = SweepPlan(kind, channel, amplitude, req.controller_mode, req.controller_preset, req.run_name,
                     tuple(steps), fs, phases)
    if plan.duration_s > rules.max_duration_s:
        raise SweepRequestError(f"the planned experiment takes {plan.duration_s:.4g} s, beyond the limit of "
                                f"{rules.max_duration_s:g} s (24 h); use fewer frequencies, record_periods, "
                                f"settle_time_s or settle_cycles, or higher frequencies")
    return plan


@dataclass(frozen=True)
class DropTestRequest(RunSettings):
    """RunDropTest.srv fields (zero/empty = default)."""

    hold_moment_nm: float = 0.0
    hold_time_s: float = 0.0
    record_time_s: float = 0.0


@dataclass(frozen=True)
class DropTestPlan:
    hold_moment_nm: float
    hold_samples: int
    record_samples: int
    controller_mode: str
    controller_preset: str
    run_name: str
    sample_rate_hz: float

    @property
    def total_samples(self) -> int:
        return self.hold_samples + self.record_samples

    @property
    def duration_s(self) -> float:
        return self.total_samples / self.sample_rate_hz


def plan_drop_test(req: DropTestRequest, limits: ChannelLimits, rules: PlanRules = PlanRules()) -> DropTestPlan:
    """RunDropTest.srv (defaults: hold 3 s, record 5 s, hold moment = disturbance default).

    Parameters
    ----------
    req : DropTestRequest
        Hold moment [N·m], hold and record times [s] (0 = default), controller and run name.
    limits : ChannelLimits
        The disturbance limit and default [N·m].
    rules : PlanRules
        Sample rate [Hz] and maximum duration [s].

    Returns
    -------
    DropTestPlan
        Hold and record lengths in samples at ``rules.sample_rate_hz``.

    Raises
    ------
    SweepRequestError
        A moment beyond the disturbance limit, negative or too long times, or an unknown controller mode.
    """
    fs = rules.sample_rate_hz
    moment = _finite("hold_moment_nm", req.hold_moment_nm) or limits.disturbance_default_nm
    if abs(moment) > limits.disturbance_max_nm:
        raise SweepRequestError(f"hold_moment_nm {moment} N·m is beyond the disturbance limit "
                                f"{limits.disturbance_max_nm:g} N·m")
    hold = _finite("hold_time_s", req.hold_time_s)
    rec = _finite("record_time_s", req.record_time_s)
    if hold < 0 or rec < 0:
        raise SweepRequestError("hold_time_s and record_time_s must be >= 0 (0 = default)")
    if hold + rec > rules.max_duration_s:
        raise SweepRequestError(f"hold_time_s + record_time_s = {hold + rec:.4g} s, beyond the limit of "
                                f"{rules.max_duration_s:g} s (24 h)")
    _check_controller_mode(req.controller_mode)
    hold = hold or 3.0
    rec = rec or 5.0
    return DropTestPlan(moment, int(round(hold * fs)), int(round(rec * fs)), req.controller_mode,
                        req.controller_preset, req.run_name, fs)
