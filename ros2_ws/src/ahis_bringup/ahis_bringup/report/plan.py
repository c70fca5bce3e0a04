"""The demo's experiment plan: frequency grids, timing estimate (pure).

Timing of one stepped-sine step follows the sweep manager's plan (ahis_sysid.core.sweep_plan):
settle max(settle_time_s, settle_cycles / f), then ``periods`` whole periods recorded.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

DEFAULT_GRID_HZ = (0.5, 1.0, 1.5, 1.8, 2.0, 2.1, 2.2, 2.4, 3.0, 4.0)
"""Command → roll identification grid: coarse, log-spaced at the ends and dense around the
2–2.3 Hz roll resonance (RIG.md §8); 10 points for the 6 coefficients of 4 poles / 1 zero.

Above ~4 Hz the command → roll response (4 poles, 1 zero) is below 0.1 mrad at the default
amplitude, so the default stops there."""

DEFAULT_DISTURBANCE_GRID_HZ = (1.0, 1.5, 1.8, 2.0, 2.1, 2.2, 2.4, 3.0)
"""Roll moment → roll sweeps (open and closed loop) of the default plan: only the resonance
region, where the attenuation is read (the low and high ends add minutes, not information)."""

MULTISINE_GRID_HZ = tuple(round(0.25 * k, 3) for k in range(1, 21))
"""--multisine: evenly spaced lines (the multisine's fundamental is their spacing, 0.25 Hz = 4 s periods)."""

RESEARCH_ATTENUATION_DB = {"moderate": 4.0, "aggressive": 8.0}
"""Resonant-peak attenuation the research reported on the real rig (RIG.md §10, chapter 8)."""


def full_grid() -> tuple[float, ...]:
    """The research's grid: 0.1 Hz steps, 0.1–10 Hz."""
    return tuple(float(f) for f in np.round(np.arange(1, 101) * 0.1, 3))


@dataclass(frozen=True)
class Timing:
    settle_time_s: float = 4.0
    """≈ 2.7 decay times of the roll mode (τ = 1/ζω ≈ 1.5 s, RIG.md §8): with 2.5 s the
    previous step's ringing biased the resonant points by up to 1.7 dB and the fitted
    model by 1.25 dB; 4 s gives 0.5 dB, 5 s 0.15 dB (offline, the same plan on the twin)."""
    settle_cycles: int = 2
    periods: int = 3
    overhead_s: float = 0.6      # start lead + post roll + ramp slack per run


@dataclass(frozen=True)
class DemoPlan:
    grid_hz: tuple[float, ...]
    timing: Timing = field(default_factory=Timing)
    disturbance_grid_hz: tuple[float, ...] | None = None   # None: grid_hz
    multisine: bool = False
    command_amplitude_rad_s: float = 15.0
    disturbance_amplitude_nm: float = 15.0
    drop_hold_moment_nm: float = 150.0
    drop_hold_s: float = 3.0
    drop_record_s: float = 4.0
    drop_settle_s: float = 3.0
    """Wait before each drop test (after the sweep before it; same controller mode, so no
    mode-change transient): the roll mode (τ ≈ 1.5 s) rings down, the prediction starts at rest."""
    settings: tuple[str, ...] = ("moderate", "aggressive")

    @property
    def dist_grid_hz(self) -> tuple[float, ...]:
        return self.disturbance_grid_hz or self.grid_hz

    def sweep_time_s(self, grid_hz: tuple[float, ...] | None = None) -> float:
        """Emulated seconds of one sweep on ``grid_hz`` (default: the command grid)."""
        t = self.timing
        f = np.asarray(grid_hz or self.grid_hz, dtype=float)
        if self.multisine:
            period = 1.0 / _base_frequency(f)
            return float(max(t.settle_time_s, t.settle_cycles * period) + t.periods * period + t.overhead_s)
        return float(np.sum(np.maximum(t.settle_time_s, t.settle_cycles / f) + t.periods / f) + t.overhead_s)

    def drop_time_s(self) -> float:
        return self.drop_settle_s + self.drop_hold_s + self.drop_record_s + self.timing.overhead_s

    def stages(self) -> list[tuple[str, float]]:
        """(stage name, emulated seconds) of every experiment, in order.

        Each controller setting's sweep and drop test run back to back (open loop, then each
        setting), so a drop test starts in the mode the sweep before it ran in.
        """
        dist = self.sweep_time_s(self.dist_grid_hz)
        out = [("command → roll sweep (open loop)", self.sweep_time_s())]
        for s in ("open loop",) + tuple(self.settings):
            out += [(f"disturbance → roll sweep ({s})", dist), (f"drop test ({s})", self.drop_time_s())]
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


def grid_text(plan: DemoPlan) -> str:
    """The plan's frequency grids in words (progress lines, the report's summary)."""
    g, d = plan.grid_hz, plan.dist_grid_hz
    text = f"{len(g)} frequencies {g[0]:.3g}–{g[-1]:.3g} Hz"
    return text if d == g else f"{text} (command → roll), {len(d)} in {d[0]:.3g}–{d[-1]:.3g} Hz (roll moment → roll)"
