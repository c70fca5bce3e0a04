"""The simulation scenarios of RIG.md §10 (chapter 5 of the source) as input time series.

Every scenario is a set of input signals on the 1 kHz tick grid: the roll force
f_r [N] (RIG.md §3, f_r = m_s·a_l·h/b from a lateral acceleration a_l) and the
road displacements w1, w2 [m] under the left and right wheels.

The source does not give its scenario amplitudes. Ours (all in
:class:`ScenarioSettings`, stated in every report):

- ``step``: a_l steps from 0 to ``lateral_acceleration`` (default 0.3 g) at
  ``step_time``.
- ``sine-1hz``: a_l = A·sin(2π·1 Hz·t) from t = 0, A = ``lateral_acceleration``.
- ``sine-resonant``: the same at the passive HIS's roll resonance ω_r (computed
  from the model by the runner; the source states 17.5 rad/s).
- ``road``: ISO 8608 class C road at 60 km/h, independent left/right tracks
  (see :mod:`ahis_studies.core.road`), faded in over the first second, no roll force.
- ``single-lane-change`` / ``double-lane-change``: ISO 3888-1 course at 50 km/h,
  cycloid path → sine-shaped a_l (see :mod:`ahis_studies.core.lane_change`).

Note on f_r: with the G matrix of eq 4.7 the roll force acts as −f_r on the
left body point and +f_r on the right one, a roll moment 2b·f_r = 2·m_s·a_l·h.
RIG.md §3 defines f_r = m_s·a_l·h/b as printed; we keep that definition (so the
equivalent lateral acceleration of a given f_r is what the source would say).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ahis_studies.core import lane_change, road

GRAVITY = 9.80665
KMH = 1.0 / 3.6
TICK_SECONDS = 1e-3
"""The rig's tick (RIG.md §1: 1 kHz), also the simulation step."""

SCENARIOS = ("step", "sine-1hz", "sine-resonant", "road", "single-lane-change", "double-lane-change")
DEFAULT_SCENARIOS = ("step", "sine-1hz", "sine-resonant")
"""The three scenarios of the source's peak-value table (RIG.md §10)."""
SOURCE_RESONANCE_RAD_S = 17.5
"""Passive-system roll resonance stated by the source (RIG.md §10)."""


class ScenarioError(ValueError):
    """Unknown scenario or impossible scenario setting."""


@dataclass(frozen=True)
class ScenarioSettings:
    """Amplitudes, speeds and durations of the scenarios (the source gives none; these are ours)."""

    lateral_acceleration: float = 0.3 * GRAVITY
    """a_l of the step and the sines [m/s²]."""
    step_time: float = 0.5
    step_rise_time: float = 0.0
    """0: an ideal step (the source's case); > 0: a raised-cosine ramp over this time [s]
    (a driver's steering input takes a few tenths of a second)."""
    sine_frequency_hz: float = 1.0
    road_class: str = "C"
    road_speed: float = 60.0 * KMH
    track_correlation: float = 0.0
    lane_change_speed: float = 50.0 * KMH
    lane_change_start: float = 0.5
    road_fade_in: float = 1.0
    """The road profile is faded in with a raised cosine over this time [s], so the run starts
    from rest on a level road instead of with a step onto the profile."""
    durations: dict[str, float] = field(default_factory=lambda: {
        "step": 3.0, "sine-1hz": 5.0, "sine-resonant": 5.0, "road": 10.0,
        "single-lane-change": 5.0, "double-lane-change": 10.0,
    })

    def as_dict(self) -> dict:
        """The settings as a plain dict (dataclasses.asdict; SI values, durations per scenario [s]).

        Returns
        -------
        dict
            Field name → value.
        """
        return asdict(self)


@dataclass(frozen=True)
class Scenario:
    """Input time series of one scenario, on the tick grid."""

    name: str
    description: str
    time: np.ndarray                 # [s]
    lateral_acceleration: np.ndarray  # a_l [m/s²] (zero for road)
    roll_force: np.ndarray           # f_r [N] (RIG.md §3)
    road_left: np.ndarray            # w1 [m]
    road_right: np.ndarray           # w2 [m]

    @property
    def inputs(self) -> np.ndarray:
        """Disturbance inputs (w1, w2, f_r) per tick, shape (N, 3)."""
        return np.column_stack([self.road_left, self.road_right, self.roll_force])


def roll_force_from_lateral_acceleration(lateral_acceleration, body_mass: float, cg_height: float,
                                         half_track: float):
    """f_r = m_s·a_l·h/b [N] (RIG.md §3).

    Parameters
    ----------
    lateral_acceleration : float or array_like
        a_l [m/s²].
    body_mass : float
        Sprung mass m_s [kg].
    cg_height : float
        Height h of the centre of gravity [m].
    half_track : float
        Half track b [m].

    Returns
    -------
    numpy.ndarray or float
        Roll force f_r [N], same shape as ``lateral_acceleration``.
    """
    return body_mass * np.asarray(lateral_acceleration, dtype=float) * cg_height / half_track


