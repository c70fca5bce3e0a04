"""``ahis simulate``: time-domain simulation studies with peak-value tables.

    ahis simulate step --out results/          # step in roll force, active HIS with the physical LQR
    ahis simulate default --compare            # the three scenarios of the source's peak table
    ahis simulate road --seed 3 --compare      # ISO 8608 road, conventional vs passive vs active
"""
from __future__ import annotations

import sys
from pathlib import Path

SCENARIO_CHOICES = ("step", "sine-1hz", "sine-resonant", "road", "single-lane-change", "double-lane-change",
                    "default", "all")


def register(sub) -> None:
    p = sub.add_parser("simulate", help="time-domain simulation studies with peak-value tables",
                       description="Simulate a scenario (RIG.md §10) on the physical model and write plots and "
                                   "peak-value tables (RIG.md §5 quantities vs §6 limits). 'default' runs step, "
                                   "sine-1hz and sine-resonant; 'all' runs every scenario. Exit status 1 when a "
                                   "peak exceeds a rig limit, 2 on bad input.")
    p.add_argument("scenario", choices=SCENARIO_CHOICES, metavar="SCENARIO",
                   help="one of: " + ", ".join(SCENARIO_CHOICES))
    p.add_argument("--plant", choices=("physical", "identified"), default="physical",
                   help="plant model [physical]")
    p.add_argument("--controller", default="physical_lqr", metavar="passive|physical_lqr|moderate|aggressive|FILE",
                   help="controller of the active HIS [physical_lqr]; 'passive' = actuator locked")
    p.add_argument("--params", type=Path, default=None, metavar="FILE",
                   help="rig parameter YAML (layout of ahis_plant_sim config/rig_parameters.yaml) [defaults]")
    p.add_argument("--out", type=Path, default=Path("simulation_results"), metavar="DIR",
                   help="output folder for PNG plots and Markdown/CSV tables [simulation_results]")
    p.add_argument("--compare", action="store_true",
                   help="also overlay conventional / passive HIS / active HIS with peak and RMS roll")
    p.add_argument("--seed", type=int, default=0, help="seed of the random road profile [0]")
    p.add_argument("--lateral-acceleration", type=float, default=None, metavar="M_S2",
                   help="a_l of the step and the sines [m/s², default 0.3 g]")
    p.add_argument("--rise-time", type=float, default=0.0, metavar="S",
                   help="rise time of the step (raised cosine) [0 = ideal step]")
    p.set_defaults(func=cmd_simulate)


def cmd_simulate(args) -> int:
    from ahis_common.errors import UsageError
    from ahis_common.paramfile import ParameterFileError
    from ahis_plant_sim.core.parameters import RigParameters, load_rig_parameters

    from ahis_studies.core import peaks, scenarios, study

    if args.controller not in study.CONTROLLER_PRESETS and not Path(args.controller).is_file():
        raise UsageError(f"--controller {args.controller!r}: neither a preset "
                         f"({', '.join(study.CONTROLLER_PRESETS)}) nor a compensator file")
    try:
        params = load_rig_parameters(args.params) if args.params else RigParameters()
    except ParameterFileError as exc:
        print(f"ahis simulate: {exc}", file=sys.stderr)
        return 2
    overrides = {"step_rise_time": args.rise_time}
    if args.lateral_acceleration is not None:
        overrides["lateral_acceleration"] = args.lateral_acceleration
    settings = scenarios.ScenarioSettings(**overrides)
    names = {"default": scenarios.DEFAULT_SCENARIOS, "all": scenarios.SCENARIOS}.get(args.scenario, (args.scenario,))
    exceeded_any = False
    outputs = []
    for name in names:
        try:
            out = study.run_study(name, params, controller=args.controller, plant=args.plant,
                                  compare=args.compare, seed=args.seed, settings=settings, out_dir=args.out)
        except study.StudyConfigError as exc:
            raise UsageError(str(exc)) from None
        except ParameterFileError as exc:
            print(f"ahis simulate: {exc}", file=sys.stderr)
            return 2
        outputs.append(out)
        print(peaks.peak_table_markdown(out.peak_rows, f"{name} — {out.main.system}"))
        if out.comparison:
            print(peaks.comparison_markdown([peaks.roll_summary(r) for r in out.comparison]))
        bad = peaks.exceeded(out.peak_rows)
        if bad:
            exceeded_any = True
            print(f"LIMIT EXCEEDED in {name}: {', '.join(bad)}")
    if any(o.scenario.name in study.RESEARCH_PEAKS for o in outputs):
        text = "## Peaks vs the source's reported peaks\n\n" + study.research_comparison_markdown(outputs, settings)
        (args.out / "research_comparison.md").write_text(text)
        print(text)
    print(f"wrote {args.out}/")
    return 1 if exceeded_any else 0
