"""``ahis identify``, ``ahis fit`` and ``ahis replay`` (register(sub) adds all three).

- ``identify BAG --input TOPIC[.FIELD] --output TOPIC[.FIELD] [--poles N --zeros M | --orders auto] --out DIR [--json]``
  FRF table (CSV), fitted model (MODEL.yaml), Bode plot (PNG) and report (Markdown) from a sweep's bag.
- ``fit FRF.csv (--poles N --zeros M | --orders auto) [--magnitude db|abs] [--json]``: a transfer
  function fitted to a table. ``--orders auto`` fits poles 1..--max-poles, zeros 0..poles + 2 and
  chooses as ``tf_fit.select_order`` says; ``--json`` then adds ``"candidates"`` and ``"chosen"``.
- ``replay BAG [--rate X] [--topics ...]``: republish a bag's messages on ROS with their recorded timing.

Data errors (a missing topic or field, a bad step, a bad CSV, too many parameters)
print one line naming what is wrong and exit with status 1.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Optional

DATA_ERROR = 1


def _orders(text: str) -> str:
    if text != "auto":
        raise argparse.ArgumentTypeError("--orders takes 'auto' (or give --poles/--zeros)")
    return text


def _fail(command: str, exc: Exception) -> int:
    print(f"ahis {command}: error: {exc}", file=sys.stderr)
    return DATA_ERROR


def _fit_or_select(table, args):
    from ahis_sysid.core.tf_fit import fit_transfer_function, point_weights, select_order
    weights = point_weights(table, args.weights)
    if args.poles is not None:
        return fit_transfer_function(table, args.poles, args.zeros or 0, weights=weights,
                                     enforce_stability=not args.no_stability), None
    sel = select_order(table, range(1, args.max_poles + 1), None, criterion=args.criterion,
                       weights=weights, enforce_stability=not args.no_stability)
    return sel.best, sel


def candidate_row(c) -> dict:
    """One candidate of an order selection as plain data (the ``--json`` "candidates" rows)."""
    s = c.statistics
    return {"poles": c.n_poles, "zeros": c.n_zeros, "n_parameters": s.n_parameters,
            "fit_percent": s.fit_percent, "weighted_fit_percent": s.weighted_fit_percent,
            "mse": s.mse, "fpe": s.fpe, "aic": s.aic, "chi2": s.chi2, "chi2_dof": s.chi2_dof,
            "chi2_per_dof": s.chi2_per_dof, "chi2_p": s.chi2_p, "stable": c.stable,
            "integrator": c.integrator, "rejected": list(c.rejected)}


def selection_summary(selection) -> dict:
    """``"candidates": [...]``, ``"chosen": {...}``, the rule and notes of an order selection."""
    chosen = candidate_row(selection.best)
    return {"candidates": [candidate_row(c) for c in selection.candidates], "chosen": chosen,
            "selection": {"criterion": selection.criterion, "rule": selection.rule, "notes": list(selection.notes)}}


# ---------------------------------------------------------------- identify

def cmd_identify(args: argparse.Namespace) -> int:
    from ahis_sysid.bag import BagError
    from ahis_sysid.core.errors import IdentificationError
    from ahis_sysid.core.frf import write_frf_csv
    from ahis_sysid.core.identify import identify_bag
    from ahis_sysid.core.report import bode_png, markdown_report, write_model_yaml

    try:
        ident = identify_bag(args.bag, args.input, args.output, reference_channel=args.reference,
                             units=args.units, skip_bad_steps=args.skip_bad_steps)
        fit, selection = (None, None) if args.no_fit else _fit_or_select(ident.table, args)
    except (IdentificationError, BagError, FileNotFoundError) as exc:
        return _fail("identify", exc)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    name = f"{ident.input.field}_to_{ident.output.field}"
    csv_path = write_frf_csv(ident.table, out / "frf.csv")
    files = {"frf_csv": str(csv_path)}
    title = f"{ident.input} → {ident.output}"
    if fit is not None:
        files["model_yaml"] = str(write_model_yaml(out / "MODEL.yaml", fit, input_unit=ident.input_unit,
                                                   output_unit=ident.output_unit, source=str(args.bag),
                                                   channel=f"{ident.input} -> {ident.output}"))
    files["bode_png"] = str(bode_png(out / "bode.png", ident.table, fit, input_unit=ident.input_unit,
                                     output_unit=ident.output_unit, title=title))
    extra = ["## Steps", "", "| step | f [Hz] | status | note |", "|---|---|---|---|"]
    extra += [f"| {s.step_index} | {s.frequency_hz:g} | {s.status} | {s.reason} |" for s in ident.steps]
    extra += [""] + [f"- {n}" for n in ident.notes] + [""]
    files["report"] = str(markdown_report(out / "report.md", fit, ident.table, title=f"Identification: {title}",
                                          input_unit=ident.input_unit, output_unit=ident.output_unit,
                                          source=str(args.bag), selection=selection, extra=extra,
                                          bode_name="bode.png"))
    summary = {
        "bag": str(args.bag), "input": str(ident.input), "output": str(ident.output),
        "reference": None if ident.reference is None else str(ident.reference),
        "input_unit": ident.input_unit, "output_unit": ident.output_unit,
        "sample_period_s": ident.sample_period_s, "points": len(ident.table),
        "complete_steps": ident.complete_steps, "missing_steps": ident.missing_steps,
        "bad_steps": [{"step": s.step_index, "reason": s.reason} for s in ident.steps if s.status == "bad"],
        "truncated": ident.truncated, "messages": ident.message_count, **files,
        "model": None if fit is None else fit.as_dict(),
    }
    if selection is not None:
        summary.update(selection_summary(selection))
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"{len(ident.table)} FRF points from {len(ident.complete_steps)} steps of {args.bag} "
              f"({ident.input_unit} → {ident.output_unit})")
        if ident.missing_steps:
            print(f"missing steps (bag truncated or run ended): {ident.missing_steps}")
        if selection is not None:
            _print_selection(selection)
        if fit is not None:
            from ahis_sysid.core.report import tf_text
            s = fit.statistics
            print(f"G(s) = {tf_text(fit)}  fit {s.fit_percent:.2f} %{_weighted_text(s)}  MSE {s.mse:.4g}  "
                  f"FPE {s.fpe:.4g}  stable {fit.stable}")
        print(f"uncertainty: {'per-point std from the recorded periods and neighbouring bins' if ident.table.sigma_complex() is not None else 'none (single-period steps)'}; "
              f"weighting: {'1/σ²' if fit is not None and fit.weighted else 'none'}")
        for key, value in files.items():
            print(f"{key}: {value}")
    return 0


# ---------------------------------------------------------------- fit

def cmd_fit(args: argparse.Namespace) -> int:
    from ahis_sysid.core.errors import IdentificationError
    from ahis_sysid.core.frf import read_frf_csv

    try:
        table = read_frf_csv(args.csv, magnitude=args.magnitude)
        fit, selection = _fit_or_select(table, args)
    except IdentificationError as exc:
        return _fail("fit", exc)
    if args.out:
        from ahis_sysid.core.report import bode_png, markdown_report, write_model_yaml
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        write_model_yaml(out / "MODEL.yaml", fit, input_unit=args.input_unit, output_unit=args.output_unit,
                         source=str(args.csv))
        bode_png(out / "bode.png", table, fit, input_unit=args.input_unit, output_unit=args.output_unit,
                 title=Path(args.csv).stem)
        markdown_report(out / "report.md", fit, table, title=f"Fit: {Path(args.csv).name}",
                        input_unit=args.input_unit, output_unit=args.output_unit, source=str(args.csv),
                        selection=selection, bode_name="bode.png")
    if args.json:
        out = fit.as_dict()
        if selection is not None:
            out.update(selection_summary(selection))
        print(json.dumps(out, indent=2))
    else:
        from ahis_sysid.core.report import tf_text
        if selection is not None:
            _print_selection(selection)
        s = fit.statistics
        print(f"G(s) = {tf_text(fit)}")
        print(f"fit {s.fit_percent:.2f} %{_weighted_text(s)}   MSE {s.mse:.6g}   FPE {s.fpe:.6g}   stable {fit.stable}"
              + (" (marginally)" if fit.marginal else ""))
        if fit.unconstrained is not None:
            u = fit.unconstrained
            print(f"unconstrained optimum: G(s) = {tf_text(u)}  fit {u.statistics.fit_percent:.2f} %  "
                  f"MSE {u.statistics.mse:.6g}  FPE {u.statistics.fpe:.6g}  stable {u.stable}")
    return 0


def _weighted_text(s) -> str:
    out = "" if s.weighted_fit_percent is None else f" (weighted {s.weighted_fit_percent:.2f} %)"
    if s.chi2_per_dof is not None:
        out += f"  χ²/dof {s.chi2_per_dof:.3g} (p = {s.chi2_p:.3g})"
    return out


def _print_selection(selection) -> None:
    from ahis_sysid.core.report import candidate_table
    for line in candidate_table(selection):
        print(line)


# ---------------------------------------------------------------- replay

def cmd_replay(args: argparse.Namespace) -> int:
    from ahis_sysid.bag import BagError
    try:
        from ahis_sysid.replay import replay_bag
        from ahis_common.cli import namespace_of
        count = replay_bag(args.bag, rate=args.rate, topics=args.topics, namespace=namespace_of(args),
                           clock_hz=args.clock,
                           wait_for_subscribers_s=args.wait_for_subscribers, quiet=args.json)
    except BagError as exc:
        return _fail("replay", exc)
    if args.json:
        print(json.dumps({"bag": str(args.bag), "published": count}))
    return 0


# ---------------------------------------------------------------- parsers

def _add_fit_options(p: argparse.ArgumentParser, auto_default: bool) -> None:
    p.add_argument("--poles", type=int, help="number of poles n")
    p.add_argument("--zeros", type=int, help="number of zeros m (default 0)")
    p.add_argument("--orders", type=_orders, help="'auto': select the orders by --criterion" +
                   (" (the default without --poles)" if auto_default else ""))
    p.add_argument("--max-poles", type=int, default=4, help="largest n tried by --orders auto (default 4)")
    p.add_argument("--criterion", choices=("auto", "chi2", "fpe", "aic"), default="auto",
                   help="order selection: auto (default) = the χ² test against the points' std when the table "
                        "has them, else the lowest order within 5 %% of the best FPE; aic: within ΔAIC ≤ 2")
    # tf_fit.WEIGHT_MODES, spelled out: importing tf_fit (scipy) here would slow every `ahis` start
    p.add_argument("--weights", choices=("auto", "std", "none"), default="auto",
                   help="auto: 1/σ² when the table has std columns; std: require them; none: unweighted")
    p.add_argument("--no-stability", action="store_true", help="do not enforce stability (unconstrained fit)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")


def _check_orders(args: argparse.Namespace, parser: argparse.ArgumentParser, required: bool) -> None:
    if args.poles is not None and args.orders:
        parser.error("give --poles/--zeros or --orders auto, not both")
    if args.zeros is not None and args.poles is None:
        parser.error("--zeros needs --poles")
    if required and args.poles is None and not args.orders:
        parser.error("give --poles N --zeros M (or --orders auto)")


def register(sub) -> None:
    """Add the ``identify``, ``fit`` and ``replay`` subcommands."""
    p = sub.add_parser("identify", help="FRF points and a fitted model from a bag",
                       description="FRF table, MODEL.yaml, Bode plot and report from a recorded sweep (RIG.md §10).")
    p.add_argument("bag", help="bag directory (metadata.yaml + <name>_0.mcap) or .mcap file")
    p.add_argument("--input", required=True, help="TOPIC[.FIELD], e.g. /rig/disturbance_command.roll_moment_nm")
    p.add_argument("--output", required=True, help="TOPIC[.FIELD], e.g. /sensors/lvdt.roll_angle_rad")
    p.add_argument("--reference", help="TOPIC.FIELD of the excitation (default: from the step markers' channel)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--units", choices=("auto", "research", "si"), default="auto",
                   help="auto (default): research units (model_units) for the research's quantities, SI otherwise")
    p.add_argument("--skip-bad-steps", action="store_true", help="list steps that give no point instead of failing")
    p.add_argument("--no-fit", action="store_true", help="only the FRF table and plot")
    _add_fit_options(p, auto_default=True)
    p.set_defaults(func=lambda a: (_check_orders(a, p, required=False), cmd_identify(a))[1])

    p2 = sub.add_parser("fit", help="fit a transfer function to an FRF table (CSV)",
                        description="Fit a continuous-time transfer function to FRF points (RIG.md §10).")
    p2.add_argument("csv", help="freq_hz,magnitude_db,phase_deg (or freq_hz,magnitude,phase_deg) table")
    p2.add_argument("--magnitude", choices=("db", "abs"), help="override the header's magnitude kind")
    p2.add_argument("--out", help="also write MODEL.yaml, bode.png and report.md here")
    p2.add_argument("--input-unit", default="", help="unit names written into MODEL.yaml (--out)")
    p2.add_argument("--output-unit", default="")
    _add_fit_options(p2, auto_default=False)
    p2.set_defaults(func=lambda a: (_check_orders(a, p2, required=True), cmd_fit(a))[1])

    p3 = sub.add_parser("replay", help="republish a bag's topics with their recorded timing",
                        description="Publish a bag's messages on ROS (raw CDR) with their recorded timing.")
    p3.add_argument("bag")
    p3.add_argument("--rate", type=float, default=1.0, help="time scale (2 = twice as fast; default 1)")
    p3.add_argument("--topics", nargs="+", help="only these topics")
    p3.add_argument("--wait-for-subscribers", type=float, default=0.0, metavar="S",
                    help="wait up to S seconds until every publisher has a subscriber before starting")
    p3.add_argument("--json", action="store_true")
    p3.add_argument("--clock", type=float, nargs="?", const=100.0, default=0.0, metavar="HZ",
                    help="also publish /clock from the bag's log times (default 100 Hz of bag time), so "
                         "nodes with use_sim_time run in the recorded experiment's time")
    from ahis_common.cli import add_namespace_argument
    add_namespace_argument(p3)
    p3.set_defaults(func=cmd_replay)
