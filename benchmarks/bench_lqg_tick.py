"""Per-tick compute time of the compensator core (goal: median ≤ 20 µs, p99 ≤ 50 µs).

Runs Compensator.tick_si (LQG law + the PID/integral laws that track alongside,
limits, unit conversion) on a noisy roll sequence, in lqg mode, armed.
Usage: bin/env.sh python benchmarks/bench_lqg_tick.py [n_ticks]
"""
from __future__ import annotations

import sys
import time

import numpy as np

from ahis_lqg.core import compensator as core


def main(n: int = 20000) -> None:
    law, _ = core.lqg_law_for("moderate", 1e-3)
    comp = core.build({}, 1e-3, law)
    comp.set_mode("lqg")
    comp.arm(True)
    roll = 1e-3 * np.sin(np.arange(n) * 2 * np.pi * 2.1e-3) + np.random.default_rng(0).normal(0, 3e-4, n)
    times = np.empty(n)
    clock = time.perf_counter_ns
    for k in range(n):
        t0 = clock()
        comp.tick_si(float(roll[k]))
        times[k] = clock() - t0
    us = times[1000:] / 1e3
    print(f"per-tick compute ({n - 1000} ticks): median {np.median(us):.1f} µs (goal ≤ 20), "
          f"p99 {np.percentile(us, 99):.1f} µs (goal ≤ 50), max {us.max():.1f} µs")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20000)
