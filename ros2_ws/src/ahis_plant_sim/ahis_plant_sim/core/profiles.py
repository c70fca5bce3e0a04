"""Excitation profiles, a pure module shared by the roll-disturbance actuator
(roll moment, N·m) and the compensator's additive excitation (motor speed, rad/s).

A profile maps profile time t [s] (t = 0 at its start) to a value in the channel's
unit. The fields are those of ahis_msgs/srv/SetProfile (see :class:`ProfileSpec`):

- ``none``: the offset only.
- ``sine``: amplitude·sin(2π f t).
- ``step``: amplitude for t ≥ 0 (the step height; may be negative).
- ``drop``: hold amplitude for ``duration_s`` (default 2 s), then release to 0
  (the drop test: hold an initial roll, then let go).
- ``chirp``: linear sweep start_hz → stop_hz over ``duration_s`` (default 20 s),
  amplitude·sin(2π(f0 t + (f1 − f0) t²/(2T))); 0 after T.
- ``multisine``: sum of lines with Schroeder phases φ_k = −π k(k−1)/N (low crest
  factor), scaled so its peak over one period equals ``amplitude``. Lines are
  ``frequencies_hz`` if given, else the multiples of 1/T inside [start_hz, stop_hz],
  T = ``duration_s`` (default 10 s) being the period.
- ``file``: samples from a CSV file with header ``time_s,value`` (channel unit),
  linearly interpolated; 0 before the first and after the last sample. ``amplitude``
  is not used (the file's values are the values).

Every profile gets ``offset`` added, and a cosine ramp-in over ``ramp_s``
(0.5·(1 − cos(π t/ramp_s))) multiplying the excitation part (not the offset).
Before t = 0 the value is the offset. A request is validated with a clear
:class:`ProfileError`: unknown profile, non-finite fields, frequencies outside
(0, MAX_FREQUENCY_HZ] (at least MIN_SAMPLES_PER_PERIOD samples per period of the
1 kHz tick), durations and ramps beyond MAX_DURATION_S, a multisine period beyond
MAX_MULTISINE_PERIOD_S or with more than MAX_MULTISINE_LINES lines, and
|offset| + peak beyond the channel's amplitude limit. :func:`start_tick` turns a
requested start time into the tick it starts at (refusing one in the past or more
than MAX_START_LEAD_S ahead), for both nodes that play profiles.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ahis_common.checks import finite
from ahis_common.topics import TICK_RATE_HZ

PROFILE_KINDS = ("none", "sine", "step", "drop", "chirp", "multisine", "file")
DEFAULT_DURATION_S = {"drop": 2.0, "chirp": 20.0, "multisine": 10.0}
MIN_SAMPLES_PER_PERIOD = 20
MAX_FREQUENCY_HZ = TICK_RATE_HZ / MIN_SAMPLES_PER_PERIOD   # 50 Hz: ≥ 20 samples per period
MAX_DURATION_S = 24 * 3600.0         # duration_s, ramp_s
MAX_MULTISINE_PERIOD_S = 20.0        # multisine period (its peak is computed over one period)
MAX_MULTISINE_LINES = 100
MAX_START_TIME_S = 1e9               # absolute experiment time (~31 years; ticks fit uint64)
MAX_START_LEAD_S = 24 * 3600.0       # how far ahead of the current tick a start may be scheduled


class ProfileError(ValueError):
    """An excitation profile request that cannot be honoured; the message says why."""


@dataclass(frozen=True)
class ProfileSpec:
    """The SetProfile.srv request fields (channel unit for amplitude/offset)."""

    profile: str = "none"
    amplitude: float = 0.0
    offset: float = 0.0
    frequency_hz: float = 0.0
    start_hz: float = 0.0
    stop_hz: float = 0.0
    duration_s: float = 0.0
    frequencies_hz: tuple[float, ...] = ()
    file_path: str = ""
    ramp_s: float = 0.0
    start_time_s: float = 0.0


@dataclass
class Profile:
    """A validated profile; call :meth:`value` (scalar) or :meth:`values` (array)."""

    spec: ProfileSpec
    peak: float                               # max |excitation| (without offset)
    _lines_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    _phases: np.ndarray = field(default_factory=lambda: np.zeros(0))
    _scale: float = 1.0
    _file_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    _file_v: np.ndarray = field(default_factory=lambda: np.zeros(0))
    _duration_s: float = 0.0

    @property
    def kind(self) -> str:
        return self.spec.profile

    @property
    def lines_hz(self) -> np.ndarray:
        """Excited frequencies [Hz] (sine: one; multisine: all; others: empty)."""
        if self.kind == "sine":
            return np.array([self.spec.frequency_hz])
        return self._lines_hz.copy()

    def values(self, t: np.ndarray) -> np.ndarray:
        """Profile values at profile times ``t`` [s] (vectorised).

        Parameters
        ----------
        t : numpy.ndarray
            Profile times [s] (t = 0 at the profile's start), any shape.

        Returns
        -------
        numpy.ndarray
            Values in the channel's unit, shape of ``t``: excitation × ramp + offset
            (the offset alone before t = 0).
        """
        t = np.asarray(t, dtype=float)
        sp = self.spec
        a = sp.amplitude
        kind = sp.profile
        if kind == "none":
            x = np.zeros_like(t)
        elif kind == "sine":
            x = a * np.sin(2 * np.pi * sp.frequency_hz * t)
        elif kind == "step":
            x = np.where(t >= 0, a, 0.0)
        elif kind == "drop":
            x = np.where((t >= 0) & (t < self._duration_s), a, 0.0)
        elif kind == "chirp":
            T = self._duration_s
            ph = 2 * np.pi * (sp.start_hz * t + (sp.stop_hz - sp.start_hz) * t**2 / (2 * T))
            x = np.where((t >= 0) & (t <= T), a * np.sin(ph), 0.0)
        elif kind == "multisine":
            x = self._scale * np.sin(2 * np.pi * np.multiply.outer(t, self._lines_hz) + self._phases).sum(axis=-1)
        else:  # file
            x = np.interp(t, self._file_t, self._file_v, left=0.0, right=0.0)
        x = np.where(t >= 0, x, 0.0)
        if sp.ramp_s > 0:
            ramp = np.where(t < sp.ramp_s, 0.5 * (1 - np.cos(np.pi * np.clip(t, 0, None) / sp.ramp_s)), 1.0)
            x = x * ramp
        return x + sp.offset

    def value(self, t: float) -> float:
        """Profile value at profile time ``t`` [s] (scalar paths for the kinds a 1 kHz tick
        meets most: a numpy call per tick costs more than the rest of the roll actuator's tick).

        Parameters
        ----------
        t : float
            Profile time [s] (t = 0 at the profile's start).

        Returns
        -------
        float
            Value in the channel's unit, the same as :meth:`values` gives.
        """
        sp = self.spec
        if sp.profile == "none":
            return float(sp.offset)
        if sp.profile == "sine":
            if t < 0:
                return float(sp.offset)
            x = sp.amplitude * math.sin(2 * math.pi * sp.frequency_hz * t)
            if sp.ramp_s > 0 and t < sp.ramp_s:
                x *= 0.5 * (1 - math.cos(math.pi * t / sp.ramp_s))
            return float(x + sp.offset)
        return float(self.values(np.array(t)))


def _finite(name: str, value: float) -> float:
    return finite(name, value, ProfileError)


def _frequency(name: str, value: float) -> float:
    if not 0 < value <= MAX_FREQUENCY_HZ:
        raise ProfileError(f"{name} must be in (0, {MAX_FREQUENCY_HZ:g}] Hz (at least {MIN_SAMPLES_PER_PERIOD} "
                           f"samples per period at {TICK_RATE_HZ:g} Hz), got {value:g}")
    return value


def start_tick(start_time_s: float, next_tick: int, tick_period_s: float, past: str = "refuse") -> int:
    """The tick at which a profile requested for experiment time ``start_time_s`` starts.

    ``start_time_s = 0`` means ``next_tick``. A start before ``next_tick`` is refused
    (``past="refuse"``) or moved to ``next_tick`` (``past="clamp"``); one more than
    MAX_START_LEAD_S after it is refused, so the tick is always a sane uint64.

    Parameters
    ----------
    start_time_s : float
        Requested start, experiment time [s], in [0, MAX_START_TIME_S]; 0 = the next tick.
    next_tick : int
        Index of the next tick to be played.
    tick_period_s : float
        Tick period [s]; the start is rounded to the nearest tick.
    past : str
        ``"clamp"`` moves a start in the past to ``next_tick``; any other value refuses it.

    Returns
    -------
    int
        The tick index the profile starts at.

    Raises
    ------
    ProfileError
        Non-finite, negative, past (when refused) or too-far start time.
    """
    t = _finite("start_time_s", start_time_s)
    if t < 0 or t > MAX_START_TIME_S:
        raise ProfileError(f"start_time_s must be in [0, {MAX_START_TIME_S:g}] s (0 = the next tick), got {t:g}")
    if t == 0.0:
        return int(next_tick)
    k = int(round(t / tick_period_s))
    if k < next_tick:
        if past == "clamp":
            return int(next_tick)
        raise ProfileError(f"start_time_s {t:g} s is in the past (next tick is at {next_tick * tick_period_s:g} s)")
    if (k - next_tick) * tick_period_s > MAX_START_LEAD_S:
        raise ProfileError(f"start_time_s {t:.9g} s is more than {MAX_START_LEAD_S:g} s after the next tick "
                           f"({next_tick * tick_period_s:g} s)")
    return k


def read_profile_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a ``time_s,value`` CSV; times finite and strictly increasing.

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file (header ``time_s,value``, at least 2 samples; blank rows skipped).

    Returns
    -------
    t : numpy.ndarray
        Sample times [s], shape (n,).
    v : numpy.ndarray
        Sample values (channel unit), shape (n,).

    Raises
    ------
    ProfileError
        Unreadable file, wrong header, a row that is not 2 finite numbers, times not
        strictly increasing, or fewer than 2 samples (messages name file:line).
    """
    path = Path(path)
    try:
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise ProfileError(f"cannot read profile file {path}: {exc.strerror or exc}") from None
    if not rows or [c.strip() for c in rows[0]] != ["time_s", "value"]:
        raise ProfileError(f"{path}:1: header must be 'time_s,value'")
    t, v = [], []
    for line_no, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != 2:
            raise ProfileError(f"{path}:{line_no}: expected 2 columns, got {len(row)}")
        try:
            ti, vi = float(row[0]), float(row[1])
        except ValueError:
            raise ProfileError(f"{path}:{line_no}: not numbers: {row!r}") from None
        if not (math.isfinite(ti) and math.isfinite(vi)):
            raise ProfileError(f"{path}:{line_no}: values must be finite: {row!r}")
        if t and ti <= t[-1]:
            raise ProfileError(f"{path}:{line_no}: time_s must increase ({ti} after {t[-1]})")
        t.append(ti)
        v.append(vi)
    if len(t) < 2:
        raise ProfileError(f"{path}: needs at least 2 samples, has {len(t)}")
    return np.array(t), np.array(v)


def schroeder_phases(n_lines: int) -> np.ndarray:
    """φ_k = −π k(k−1)/N, k = 1..N (Schroeder's low-crest-factor phases).

    Parameters
    ----------
    n_lines : int
        Number of lines N.

    Returns
    -------
    numpy.ndarray
        Phases φ_k [rad], shape (N,).
    """
    k = np.arange(1, n_lines + 1)
    return -np.pi * k * (k - 1) / n_lines


def _unit_peak(lines: np.ndarray, phases: np.ndarray, period_s: float) -> float:
    """Peak of Σ sin(2π f_k t + φ_k) over one period, on a grid of 0.1 ms (coarser, down to
    the 1 ms tick the profile is played at, when lines × samples would exceed 2e6), in chunks."""
    step = min(1.0 / TICK_RATE_HZ, max(1e-4, period_s * lines.size / 2e6))
    grid = np.arange(0.0, period_s, step)
    chunk = max(1, int(2e6 // max(1, lines.size)))
    peak = 0.0
    for i in range(0, grid.size, chunk):
        g = grid[i:i + chunk]
        peak = max(peak, float(np.abs(np.sin(2 * np.pi * np.multiply.outer(g, lines) + phases).sum(axis=-1)).max()))
    return peak if peak > 0 else float("inf")


def make_profile(spec: ProfileSpec, amplitude_limit: float, unit: str = "") -> Profile:
    """Validate ``spec`` against the channel's amplitude limit and build the profile.

    Parameters
    ----------
    spec : ProfileSpec
        The request (amplitude and offset in the channel's unit, frequencies [Hz], times [s]).
    amplitude_limit : float
        Largest allowed |offset| + peak, channel unit.
    unit : str
        The channel's unit, only for the error message.

    Returns
    -------
    Profile
        The validated profile (profile name stripped and lower-cased, numeric fields as float; the
        kind's default duration applied where ``duration_s`` is 0).

    Raises
    ------
    ProfileError
        Unknown profile name, non-finite or out-of-range field, or
        |offset| + peak > ``amplitude_limit`` (message names the field and the limit).
    """
    kind = spec.profile.strip().lower() if isinstance(spec.profile, str) else spec.profile
    if kind not in PROFILE_KINDS:
        raise ProfileError(f"unknown profile {spec.profile!r}; known: {', '.join(PROFILE_KINDS)}")
    for name in ("amplitude", "offset", "frequency_hz", "start_hz", "stop_hz", "duration_s",
                 "ramp_s", "start_time_s"):
        _finite(name, getattr(spec, name))
    freqs = tuple(_finite("frequencies_hz", f) for f in spec.frequencies_hz)
    if spec.duration_s < 0 or spec.ramp_s < 0 or spec.start_time_s < 0:
        raise ProfileError("duration_s, ramp_s and start_time_s must be >= 0")
    for name in ("duration_s", "ramp_s"):
        if getattr(spec, name) > MAX_DURATION_S:
            raise ProfileError(f"{name} must be at most {MAX_DURATION_S:g} s (24 h), got {getattr(spec, name):g}")
    if spec.start_time_s > MAX_START_TIME_S:
        raise ProfileError(f"start_time_s must be at most {MAX_START_TIME_S:g} s, got {spec.start_time_s:g}")
    if len(freqs) > MAX_MULTISINE_LINES:
        raise ProfileError(f"frequencies_hz has {len(freqs)} lines; at most {MAX_MULTISINE_LINES}")
    # a field that is set must be valid even where this profile does not use it (0 = unset)
    for name in ("frequency_hz", "start_hz", "stop_hz"):
        if getattr(spec, name) != 0:
            _frequency(name, float(getattr(spec, name)))
    for f in freqs:
        _frequency("frequencies_hz", f)
    spec = ProfileSpec(kind, float(spec.amplitude), float(spec.offset), float(spec.frequency_hz),
                       float(spec.start_hz), float(spec.stop_hz), float(spec.duration_s), freqs,
                       spec.file_path, float(spec.ramp_s), float(spec.start_time_s))
    if kind in ("sine", "chirp", "multisine") and spec.amplitude < 0:
        raise ProfileError(f"amplitude of a {kind} is its peak and must be >= 0, got {spec.amplitude:g}")
    duration = spec.duration_s or DEFAULT_DURATION_S.get(kind, 0.0)
    prof = Profile(spec, peak=abs(spec.amplitude), _duration_s=duration)
    if kind == "none":
        prof.peak = 0.0
    elif kind == "sine":
        _frequency("frequency_hz", spec.frequency_hz)
    elif kind == "chirp":
        _frequency("start_hz", spec.start_hz)
        _frequency("stop_hz", spec.stop_hz)
    elif kind == "multisine":
        if duration > MAX_MULTISINE_PERIOD_S:
            raise ProfileError(f"multisine period duration_s must be at most {MAX_MULTISINE_PERIOD_S:g} s, "
                               f"got {duration:g}")
        if freqs:
            lines = np.array([_frequency("frequencies_hz", f) for f in freqs])
        else:
            _frequency("start_hz", spec.start_hz)
            _frequency("stop_hz", spec.stop_hz)
            if spec.stop_hz < spec.start_hz:
                raise ProfileError(f"stop_hz ({spec.stop_hz:g}) must be >= start_hz ({spec.start_hz:g})")
            k = np.arange(math.ceil(spec.start_hz * duration - 1e-9), math.floor(spec.stop_hz * duration + 1e-9) + 1)
            lines = k[k > 0] / duration
            if lines.size == 0:
                raise ProfileError(f"no multiple of 1/{duration:g} s inside [{spec.start_hz:g}, {spec.stop_hz:g}] Hz")
            if lines.size > MAX_MULTISINE_LINES:
                raise ProfileError(f"the band [{spec.start_hz:g}, {spec.stop_hz:g}] Hz at 1/{duration:g} s spacing "
                                   f"has {lines.size} lines; at most {MAX_MULTISINE_LINES} (narrow the band or "
                                   f"shorten duration_s)")
        prof._lines_hz = lines
        prof._phases = schroeder_phases(lines.size)
        prof._scale = spec.amplitude / _unit_peak(lines, prof._phases, duration)
    elif kind == "file":
        if not spec.file_path:
            raise ProfileError("profile 'file' needs file_path (a CSV with header time_s,value)")
        prof._file_t, prof._file_v = read_profile_csv(spec.file_path)
        prof.peak = float(np.abs(prof._file_v).max())
    total = abs(spec.offset) + prof.peak
    if total > amplitude_limit:
        raise ProfileError(f"|offset| + peak = {total:g} {unit} exceeds the channel's limit "
                           f"{amplitude_limit:g} {unit}".replace("  ", " "))
    return prof


NO_PROFILE = make_profile(ProfileSpec("none"), amplitude_limit=0.0)
