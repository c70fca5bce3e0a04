#!/usr/bin/env python3
"""The node graph in lockstep: plant + lvdt_sensor + pressure_sensor + roll_actuator.

The plant waits for the roll actuator's DisturbanceCommand each tick (and not for a motor
command no node sends). Prints emulated s per wall s from tick 0 to the last tick
(goal ≥ 3× real time), median and spread over --repeats runs.
Run: bash -c '. bin/env.sh && python benchmarks/plant_lockstep_graph.py --seconds 5'
"""
from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _graph import run_plant  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="emulated seconds per run")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--layout", choices=("composed", "separate"), default="composed")
    args = ap.parse_args()
    factors, missed = [], []
    for _ in range(args.repeats):
        rep = run_plant({"clock_mode": "lockstep", "duration_s": args.seconds,
                         "lockstep_wait_for": "[disturbance_command]", "lockstep_min_subscribers": 3},
                        ("lvdt_sensor", "pressure_sensor", "roll_actuator"), timeout_s=60 + 100 * args.seconds, layout=args.layout)
        factors.append(rep["realtime_factor"])
        missed.append(rep["missed_deadlines"])
    print(f"lockstep graph, {args.seconds:g} emulated s per run, {args.repeats} run(s): "
          f"median {statistics.median(factors):.2f}x real time (min {min(factors):.2f}x, max {max(factors):.2f}x), "
          f"missed deadlines {missed}; goal >= 3x")


if __name__ == "__main__":
    main()
