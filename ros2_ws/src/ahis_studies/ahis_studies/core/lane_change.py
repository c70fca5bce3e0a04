"""Lateral-acceleration profiles of single and double lane changes.

Path shape (our approximation, stated once): each lane change follows a
cycloid-like path over a transition length L with lateral offset Y,

    y(x) = Y·(x/L − sin(2πx/L)/(2π)),   a_l = v²·y''(x) = v²·Y·(2π/L²)·sin(2πx/L)

i.e. one full sine period of lateral acceleration that starts and ends at zero
(no jump in a_l, as a driver's smooth steering gives).

Geometry (source: ISO 3888-1 severe double lane change course): entry 15 m,
lane change over 30 m, side lane 25 m, lane change back over 25 m, exit 15 m,
lateral offset 3.5 m. The single lane change is the first transition alone
(30 m, 3.5 m). The speed is a parameter (default 50 km/h; at 60 km/h the 25 m
return would need ≈ 1 g, beyond a road car and the linear model's validity).
"""
from __future__ import annotations

import numpy as np

ISO3888_OFFSET_M = 3.5
ISO3888_SECTIONS_M = {"entry": 15.0, "change": 30.0, "side_lane": 25.0, "change_back": 25.0, "exit": 15.0}


class LaneChangeError(ValueError):
    """A lane change was asked for with impossible settings."""


def transition_lateral_acceleration(distance: np.ndarray, length: float, offset: float,
                                    speed: float) -> np.ndarray:
    """a_l [m/s²] along one cycloid transition; zero outside 0 ≤ x ≤ length.

    Parameters
    ----------
    distance : array_like
        Distance x along the transition from its start [m].
    length : float
        Transition length L [m].
    offset : float
        Lateral offset Y [m].
    speed : float
        Vehicle speed v [m/s].

    Returns
    -------
    numpy.ndarray
        a_l = v²·Y·(2π/L²)·sin(2πx/L) [m/s²], same shape as ``distance``.
    """
    x = np.asarray(distance, dtype=float)
    inside = (x >= 0.0) & (x <= length)
    return np.where(inside, speed ** 2 * offset * 2.0 * np.pi / length ** 2 * np.sin(2.0 * np.pi * x / length), 0.0)


def _check(speed: float) -> None:
    if not speed > 0:
        raise LaneChangeError(f"vehicle speed must be > 0 m/s, got {speed!r}")


def single_lane_change(time: np.ndarray, start_time: float, speed: float,
                       length: float = ISO3888_SECTIONS_M["change"],
                       offset: float = ISO3888_OFFSET_M) -> np.ndarray:
    """Lateral acceleration [m/s²] of one lane change beginning at ``start_time`` [s].

    Parameters
    ----------
    time : array_like
        Time [s].
    start_time : float
        Time the transition starts (x = 0) [s].
    speed : float
        Vehicle speed v [m/s] (> 0); x = v·(t − start_time).
    length : float
        Transition length L [m] (default: the ISO 3888-1 lane change, 30 m).
    offset : float
        Lateral offset Y [m] (default 3.5 m).

    Returns
    -------
    numpy.ndarray
        a_l [m/s²], same shape as ``time``; zero before and after the transition.

    Raises
    ------
    LaneChangeError
        If ``speed`` is not > 0.
    """
    _check(speed)
    return transition_lateral_acceleration(speed * (np.asarray(time) - start_time), length, offset, speed)


def double_lane_change(time: np.ndarray, start_time: float, speed: float,
                       offset: float = ISO3888_OFFSET_M) -> np.ndarray:
    """Lateral acceleration [m/s²] along the ISO 3888-1 course; the entry section starts at ``start_time``.

    Out into the side lane (positive a_l first), then back (negative first).

    Parameters
    ----------
    time : array_like
        Time [s].
    start_time : float
        Time the entry section starts [s].
    speed : float
        Vehicle speed v [m/s] (> 0).
    offset : float
        Lateral offset Y of both transitions [m] (default 3.5 m).

    Returns
    -------
    numpy.ndarray
        a_l [m/s²], same shape as ``time``.

    Raises
    ------
    LaneChangeError
        If ``speed`` is not > 0.
    """
    _check(speed)
    s = ISO3888_SECTIONS_M
    x = speed * (np.asarray(time) - start_time)
    out = transition_lateral_acceleration(x - s["entry"], s["change"], offset, speed)
    back_start = s["entry"] + s["change"] + s["side_lane"]
    back = transition_lateral_acceleration(x - back_start, s["change_back"], offset, speed)
    return out - back


def course_length(kind: str) -> float:
    """Length of the course [m]: 'single' (entry + change) or 'double' (all sections).

    Parameters
    ----------
    kind : str
        ``single``; any other value gives the double lane change.

    Returns
    -------
    float
        Course length [m]: 45 m (single) or 110 m (double).
    """
    s = ISO3888_SECTIONS_M
    return s["entry"] + s["change"] if kind == "single" else sum(s.values())
