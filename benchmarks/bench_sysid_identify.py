"""Identification benchmarks (issue 6): bag → FRF table throughput, fit time per model.

    bash -c '. bin/env.sh && python benchmarks/bench_sysid_identify.py [--seconds 120] [--repeats 3]'

Goals: bag → FRF table ≥ 200 000 msg/s (all messages in the bag counted: the rig's
four 1 kHz streams + markers, as a sweep records them); fit ≤ 1 s per model;
``--orders auto`` (order selection, issue 17) on a 30-point FRF: a few seconds.
Prints medians with min–max over the repeats.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ahis_sysid.core.frf import read_frf_csv
from ahis_sysid.core.identify import identify_bag
from ahis_sysid.core.synthetic_bag import StepSpec, simulate_stepped_sine, write_run_bag
from ahis_sysid.core.tf_fit import fit_transfer_function, select_order

# the research's tables: ../shared next to the checkout, or AHIS_SHARED_DIR (a git worktree sits deeper)
SHARED = Path(os.environ.get("AHIS_SHARED_DIR") or Path(__file__).resolve().parents[2] / "shared") / "spec" / "data"


def spread(values):
    return f"median {statistics.median(values):.4g} (min {min(values):.4g}, max {max(values):.4g})"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=120.0, help="recorded run length (emulated s)")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()

    # a sweep-like bag: 1 kHz lvdt, disturbance command, adc, pressure + markers
    freqs = 1.0 / (np.rint(1.0 / (np.geomspace(0.2, 10, 30) * 1e-3)) * 1e-3)
    per_step = args.seconds / len(freqs)
    steps = [StepSpec(f, max(1, int((per_step / 2) * f)), per_step / 2, 800.0) for f in freqs]
    run = simulate_stepped_sine([-97.64, 1.063e4], [1, 1.547, 176.7], steps, input_scale=1e-3,
                                output_scale=1e3, noise_std=2e-5)
    with tempfile.TemporaryDirectory() as tmp:
        bag = write_run_bag(Path(tmp) / "bench", run, extra_streams=True)
        rates, times = [], []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            ident = identify_bag(bag, "/rig/disturbance_command.roll_moment_nm", "/sensors/lvdt.roll_angle_rad")
            dt = time.perf_counter() - t0
            times.append(dt)
            rates.append(ident.message_count / dt)
        size_mb = sum(f.stat().st_size for f in bag.iterdir()) / 1e6
        print(f"bag → FRF table: {ident.message_count} messages ({size_mb:.1f} MB, {len(ident.table)} steps) "
              f"in {spread(times)} s")
        print(f"  throughput: {spread(rates)} msg/s   goal ≥ 200000 msg/s   "
              f"ratio {statistics.median(rates) / 2e5:.2f}×")

    for name, n, m in (("actuator_speed_to_displacement", 2, 0), ("actuator_displacement_to_roll", 2, 1)):
        table = read_frf_csv(SHARED / f"{name}.csv")
        ts = []
        for _ in range(max(args.repeats, 5)):
            t0 = time.perf_counter()
            fit_transfer_function(table, n, m)
            ts.append(time.perf_counter() - t0)
        print(f"fit {name} ({n} poles, {m} zeros, {len(table)} points): {spread(ts)} s   goal ≤ 1 s")
    table = ident.table
    for n, m in ((2, 1), (4, 2)):
        ts = []
        for _ in range(max(args.repeats, 5)):
            t0 = time.perf_counter()
            fit_transfer_function(table, n, m)
            ts.append(time.perf_counter() - t0)
        print(f"fit twin sweep ({n} poles, {m} zeros, {len(table)} points): {spread(ts)} s   goal ≤ 1 s")
    # --orders auto (issue 17): poles 1–4, zeros 0..poles+2, several starts each, on 30-point FRFs
    # with per-point std (the twin sweep above, and a 30-point table through the sensor chain)
    from ahis_sysid.core.synthetic_bag import synthetic_frf
    from ahis_sysid.core.tf_fit import DEFAULT_STARTS
    chain = synthetic_frf([-97.64, 1.063e4], [1, 1.547, 176.7], np.geomspace(0.5, 5, 30), seed=0)
    for label, tab in (("twin sweep", table), ("sensor-chain FRF", chain)):
        weights = None if tab.sigma_complex() is None else 1.0 / tab.sigma_complex() ** 2
        ts = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            sel = select_order(tab, range(1, 5), weights=weights)
            ts.append(time.perf_counter() - t0)
        print(f"--orders auto on the {label} ({len(tab)} points, {len(sel.candidates)} candidates × "
              f"{DEFAULT_STARTS} starts, chose {sel.best.n_poles}/{sel.best.n_zeros} by {sel.criterion}): "
              f"{spread(ts)} s = {statistics.median(ts) / len(sel.candidates):.3g} s per candidate   "
              f"goal: a few seconds")
    print(f"load average at the end: {' '.join(f'{v:.1f}' for v in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
