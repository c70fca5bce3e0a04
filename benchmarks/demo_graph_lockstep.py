#!/usr/bin/env python3
"""The whole emulated graph of `ahis demo` in lockstep: emulated s per wall s.

Every node of the emulated graph as its own process (plant waiting for the motor and the
disturbance commands, both sensors, roll actuator, compensator armed in LQG moderate,
safety monitor, recorder recording, sweep manager running a closed-loop stepped sine),
started exactly as `ahis demo` starts it, on a leased isolated domain. The figure is the
sweep's emulated time over its wall time (what the demo's progress line shows), median
and spread over --repeats sweeps on one graph.

This is the figure the demo's 10-minute budget depends on (≈ 3.5 emulated minutes by
default): wall minutes ≈ 3.5 / factor + set-up + analysis.
Run: bash -c '. bin/env.sh && python benchmarks/demo_graph_lockstep.py --seconds 10 --repeats 3'
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="emulated seconds per sweep (approximately)")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()

    from ahis_bringup.domain import lease_domain
    lease = lease_domain()
    os.environ["ROS_DOMAIN_ID"] = str(lease.domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    from ahis_bringup.cli import demo
    from ahis_bringup.report.plan import DemoPlan

    out = Path(tempfile.mkdtemp(prefix="ahis_bench_demo_graph_"))
    # one frequency well off the resonance, repeated until the sweep is about --seconds long
    t = DemoPlan(grid_hz=(3.0,)).timing
    per_step = max(t.settle_time_s, t.settle_cycles / 3.0) + t.periods / 3.0
    steps = max(1, round(args.seconds / per_step))
    plan = DemoPlan(grid_hz=tuple(3.0 + 0.01 * i for i in range(steps)))
    g = demo.Graph(out, "identified", seed=0)
    factors = []
    try:
        t0 = time.monotonic()
        g.start(timeout_s=120)
        g.arm()
        print(f"graph up and armed in {time.monotonic() - t0:.1f} s (domain {lease.domain_id})", file=sys.stderr)
        prog = demo.Progress(plan, 1)
        from ahis_lqg.core.presets import preset_design
        from ahis_lqg.core import compfile
        comp = compfile.write(preset_design("moderate", ts=1e-3), out / "moderate.yaml")
        for i in range(args.repeats):
            req = demo._sweep_request(plan, "disturbance", plan.disturbance_amplitude_nm, "lqg", str(comp),
                                      f"bench_{i}")
            _bag, emu, wall = demo.run_experiment(g, prog, 0, "sweep_start", req)
            factors.append(emu / wall)
            print(f"  sweep {i + 1}/{args.repeats}: {emu:.1f} emulated s in {wall:.1f} wall s = "
                  f"{emu / wall:.2f}x real time", file=sys.stderr)
    finally:
        g.stop()
        lease.release()
    print(f"demo graph (9 processes, lockstep, recording, LQG armed), {len(factors)} sweep(s) of "
          f"≈{args.seconds:g} emulated s: median {statistics.median(factors):.2f}x real time "
          f"(min {min(factors):.2f}x, max {max(factors):.2f}x); os.cpu_count() = {os.cpu_count()}, "
          f"load average at the end {os.getloadavg()[0]:.1f}. The default demo needs ≥ 0.5x to fit "
          f"its ≈ 3.5 emulated minutes in ≈ 7 wall minutes.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
