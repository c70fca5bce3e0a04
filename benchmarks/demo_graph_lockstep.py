#!/usr/bin/env python3
"""The whole emulated graph of `ahis demo` in lockstep, both layouts side by side: ``ahis bench lockstep``
(ahis_bringup.bench.lockstep) — emulated s per wall s of a closed-loop stepped sine (LQG moderate armed,
recording), the plant's missed deadlines, samples recorded vs expected.

This is the figure the demo's budget depends on (≈ 3.9 emulated minutes by default).
Run: bash -c '. bin/env.sh && python benchmarks/demo_graph_lockstep.py --seconds 10'
"""
from __future__ import annotations

import argparse
import json
import os
import sys

from ahis_bringup.bench import lockstep


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="emulated seconds of the sweep (approximately)")
    ap.add_argument("--layouts", default="composed,separate")
    args = ap.parse_args()
    for layout in args.layouts.split(","):
        print(json.dumps(lockstep(args.seconds, layout)), flush=True)
    print(f"load average {os.getloadavg()}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
