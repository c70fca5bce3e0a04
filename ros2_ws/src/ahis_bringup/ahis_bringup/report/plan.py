"""The demo's experiment plan: frequency grids, timing estimate (pure).

Timing of one stepped-sine step follows the sweep manager's plan (ahis_sysid.core.sweep_plan):
settle max(settle_time_s, settle_cycles / f), then ``periods`` whole periods recorded.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

DEFAULT_GRID_HZ = (0.5, 1.0, 1.5, 1.8, 2.0, 2.1, 2.2, 2.4, 3.0, 4.0)
"""Coarse, log-spaced at the ends and dense around the 2–2.3 Hz roll resonance (RIG.md §8).

Above ~4 Hz the command → roll response (4 poles, 1 zero) is below 0.1 mrad at the default
amplitude, so the default stops there."""

MULTISINE_GRID_HZ = tuple(round(0.25 * k, 3) for k in range(1, 21))
"""--multisine: evenly spaced lines (the multisine's fundamental is their spacing, 0.25 Hz = 4 s periods)."""

RESEARCH_ATTENUATION_DB = {"moderate": 4.0, "aggressive": 8.0}
"""Resonant-peak attenuation the research reported on the real rig (RIG.md §10, chapter 8)."""


def full_grid() -> tuple[float, ...]:
    """The research's grid: 0.1 Hz steps, 0.1–10 Hz."""
    return tuple(float(f) for f in np.round(np.arange(1, 101) * 0.1, 3))


@dataclass(frozen=True)
class Timing:
    settle_time_s: float = 2.5
    settle_cycles: int = 2
    periods: int = 3
    overhead_s: float = 0.6      # start lead + post roll + ramp slack per run


@dataclass(frozen=True)
class DemoPlan:
    grid_hz: tuple[float, ...]
    timing: Timing = field(default_factory=Timing)
    multisine: bool = False
    command_amplitude_rad_s: float = 15.0
    disturbance_amplitude_nm: float = 15.0
    drop_hold_moment_nm: float = 150.0
    drop_hold_s: float = 3.0
    drop_record_s: float = 4.0
    settings: tuple[str, ...] = ("moderate", "aggressive")

    def sweep_time_s(self) -> float:
        """Emulated seconds of one sweep on ``grid_hz``."""
        t = self.timing
        f = np.asarray(self.grid_hz, dtype=float)
        if self.multisine:
            period = 1.0 / _base_frequency(f)
            return float(max(t.settle_time_s, t.settle_cycles * period) + t.periods * period + t.overhead_s)
        return float(np.sum(np.maximum(t.settle_time_s, t.settle_cycles / f) + t.periods / f) + t.overhead_s)

    def drop_time_s(self) -> float:
        return self.drop_hold_s + self.drop_record_s + self.timing.overhead_s

    def stages(self) -> list[tuple[str, float]]:
        """(stage name, emulated seconds) of every experiment, in order."""
        out = [("command → roll sweep (open loop)", self.sweep_time_s()),
               ("disturbance → roll sweep (open loop)", self.sweep_time_s())]
        out += [(f"disturbance → roll sweep ({s})", self.sweep_time_s()) for s in self.settings]
        out += [("drop test (open loop)", self.drop_time_s())]
        out += [(f"drop test ({s})", self.drop_time_s()) for s in self.settings]
        return out

    def total_time_s(self) -> float:
        return float(sum(t for _n, t in self.stages()))


def _base_frequency(f: np.ndarray) -> float:
    """Largest frequency of which every line is an integer multiple (to 1 mHz)."""
    mhz = np.round(f * 1000).astype(int)
    g = int(np.gcd.reduce(mhz))
    return g / 1000.0


def parse_grid(text: str) -> tuple[float, ...]:
    """``"0.5,1,2.1"`` → sorted unique frequencies; ValueError with the reason."""
    try:
        vals = sorted({float(v) for v in text.split(",") if v.strip()})
    except ValueError:
        raise ValueError(f"--grid expects comma-separated frequencies in Hz, got {text!r}") from None
    if len(vals) < 3:
        raise ValueError("--grid needs at least 3 frequencies (a 4-pole/1-zero fit has 6 coefficients)")
    if not all(np.isfinite(vals)) or vals[0] <= 0 or vals[-1] > 50:
        raise ValueError(f"--grid frequencies must be in (0, 50] Hz, got {vals}")
    return tuple(vals)


def fmt_duration(seconds: float) -> str:
    if not np.isfinite(seconds):
        return "?"
    m, s = divmod(int(round(max(0.0, seconds))), 60)
    return f"{m:d}:{s:02d}"
