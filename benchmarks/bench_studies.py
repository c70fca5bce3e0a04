"""Wall time of each simulation scenario and of --compare (goal: every default scenario < 2 s).

    bash -c '. bin/env.sh && python benchmarks/bench_studies.py [--repeat N]'

Prints, per scenario, the median and spread of N runs of the core study (scenario
build + simulation + peak table, no files) with the default controller
(physical_lqr), with --compare (three systems), and the one-off cost of the
first call (imports of python-control/slycot for the LQR design), separately.
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

GOAL_S = 2.0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--with-files", action="store_true", help="also time writing PNG/MD/CSV (plots dominate)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    from ahis_plant_sim.core.parameters import RigParameters
    from ahis_studies.core.scenarios import DEFAULT_SCENARIOS, SCENARIOS
    from ahis_studies.core.study import run_study
    p = RigParameters()
    run_study("step", p)  # warm-up: imports + LQR design
    print(f"first call (imports, physical_lqr design): {time.perf_counter() - t0:.2f} s (one-off)")
    print(f"{'scenario':22s} {'mode':10s} {'median [s]':>10s} {'min':>7s} {'max':>7s}  goal {GOAL_S:.0f} s")
    for name in SCENARIOS:
        for compare in (False, True):
            times = []
            for _ in range(args.repeat):
                with tempfile.TemporaryDirectory() as tmp:
                    t = time.perf_counter()
                    run_study(name, p, compare=compare, out_dir=Path(tmp) if args.with_files else None)
                    times.append(time.perf_counter() - t)
            med = statistics.median(times)
            mark = "" if name not in DEFAULT_SCENARIOS or compare else ("ok" if med < GOAL_S else "OVER GOAL")
            print(f"{name:22s} {'--compare' if compare else 'single':10s} {med:10.3f} {min(times):7.3f} "
                  f"{max(times):7.3f}  {mark}")


if __name__ == "__main__":
    main()
