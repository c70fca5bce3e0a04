"""``ahis bag info BAG`` and ``ahis bag repair BAG``."""
from __future__ import annotations

import sys
from pathlib import Path

from ahis_sysid.bag import BagError, bag_info, read_step_markers, repair


def register(sub) -> None:
    p = sub.add_parser("bag", help="inspect or repair a recorded bag (info/repair)")
    bsub = p.add_subparsers(dest="bag_command", metavar="ACTION")
    i = bsub.add_parser("info", help="topics, message counts, duration and the recorded steps of a bag")
    i.add_argument("bag", type=Path, help="bag directory (holds metadata.yaml and <name>_0.mcap)")
    i.add_argument("--no-steps", action="store_true", help="do not list the step markers")
    i.set_defaults(func=cmd_info)
    r = bsub.add_parser("repair", help="rebuild metadata.yaml (and the MCAP summary) of a bag whose recorder was killed")
    r.add_argument("bag", type=Path)
    r.set_defaults(func=cmd_repair)
    p.set_defaults(func=lambda _a: (p.print_help(sys.stderr), 2)[1])


def cmd_info(args) -> int:
    try:
        info = bag_info(args.bag)
        steps = [] if args.no_steps else read_step_markers(args.bag)
    except BagError as exc:
        print(f"ahis bag info: {exc}", file=sys.stderr)
        return 1
    print(f"bag:       {info.path}")
    print(f"duration:  {info.duration_ns / 1e9:.3f} s   messages: {info.message_count}"
          + ("" if info.complete else "   (repaired)"))
    width = max((len(n) for n, _t, _c in info.topics), default=5)
    print("topics:")
    for name, type_name, count in info.topics:
        print(f"  {name:<{width}}  {count:>9}  {type_name}")
    if steps:
        print(f"steps ({len(steps)}, {steps[0].kind} on {steps[0].channel}, run {steps[0].run_name}):")
        print(f"  {'#':>4} {'f [Hz]':>10} {'amplitude':>10} {'periods':>7} {'samples':>8} {'first seq':>10} {'window [s]':>22}")
        for s in steps:
            t0, t1 = s.window_start_ns / 1e9, s.window_end_ns / 1e9
            print(f"  {s.step_index:>4} {s.frequency_hz:>10.5g} {s.amplitude:>10.4g} {s.periods:>7} "
                  f"{s.sample_count:>8} {s.first_sequence:>10} {t0:>10.3f}-{t1:<11.3f}")
    elif not args.no_steps:
        print("steps: none")
    return 0


def cmd_repair(args) -> int:
    try:
        report = repair(args.bag)
    except BagError as exc:
        print(f"ahis bag repair: {exc}", file=sys.stderr)
        return 1
    if report.was_complete:
        print(f"{report.bag_dir}: the MCAP file was complete; metadata.yaml rebuilt ({report.message_count} messages)")
    else:
        print(f"{report.bag_dir}: recovered {report.message_count} messages up to the last complete chunk "
              f"(stopped at: {report.error}); damaged original kept as {report.backup}")
    for name, count in report.counts.items():
        print(f"  {name}  {count}")
    return 0
