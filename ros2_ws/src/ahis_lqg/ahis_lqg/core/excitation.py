"""Additive motor-speed excitation profiles (SetProfile.srv vocabulary), pure functions of time.

Minimal local interface until the plant engineer's shared excitation-profile
module in ``ahis_plant_sim.core`` lands: ``make_profile(**fields)`` returns a
callable ``value(t_s) -> float`` (channel unit, here rad/s) with t measured from
the profile's start.
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

PROFILES = ("none", "sine", "step", "chirp", "multisine")


class ProfileError(ValueError):
    pass


def _ramp(t: float, ramp_s: float) -> float:
    if ramp_s <= 0 or t >= ramp_s:
        return 1.0
    return 0.5 * (1 - math.cos(math.pi * max(t, 0.0) / ramp_s))


def make_profile(profile: str, amplitude: float = 0.0, offset: float = 0.0, frequency_hz: float = 0.0,
                 start_hz: float = 0.0, stop_hz: float = 0.0, duration_s: float = 0.0,
                 frequencies_hz: Sequence[float] = (), ramp_s: float = 0.0,
                 max_abs: float = math.inf) -> Callable[[float], float]:
    """Profile callable; ProfileError for unknown names, non-finite values or too large amplitudes."""
    if profile not in PROFILES:
        raise ProfileError(f"unknown profile {profile!r}; known here: {', '.join(PROFILES)}")
    vals = [amplitude, offset, frequency_hz, start_hz, stop_hz, duration_s, ramp_s, *frequencies_hz]
    if not all(math.isfinite(v) for v in vals):
        raise ProfileError("profile values must be finite")
    freqs = np.asarray(list(frequencies_hz), dtype=float)
    peak = abs(offset) + abs(amplitude) * (max(1, freqs.size) if profile == "multisine" else 1)
    if profile != "none" and peak > max_abs:
        raise ProfileError(f"profile peak {peak:.4g} exceeds the channel limit {max_abs:.4g}")
    if profile == "none":
        return lambda t: 0.0
    if profile == "sine":
        if not frequency_hz > 0:
            raise ProfileError("sine needs frequency_hz > 0")
        w = 2 * math.pi * frequency_hz
        return lambda t: offset + _ramp(t, ramp_s) * amplitude * math.sin(w * t) if t >= 0 else 0.0
    if profile == "step":
        return lambda t: (offset + amplitude) if t >= 0 else 0.0
    if profile == "chirp":
        if not (start_hz > 0 and stop_hz > 0 and duration_s > 0):
            raise ProfileError("chirp needs start_hz, stop_hz and duration_s > 0")
        k = (stop_hz - start_hz) / duration_s

        def chirp(t: float) -> float:
            if t < 0:
                return 0.0
            tt = min(t, duration_s)
            return offset + _ramp(t, ramp_s) * amplitude * math.sin(2 * math.pi * (start_hz * tt + 0.5 * k * tt * tt))
        return chirp
    # multisine
    if freqs.size == 0:
        if not (start_hz > 0 and stop_hz > start_hz):
            raise ProfileError("multisine needs frequencies_hz or start_hz < stop_hz")
        freqs = np.arange(start_hz, stop_hz + 1e-9, start_hz)
    phases = -np.pi * np.arange(freqs.size) * (np.arange(freqs.size) + 1) / freqs.size  # Schroeder
    return lambda t: (offset + _ramp(t, ramp_s) * amplitude * float(np.sum(np.sin(2 * np.pi * freqs * t + phases))))\
        if t >= 0 else 0.0
