"""A study: one scenario on one plant with one controller (and optionally the comparison), written to files."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ahis_plant_sim.core.parameters import RigParameters

from ahis_studies.core import peaks, plots, runner, systems
from ahis_studies.core.results import SimulationResult
from ahis_studies.core.scenarios import TICK_SECONDS, Scenario, ScenarioSettings, build_scenario

CONTROLLER_PRESETS = ("passive", "physical_lqr", "moderate", "aggressive")
LQG_PRESETS = ("moderate", "aggressive")


class StudyConfigError(ValueError):
    """An impossible combination of plant, controller and scenario."""


@dataclass
class StudyOutput:
    scenario: Scenario
    main: SimulationResult
    peak_rows: list[peaks.PeakRow]
    comparison: list[SimulationResult] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    resonance_rad_s: float = float("nan")


class LqgTickCompensator:
    """The compensator core exactly as the compensator node builds and runs it, SI at its boundary.

    ``ahis_lqg.core.compensator.lqg_law_for`` + ``build`` with the node's own configuration file
    (``ahis_lqg/config/compensator.yaml``: q33, noise, bumpless fade, command clamp), set to LQG
    and armed before tick 0; each tick is ``Compensator.tick_si``. So a study has the node's clamp
    at the controller limit (below the rig limit the runner saturates at), its fade-in on arming,
    and its estimator stepping with the command it applied. Not run here: the node's transport
    (stale-measurement watchdog, missed readings) and its safety-trip input.
    """

    def __init__(self, preset_or_file: str, node_config: dict | None = None):
        """``preset_or_file``: a preset (``moderate``, ``aggressive``) or a compensator file written
        by ``ahis design lqg``; ``node_config``: the node's parameters (default: its installed file)."""
        from ahis_lqg.core import compensator as core
        cfg = core.installed_config() if node_config is None else node_config
        try:
            law, info = core.lqg_law_for(preset_or_file, TICK_SECONDS, cfg["q33"], cfg["noise"])
        except ValueError as exc:   # unknown preset, a bad file, another tick or units
            raise StudyConfigError(str(exc)) from None
        self.core = core.build(cfg, TICK_SECONDS, law, info)
        self.core.set_mode("lqg")
        self.core.arm(True)

    def step(self, roll_angle: float) -> float:
        """Motor-speed command [rad/s] for the roll angle [rad] of this tick.

        Parameters
        ----------
        roll_angle : float
            Measured roll angle φ_s [rad].

        Returns
        -------
        float
            The compensator's (clamped) motor-speed command [rad/s] (``Compensator.tick_si``).
        """
        return self.core.tick_si(roll_angle).motor_speed_rad_s

    def notes(self) -> list[str]:
        """Notes for the run's result: how many ticks the compensator clamped its command.

        Returns
        -------
        list of str
            One line if the command was clamped on any tick, else empty.
        """
        n = self.core.saturation_count
        return [f"command clamped at the compensator's limit ±{self.core.max_motor_speed_rad_s:.4g} rad/s "
                f"on {n} ticks"] if n else []


def _is_file(kind: str) -> bool:
    return kind not in CONTROLLER_PRESETS and kind not in ("conventional",)


class _LockedActuator:
    """Zero motor-speed command: the passive HIS (actuator held) on a plant with an actuator chain."""

    def step(self, roll_angle: float) -> float:
        return 0.0


def run_system(kind: str, p: RigParameters, scenario: Scenario, plant: str = "physical") -> SimulationResult:
    """``kind``: 'conventional', 'passive', 'physical_lqr', 'moderate', 'aggressive'.

    Parameters
    ----------
    kind : str
        Controller: one of the names above, or a compensator file (any other value) run like an
        LQG preset.
    p : RigParameters
        The rig's parameters (SI).
    scenario : Scenario
        The inputs of the run.
    plant : str
        ``identified`` for the RIG.md §8 twin (passive, LQG presets and files only); any other
        value runs the physical model.

    Returns
    -------
    SimulationResult
        The run.

    Raises
    ------
    StudyConfigError
        For ``conventional`` or ``physical_lqr`` on the identified twin, or a compensator that cannot
        be built (unknown preset, bad file).
    """
    if plant == "identified":
        if kind == "passive":
            return runner.simulate_closed(systems.identified_twin(p, "passive HIS (twin)"), scenario,
                                          _LockedActuator())
        if kind in LQG_PRESETS or _is_file(kind):
            label = kind if kind in LQG_PRESETS else Path(kind).name
            return runner.simulate_closed(systems.identified_twin(p, f"active HIS ({label}, twin)"), scenario,
                                          LqgTickCompensator(kind))
        raise StudyConfigError(f"controller {kind!r} cannot run on the identified twin: it has no "
                               "conventional suspension, and physical_lqr commands actuator displacement on "
                               "the physical model (use passive, moderate or aggressive)")
    if kind == "conventional":
        return runner.simulate_open(systems.conventional(p), scenario)
    if kind == "passive":
        return runner.simulate_open(systems.passive_his(p), scenario)
    if kind == "physical_lqr":
        return runner.simulate_open(systems.active_his_physical_lqr(p), scenario)
    if kind in LQG_PRESETS or _is_file(kind):
        label = kind if kind in LQG_PRESETS else Path(kind).name
        return runner.simulate_closed(systems.active_his_with_actuator_chain(p, f"active HIS ({label})"),
                                      scenario, LqgTickCompensator(kind))
    raise StudyConfigError(f"unknown controller {kind!r}; use one of {', '.join(CONTROLLER_PRESETS)}")


