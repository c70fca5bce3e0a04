"""Measurement → command latency with the real plant in real time (goal p50 ≤ 300 µs, p99 ≤ 1 ms,
missed samples < 0.1 %): ``ahis bench loop`` (ahis_bringup.bench.loop), both layouts side by side.

Usage: bash -c '. bin/env.sh && python benchmarks/bench_lqg_latency_rig.py [seconds] [--graph real]'
"""
from __future__ import annotations

import json
import os
import sys

from ahis_bringup.bench import loop


def main() -> None:
    seconds = float(next((a for a in sys.argv[1:] if not a.startswith("--")), 10.0))
    graph_name = "real" if "--graph" in sys.argv and "real" in sys.argv else "emulated"
    for layout in ("composed", "separate"):
        print(json.dumps(loop(seconds, layout, graph_name)), flush=True)
    print(f"load average {os.getloadavg()}", file=sys.stderr)


if __name__ == "__main__":
    main()
