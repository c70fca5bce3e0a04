"""``ahis bench loop`` / ``ahis bench lockstep``: the loop benchmarks of issue 14 (ahis_bringup.bench)."""
from __future__ import annotations

import json
import os
import sys


def register(sub) -> None:
    p = sub.add_parser("bench", help="loop benchmarks (real-time loop, lockstep demo graph) as JSON")
    bsub = p.add_subparsers(dest="bench", required=True)
    lp = bsub.add_parser("loop", help="real time, LQG moderate armed, safety monitor + recorder running")
    lp.add_argument("--graph", choices=("emulated", "real"), default="emulated",
                    help="emulated plant, or rig bridge + fake device [emulated]")
    lp.add_argument("--tick-priority", type=int, default=None, metavar="P",
                    help="plant tick thread SCHED_FIFO priority, 0 = normal [the plant's installed plant.yaml]")
    ls = bsub.add_parser("lockstep", help="the whole demo graph in lockstep, armed, recording")
    for q in (lp, ls):
        q.add_argument("--seconds", type=float, default=20.0, help="measured (emulated) seconds [20]")
        q.add_argument("--layout", choices=("composed", "separate"), default="composed",
                       help="process layout of the loop [composed]")
        q.add_argument("--json", action="store_true", help="one line of JSON (default: indented JSON)")
        q.set_defaults(func=cmd_bench)


def cmd_bench(args) -> int:
    from ahis_bringup import bench
    try:
        if args.bench == "loop":
            result = bench.loop(args.seconds, args.layout, args.graph, args.tick_priority)
        else:
            result = bench.lockstep(args.seconds, args.layout)
        status = 0
    except bench.BenchError as exc:
        # no figures: the JSON says why, so a script comparing runs records the failure too
        result = {"bench": args.bench, "layout": args.layout, "graph": getattr(args, "graph", "emulated"),
                  "seconds": args.seconds, "error": str(exc)}
        print(f"ahis bench {args.bench}: {exc}", file=sys.stderr, flush=True)
        status = 1
    print(json.dumps(result) if args.json else json.dumps(result, indent=2), flush=True)
    # the conditions belong with the figures (the machine may be shared): on stderr, JSON stays clean
    print(f"load average {' '.join(f'{v:.2f}' for v in os.getloadavg())}, {os.cpu_count()} CPUs",
          file=sys.stderr, flush=True)
    return status