def run_study(scenario_name: str, p: RigParameters, controller: str = "physical_lqr", plant: str = "physical",
              compare: bool = False, seed: int = 0, settings: ScenarioSettings | None = None,
              out_dir: Path | None = None) -> StudyOutput:
    """Run one scenario on one plant and controller (``ahis simulate``).

    Parameters
    ----------
    scenario_name : str
        One of ahis_studies.core.scenarios.SCENARIOS (e.g. ``road``, ``single-lane-change``).
    p : RigParameters
        The rig's parameters (SI).
    controller : str
        The controller of the active system (see :func:`run_system`: a preset name or a compensator file).
    plant : str
        ``physical`` (RIG.md §3–5) or ``identified`` (the §8 twin; no road input).
    compare : bool
        Also run the conventional and passive-HIS half cars on the same input (and physical_lqr when
        ``controller`` is ``passive``).
    seed : int
        Random seed of the scenario's input (road profile).
    settings : ScenarioSettings, optional
        Scenario settings; None = the defaults.
    out_dir : pathlib.Path, optional
        When given, the plots, tables and CSV are written there (:func:`write_outputs`).

    Returns
    -------
    StudyOutput
        The runs, their peak tables and the files written.

    Raises
    ------
    StudyConfigError
        for an unknown plant, or a road / comparison study on the identified twin.
    """
    if plant not in ("physical", "identified"):
        raise StudyConfigError(f"unknown plant {plant!r}; use physical or identified")
    if plant == "identified" and (scenario_name == "road" or compare):
        raise StudyConfigError("the identified twin has no road input and no conventional/passive physical "
                               "counterpart: road and --compare need --plant physical")
    resonance = systems.passive_roll_resonance(p)
    sc = build_scenario(scenario_name, body_mass=p.m_s, cg_height=p.h, half_track=p.b,
                        resonance_rad_s=resonance, settings=settings, seed=seed)
    main = run_system(controller, p, sc, plant)
    out = StudyOutput(sc, main, peaks.peak_table(main), resonance_rad_s=resonance)
    if compare:
        active = main if controller not in ("passive",) else run_system("physical_lqr", p, sc)
        others = [run_system("conventional", p, sc), main if controller == "passive" else run_system("passive", p, sc)]
        out.comparison = [*others, active]
    if out_dir is not None:
        write_outputs(out, Path(out_dir), p, settings or ScenarioSettings(), seed, controller)
    return out


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in text).strip("_").replace("__", "_")


