#!/usr/bin/env python3
"""Real-time mode: tick period error p50/p99 and missed ticks of the plant node.

The plant runs in realtime mode for --seconds (with both sensors and the roll actuator
subscribed, as in the emulated graph) and reports its own tick start times, measured on
the steady clock inside the tick thread. Goal: p99 period error ≤ 100 µs (rclpy's
default timer measured p99 ≈ 240 µs on these machines).
Run: bash -c '. bin/env.sh && python benchmarks/plant_realtime_ticks.py --seconds 60'
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _graph import run_plant  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--alone", action="store_true", help="run the plant without the other nodes")
    ap.add_argument("--layout", choices=("composed", "separate"), default="composed")
    args = ap.parse_args()
    others = () if args.alone else ("lvdt_sensor", "pressure_sensor", "roll_actuator")
    rep = run_plant({"clock_mode": "realtime", "duration_s": args.seconds}, others, timeout_s=60 + 2 * args.seconds, layout=args.layout)
    pe, la = rep["period_error_us"], rep["lateness_us"]
    print(f"realtime ticks over {args.seconds:g} s ({rep['ticks']} ticks, {'plant alone' if args.alone else 'with sensors + roll actuator'}):")
    print(f"  period error p50 {pe['p50']:.1f} us, p99 {pe['p99']:.1f} us (goal <= 100 us), max {pe['max']:.0f} us")
    print(f"  lateness     p50 {la['p50']:.1f} us, p99 {la['p99']:.1f} us, max {la['max']:.0f} us")
    print(f"  missed ticks {rep['missed_ticks']}")


if __name__ == "__main__":
    main()
