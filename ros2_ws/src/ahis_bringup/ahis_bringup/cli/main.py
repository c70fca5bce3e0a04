"""``ahis``: one entry point for every job (run it as ``bin/ahis``).

Each subcommand lives in its own module, listed in ``COMMANDS``; a module
provides ``register(subparsers)`` that adds its parser(s) with
``set_defaults(func=...)``. Modules are imported lazily, so ``ahis --help`` and
light commands start fast.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from ahis_common.errors import UsageError

COMMANDS: dict[str, tuple[str, str]] = {
    # name: (module, one-line help)
    "up": ("ahis_bringup.cli.graph_cmds", "start the rig graph (default: the emulated rig)"),
    "down": ("ahis_bringup.cli.graph_cmds", "stop the graph started by 'up'"),
    "status": ("ahis_bringup.cli.graph_cmds", "list running nodes, topics and services"),
    "design": ("ahis_lqg.cli", "design a compensator (design lqg --model MODEL.yaml ...)"),
    "sweep": ("ahis_sysid.cli_experiment", "run a forced-vibration sweep (start/status/stop)"),
    "drop-test": ("ahis_sysid.cli_experiment", "run a drop test"),
    "bag": ("ahis_sysid.cli_bag", "inspect or repair a recorded bag (info/repair)"),
    "identify": ("ahis_sysid.cli_identify", "FRF points and a fitted model from a bag"),
    "fit": ("ahis_sysid.cli_identify", "fit a transfer function to an FRF table (CSV)"),
    "replay": ("ahis_sysid.cli_identify", "republish a bag's topics with their recorded timing"),
    "monitor": ("ahis_safety.cli_monitor", "live terminal view of the rig"),
    "live": ("ahis_bringup.cli.live", "live view: Foxglove WebSocket and a browser scope (read-only)"),
    "simulate": ("ahis_studies.cli", "time-domain simulation studies with peak-value tables"),
    "demo": ("ahis_bringup.cli.demo", "the research workflow end to end on the emulated rig"),
    "bench": ("ahis_bringup.cli.bench", "loop benchmarks as JSON (bench loop / bench lockstep)"),
    "params": ("ahis_bringup.parameter_table", "every node's declared ROS parameters as a Markdown table"),
}


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ahis", description="Active-HIS rig control: emulated/real rig graph, experiments, identification, design.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    modules = dict.fromkeys(m for n, (m, _h) in COMMANDS.items() if n == only)
    for module in modules:
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name is None or not module.startswith(exc.name):
                raise
            raise UsageError(f"'{only}' is not implemented yet ({module} missing)") from None
        mod.register(sub)
    for name, (_module, helptext) in COMMANDS.items():
        if name not in sub.choices:  # listed in the help without importing its module
            sub.add_parser(name, help=helptext)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    first = next((a for a in argv if not a.startswith("-")), None)
    if first is not None and first not in COMMANDS:
        build_parser(only="").print_usage(sys.stderr)
        print(f"ahis: unknown command {first!r}; commands: {', '.join(COMMANDS)}", file=sys.stderr)
        return 2
    try:
        parser = build_parser(only=first)
    except UsageError as exc:
        print(f"ahis: {exc}", file=sys.stderr)
        return 2
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except UsageError as exc:
        parser.print_usage(sys.stderr)
        print(f"ahis {args.command}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