def write_outputs(out: StudyOutput, out_dir: Path, p: RigParameters, settings: ScenarioSettings, seed: int,
                  controller: str) -> None:
    """Write a study's plots, Markdown report and CSV into ``out_dir``; the paths are appended to
    ``out.files``.

    Parameters
    ----------
    out : StudyOutput
        The study's runs and peak table; its ``files`` list is extended.
    out_dir : pathlib.Path
        Output folder (created if missing).
    p : RigParameters
        The rig's parameters, quoted in the report (m_s, h, b).
    settings : ScenarioSettings
        The scenario settings (not used in the files written).
    seed : int
        The scenario's seed, quoted in the report.
    controller : str
        The controller name (not used in the files written).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = f"{out.scenario.name}_{_slug(out.main.system)}"
    title = f"{out.scenario.name} — {out.main.system}"
    out.files.append(plots.plot_run(out.main, out_dir / f"{stem}.png"))
    md = [f"## {title}", "", f"Scenario: {out.scenario.description}.", "",
          f"Plant: {'identified twin (RIG.md §8)' if 'twin' in out.main.system else 'physical model (RIG.md §3–5)'}, parameters m_s = {p.m_s} kg, h = {p.h} m, b = {p.b} m; "
          f"passive roll resonance from the model: {out.resonance_rad_s:.2f} rad/s "
          f"(source: 17.5 rad/s). Seed {seed}. Tick 1 ms, exact ZOH.", ""]
    md += [f"Note: {n}." for n in out.main.notes]
    md += ["", peaks.peak_table_markdown(out.peak_rows, "Peak values vs rig limits (RIG.md §5, §6)")]
    md += [f"Peak roll angle: {1e3 * np.max(np.abs(out.main.roll_angle)):.3f} mrad."]
    (out_dir / f"{stem}_peaks.md").write_text("\n".join(md) + "\n")
    (out_dir / f"{stem}_peaks.csv").write_text(
        peaks.peak_table_csv(out.peak_rows, {"scenario": out.scenario.name, "system": out.main.system}))
    out.files += [out_dir / f"{stem}_peaks.md", out_dir / f"{stem}_peaks.csv"]
    if out.comparison:
        summaries = [peaks.roll_summary(r) for r in out.comparison]
        out.files.append(plots.plot_comparison(out.comparison, out_dir / f"{out.scenario.name}_compare.png"))
        (out_dir / f"{out.scenario.name}_compare.md").write_text(
            f"## {out.scenario.name}: comparison\n\nScenario: {out.scenario.description}.\n\n"
            + peaks.comparison_markdown(summaries))
        (out_dir / f"{out.scenario.name}_compare.csv").write_text(peaks.comparison_csv(summaries, out.scenario.name))
        out.files += [out_dir / f"{out.scenario.name}_compare.md", out_dir / f"{out.scenario.name}_compare.csv"]


RESEARCH_PEAKS = {
    # scenario: (actuator displacement [m], differential pressure [Pa], motor speed [rpm]) — source, chapter 5
    "step": (28e-3, 21e5, 340.0),
    "sine-1hz": (25e-3, 22e5, 300.0),
    "sine-resonant": (34e-3, 26e5, 400.0),
}
"""Peak values the source reports for its three default scenarios (amplitudes not given there)."""


def research_comparison_markdown(outputs: list[StudyOutput], settings: ScenarioSettings) -> str:
    """Our peaks next to the source's, and the lateral acceleration that would match each of them.

    The model is linear, so displacement, pressure and speed peaks scale with a_l (power with a_l²);
    a_match = a_l·(source peak / our peak). The last column is 60·Δx_a/lead, the actuator
    displacement expressed in motor revolutions ×60: the source's "motor speed" figures equal it
    (28/25/34 mm → 336/300/408), which suggests they divided the displacement, not the speed,
    by the lead.

    Parameters
    ----------
    outputs : list of StudyOutput
        Studies; those whose scenario has no entry in RESEARCH_PEAKS are skipped.
    settings : ScenarioSettings
        Settings of the runs; its ``lateral_acceleration`` [m/s²] is the a_l of the scaling.

    Returns
    -------
    str
        The Markdown paragraph and table, ending in a newline.
    """
    from ahis_common.limits import BALL_SCREW_LEAD_M, RPM_TO_RAD_S
    a = settings.lateral_acceleration
    g = 9.80665
    lines = [f"Lateral-acceleration amplitude of our runs: {a:.3g} m/s² ({a / g:.2f} g). Peaks of displacement, "
             "pressure and speed scale linearly with it (power with its square); 'a_l match' is the amplitude "
             "at which our peak would equal the source's.", "",
             "| scenario | system | actuator disp. ours / source [mm] | a_l match [g] | Δp ours / source [bar] | "
             "a_l match [g] | motor speed ours / source [rpm] | a_l match [g] | ours 60·Δx_a/lead |",
             "|---|---|---|---:|---|---:|---|---:|---:|"]
    for out in outputs:
        ref = RESEARCH_PEAKS.get(out.scenario.name)
        if ref is None:
            continue
        by = {r.name: r.peak for r in out.peak_rows}
        disp, dp, rpm = by["actuator_displacement"], by["differential_pressure"], by["motor_speed"] / RPM_TO_RAD_S
        match = lambda ours, src: f"{a * src / ours / g:.3g}" if ours > 0 else "—"  # noqa: E731
        lines.append(f"| {out.scenario.name} | {out.main.system} | {1e3 * disp:.1f} / {1e3 * ref[0]:.0f} | "
                     f"{match(disp, ref[0])} | {1e-5 * dp:.1f} / {1e-5 * ref[1]:.0f} | {match(dp, ref[1])} | "
                     f"{rpm:.0f} / {ref[2]:.0f} | {match(rpm, ref[2])} | {60 * disp / BALL_SCREW_LEAD_M:.0f} |")
    return "\n".join(lines) + "\n"