def build_scenario(name: str, *, body_mass: float, cg_height: float, half_track: float,
                   resonance_rad_s: float = SOURCE_RESONANCE_RAD_S,
                   settings: ScenarioSettings | None = None, seed: int = 0,
                   sample_time: float = TICK_SECONDS) -> Scenario:
    """The input series of scenario ``name`` (one of :data:`SCENARIOS`).

    Parameters
    ----------
    name : str
        Scenario name, one of :data:`SCENARIOS`.
    body_mass, cg_height, half_track : float
        m_s [kg], h [m], b [m] for f_r = m_s·a_l·h/b.
    resonance_rad_s : float
        Passive roll resonance ω_r used by ``sine-resonant`` [rad/s].
    settings : ScenarioSettings, optional
        Amplitudes, speeds and durations; None = the defaults.
    seed : int
        Seeds the road profile (the only random scenario).
    sample_time : float
        Step of the time grid [s] (default TICK_SECONDS, 1 ms).

    Returns
    -------
    Scenario
        Time [s], a_l [m/s²], f_r [N] and road w1, w2 [m] on round(duration / sample_time) + 1 samples
        from t = 0, with a description of the inputs.

    Raises
    ------
    ScenarioError
        For an unknown scenario, a negative ``step_rise_time`` or a resonance that is not a positive
        finite number (``sine-resonant``).
    """
    s = settings or ScenarioSettings()
    if name not in SCENARIOS:
        raise ScenarioError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}")
    duration = s.durations[name]
    n = int(round(duration / sample_time)) + 1
    t = np.arange(n) * sample_time
    zeros = np.zeros(n)
    a_l, w1, w2 = zeros, zeros, zeros
    a_g = s.lateral_acceleration / GRAVITY
    if name == "step":
        if s.step_rise_time > 0:
            ramp = np.clip((t - s.step_time) / s.step_rise_time, 0.0, 1.0)
            a_l = s.lateral_acceleration * 0.5 * (1.0 - np.cos(np.pi * ramp))
            shape = f", raised-cosine rise over {s.step_rise_time:g} s"
        elif s.step_rise_time == 0:
            a_l = np.where(t >= s.step_time, s.lateral_acceleration, 0.0)
            shape = " (ideal step)"
        else:
            raise ScenarioError(f"step_rise_time must be >= 0 s, got {s.step_rise_time!r}")
        text = f"step of lateral acceleration 0 → {a_g:.2f} g ({s.lateral_acceleration:.3g} m/s²) at t = {s.step_time} s{shape}"
    elif name == "sine-1hz":
        a_l = s.lateral_acceleration * np.sin(2 * np.pi * s.sine_frequency_hz * t)
        text = (f"sine of lateral acceleration, {a_g:.2f} g ({s.lateral_acceleration:.3g} m/s²) amplitude, "
                f"{s.sine_frequency_hz:g} Hz, from t = 0")
    elif name == "sine-resonant":
        if not (resonance_rad_s > 0 and math.isfinite(resonance_rad_s)):
            raise ScenarioError(f"resonance must be a positive frequency in rad/s, got {resonance_rad_s!r}")
        a_l = s.lateral_acceleration * np.sin(resonance_rad_s * t)
        text = (f"sine of lateral acceleration, {a_g:.2f} g ({s.lateral_acceleration:.3g} m/s²) amplitude, "
                f"at the passive roll resonance "
                f"{resonance_rad_s:.2f} rad/s ({resonance_rad_s / (2 * np.pi):.2f} Hz), from t = 0")
    elif name == "road":
        w1, w2 = road.iso8608_tracks(n, sample_time, s.road_speed, s.road_class, s.track_correlation, seed)
        if s.road_fade_in > 0:
            fade = 0.5 * (1.0 - np.cos(np.pi * np.clip(t / s.road_fade_in, 0.0, 1.0)))
            w1, w2 = w1 * fade, w2 * fade
        text = (f"ISO 8608 class {s.road_class} road at {s.road_speed / KMH:.0f} km/h, "
                f"left/right track correlation ρ = {s.track_correlation:g} "
                f"({'independent' if s.track_correlation == 0 else 'partially correlated'}), "
                f"faded in over {s.road_fade_in:g} s, seed {seed}")
    else:
        kind = "single" if name == "single-lane-change" else "double"
        fn = lane_change.single_lane_change if kind == "single" else lane_change.double_lane_change
        a_l = fn(t, s.lane_change_start, s.lane_change_speed)
        text = (f"{kind} lane change (ISO 3888-1 geometry, cycloid path → sine-shaped a_l) at "
                f"{s.lane_change_speed / KMH:.0f} km/h, peak {np.max(np.abs(a_l)) / GRAVITY:.2f} g")
    f_r = roll_force_from_lateral_acceleration(a_l, body_mass, cg_height, half_track)
    return Scenario(name, text, t, np.asarray(a_l, float), f_r, np.asarray(w1, float), np.asarray(w2, float))
