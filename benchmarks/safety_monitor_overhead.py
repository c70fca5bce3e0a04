"""Monitor overhead on the 1 kHz loop: tick-period p99 with and without safety_monitor (goal: no measurable change).

A stand-in for the plant's tick loop (benchmarks/_rig_loop_standin.py) publishes
the monitor's three 1 kHz inputs; it runs ``--repeats`` times alone and with the
safety_monitor subscribed, alternating (the machine is shared, so alternation
spreads the background load over both). Printed: p50/p99/max of the period per
run, and the medians side by side. With the plant merged, the same comparison
should be made on the plant's own loop statistics.

Run:  bash -c '. bin/env.sh && AHIS_DOMAIN_ID=15 python benchmarks/safety_monitor_overhead.py --seconds 5 --repeats 3'
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))


def loop_run(seconds: float) -> dict:
    out = subprocess.run([sys.executable, str(HERE / "_rig_loop_standin.py"), str(seconds)],
                         capture_output=True, text=True, timeout=seconds + 60)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    from ahis_bringup.graph import graph
    from harness import Launcher
    launcher = Launcher(Path(tempfile.mkdtemp(prefix="ahis_bench_")), dict(os.environ))
    spec = next(s for s in graph("emulated") if s.name == "safety_monitor")
    results = {"without monitor": [], "with monitor": []}
    try:
        for _ in range(args.repeats):
            results["without monitor"].append(loop_run(args.seconds))
            proc = launcher.start(spec.name, spec.argv())
            time.sleep(3.0)   # node start-up (not timed)
            results["with monitor"].append(loop_run(args.seconds))
            launcher.stop_all()
            launcher.procs.clear()
            if proc.alive():
                print("monitor did not stop", file=sys.stderr)
    finally:
        launcher.stop_all()
    print(f"1 kHz stand-in loop, {args.seconds:.0f} s per run, {args.repeats} runs each (period in ms)")
    for label, runs in results.items():
        for r in runs:
            print(f"  {label:16} p50 {r['p50_ms']:.3f}  p99 {r['p99_ms']:.3f}  max {r['max_ms']:.2f}")
    med = {k: statistics.median(r["p99_ms"] for r in v) for k, v in results.items()}
    spread = {k: (min(r["p99_ms"] for r in v), max(r["p99_ms"] for r in v)) for k, v in results.items()}
    print("  median p99: " + "   ".join(f"{k} {med[k]:.3f} (range {spread[k][0]:.3f}-{spread[k][1]:.3f})"
                                       for k in med))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
