"""The stages of ``ahis demo`` over recorded bags, with typed results (pure: no rclpy).

The demo's runner (``ahis_bringup.cli.demo``) runs the experiments on the graph and hands their
bags to these stages; each works on a bag or on the results of the stages before it, so it runs
as well on bags recorded earlier:

1. :func:`identify` — FRF table and fitted transfer function of one channel of a sweep bag;
2. :func:`design` — an LQG compensator on the identified model (ahis_lqg.core.from_model);
3. :func:`drop_record` + :func:`compare_drop` — a drop test's release against the response the
   identified models predict for the moment actually applied;
4. :func:`closed_loop` — measured vs predicted attenuation of the roll resonance.

Units: research units (ahis_common.model_units: command_unit, kN·m → mrad); frequencies in Hz in
tables (as measured), rad/s inside the models.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ahis_bringup.report import analysis
from ahis_bringup.report.plan import RESEARCH_ATTENUATION_DB, DemoPlan
from ahis_plant_sim.core.lti import TransferFunction

LVDT = "/sensors/lvdt.roll_angle_rad"
MOTOR = "/rig/motor_speed_command.motor_speed_rad_s"
DIST = "/rig/disturbance_command.roll_moment_nm"
TS = 1e-3
"""The loop's sample time [s] (RIG.md §1), the compensators' and the predictions'."""


class DemoError(RuntimeError):
    """A stage of the demo failed (the message says which and why)."""


# ------------------------------------------------------------------ 1. identification

@dataclass(frozen=True)
class Identified:
    """One channel of a sweep bag: its FRF (``ident.table``) and, when asked for, the fit."""

    ident: Any            # ahis_sysid.core.identify.BagIdentification
    fit: Any = None       # ahis_sysid.core.tf_fit.FitResult, or None (table only)

    @property
    def table(self):
        return self.ident.table


def identify(bag: str, inp: str, outp: str, folder: Path, poles: int | None, zeros: int, title: str,
             auto: bool = False) -> Identified:
    """FRF table (+ fit) of a bag's channel ``inp`` → ``outp``, written as frf.csv, MODEL.yaml and
    bode.png in ``folder``.

    Parameters
    ----------
    poles, zeros : the fit's orders; ``poles`` None: the table only
    auto : the orders chosen by ``tf_fit.select_order`` (poles 1–4) instead; the candidate table
        goes to ``folder/orders.md``

    Raises
    ------
    DemoError
        when the bag cannot be read or identified, or gives fewer than 3 FRF points.
    """
    from ahis_sysid.bag import BagError
    from ahis_sysid.core.errors import IdentificationError
    from ahis_sysid.core.frf import write_frf_csv
    from ahis_sysid.core.identify import identify_bag
    from ahis_sysid.core.report import bode_png, candidate_table, write_model_yaml
    from ahis_sysid.core.tf_fit import fit_transfer_function, point_weights, select_order

    folder.mkdir(parents=True, exist_ok=True)
    try:
        ident = identify_bag(bag, inp, outp, skip_bad_steps=True)
        if len(ident.table) < 3:
            raise DemoError(f"{bag}: only {len(ident.table)} FRF points "
                            f"({[s.reason for s in ident.steps if s.reason]})")
        write_frf_csv(ident.table, folder / "frf.csv")
        fit = None
        if auto:
            sel = select_order(ident.table, range(1, 5), weights=point_weights(ident.table))
            fit = sel.best
            (folder / "orders.md").write_text("\n".join([f"# Order selection: {title}", ""]
                                                        + candidate_table(sel)) + "\n")
        elif poles is not None:
            fit = fit_transfer_function(ident.table, poles, zeros, weights=point_weights(ident.table))
        if fit is not None:
            write_model_yaml(folder / "MODEL.yaml", fit, input_unit=ident.input_unit, output_unit=ident.output_unit,
                             source=bag, channel=f"{inp} -> {outp}")
        bode_png(folder / "bode.png", ident.table, fit, input_unit=ident.input_unit,
                 output_unit=ident.output_unit, title=title)
    except (IdentificationError, BagError) as exc:
        raise DemoError(f"identification of {bag} failed: {exc}") from None
    return Identified(ident, fit)


# ------------------------------------------------------------------ 2. design

def design(model_yaml: Path, preset: str, out_path: Path):
    """The LQG compensator of a chapter-8 preset on ``model_yaml``, written to ``out_path``;
    its ``ahis_lqg.core.from_model.DesignOutcome``."""
    from ahis_lqg.core import compfile
    from ahis_lqg.core.from_model import DesignRequest, design_from_model
    outcome = design_from_model(DesignRequest(model=model_yaml, preset=preset, ts=TS))
    compfile.write(outcome.design, out_path)   # clamp: ahis_common.limits.MAX_CONTROLLER_MOTOR_SPEED_RAD_S
    return outcome


# ------------------------------------------------------------------ 3. drop tests

@dataclass(frozen=True)
class DropRecord:
    """A drop-test bag from its first recorded tick to the end of its window, per tick.

    Attributes
    ----------
    t : time from the release [s]
    roll_mrad : roll (LVDT) [mrad]
    dp_bar : differential pressure [bar]
    moment_knm : the applied roll moment (held command, aligned with the roll samples) [kN·m]
    hold_nm : the hold moment [N·m]
    baseline_mrad : the roll before the hold started (in passive mode the actuator stays where the
        previous stage left it, which offsets the roll)
    pre_hold_samples : samples before the hold started
    """

    t: np.ndarray
    roll_mrad: np.ndarray
    dp_bar: np.ndarray
    moment_knm: np.ndarray
    hold_nm: float
    baseline_mrad: float
    pre_hold_samples: int


def drop_record(bag: str) -> DropRecord:
    """The :class:`DropRecord` of a drop-test bag; DemoError when it has no step marker."""
    from ahis_sysid.bag import STEP_MARKER_TOPIC, BagReader
    fields = {"/sensors/lvdt": ["sequence", "roll_angle_rad"],
              "/sensors/pressure": ["sequence", "differential_pa"],
              "/rig/disturbance_command": ["sequence", "roll_moment_nm"]}
    with BagReader(bag, [*fields, STEP_MARKER_TOPIC]) as reader:
        markers = reader.step_markers()
        lv, pr, dc = (reader.series(t, f) for t, f in fields.items())
    if not markers:
        raise DemoError(f"{bag}: no step marker (the window of the drop test is unknown)")
    mk = markers[-1]
    k0, n = mk.first_sequence, mk.sample_count
    seq = lv.fields["sequence"]
    sel = seq < k0 + n
    seq = seq[sel].astype(np.int64)
    t = (seq - k0) * TS
    roll = lv.fields["roll_angle_rad"][sel] * 1e3
    dp = np.interp(seq, pr.fields["sequence"].astype(float), pr.fields["differential_pa"] * 1e-5)
    cmd_seq, cmd_nm = dc.fields["sequence"].astype(np.int64), dc.fields["roll_moment_nm"]
    order = np.argsort(cmd_seq, kind="stable")
    cmd_seq, cmd_nm = cmd_seq[order], cmd_nm[order]
    idx = np.clip(np.searchsorted(cmd_seq, seq, side="right") - 1, 0, max(0, cmd_seq.size - 1))
    moment = np.where(seq >= cmd_seq[0], cmd_nm[idx], 0.0) if cmd_seq.size else np.zeros(seq.size)
    before = seq < k0
    hold = float(np.max(np.abs(moment[before]))) if np.any(before) else float("nan")
    quiet = np.cumsum(np.abs(moment) > 1e-3 * max(hold, 1e-9)) == 0     # before the hold starts
    baseline = float(np.mean(roll[quiet])) if np.any(quiet) else 0.0
    return DropRecord(t, roll, dp, moment * 1e-3, hold, baseline, int(np.count_nonzero(quiet)))


@dataclass(frozen=True)
class DropComparison:
    """A drop test against its prediction: what the plot shows and the summary numbers.

    ``plot``: t, roll_mrad, t_pred, roll_pred_mrad, dp_bar from ``hold_s + 0.5`` s before the
    release, rolls from the pre-hold roll (so runs share one axis); ``summary``: results.json's
    numbers [mrad, bar, N·m]."""

    plot: dict[str, np.ndarray]
    summary: dict[str, float]


def compare_drop(rec: DropRecord, predicted_mrad: np.ndarray, hold_s: float) -> DropComparison:
    """Compare a drop test with the roll predicted for it (same samples as ``rec``, from its baseline)."""
    t, roll, dp, yp, b = rec.t, rec.roll_mrad, rec.dp_bar, predicted_mrad, rec.baseline_mrad
    show = t >= -(hold_s + 0.5)
    after, last = t >= 0, (t < 0) & (t > -0.3)

    def over(f, x, sel) -> float:
        return float(f(x[sel])) if np.any(sel) else float("nan")
    peak_from_b = lambda x: np.max(np.abs(x - b))   # noqa: E731
    return DropComparison(
        {"t": t[show], "roll_mrad": roll[show] - b, "t_pred": t[show], "roll_pred_mrad": yp[show] - b,
         "dp_bar": dp[show]},
        {"hold_moment_nm": rec.hold_nm, "roll_before_hold_mrad": b,
         "roll_before_release_mrad": over(np.mean, roll, last),
         "predicted_before_release_mrad": over(np.mean, yp, last),
         "peak_abs_roll_after_release_mrad": over(peak_from_b, roll, after),
         "predicted_peak_abs_roll_after_release_mrad": over(peak_from_b, yp, after),
         "rms_error_after_release_mrad": over(lambda x: np.sqrt(np.mean(x ** 2)), roll - yp, after),
         "peak_abs_dp_bar": over(lambda x: np.max(np.abs(x)), dp, show)})


# ------------------------------------------------------------------ 4. closed loop

@dataclass(frozen=True)
class ClosedLoop:
    """Predicted closed loops on a fine grid ``f_pred_hz`` and the attenuation table per setting."""

    f_pred_hz: np.ndarray
    predictions: dict[str, Any]          # setting -> ahis_lqg.core.predict.Prediction on f_pred_hz
    attenuation: list[analysis.Attenuation]


def closed_loop(plan: DemoPlan, plant, designs: dict, open_loop: Identified,
                closed: dict[str, Identified]) -> ClosedLoop:
    """Measured (open- vs closed-loop FRFs) and predicted (``plant`` with each design's compensator,
    discrete at TS) attenuation of the roll resonance, per setting of ``plan``."""
    from ahis_lqg.core.predict import predict
    f_pred = np.geomspace(min(plan.dist_grid_hz) / 1.5, max(plan.dist_grid_hz) * 1.5, 400)
    f_ol = open_loop.table.freq_hz
    preds = {s: predict(plant, designs[s].compensator_ss(), TS, f_pred) for s in plan.settings}
    att = []
    for s in plan.settings:
        m_peak, m_res, f_res = analysis.measured_attenuation(f_ol, open_loop.table.response,
                                                             closed[s].table.freq_hz, closed[s].table.response)
        on_grid = predict(plant, designs[s].compensator_ss(), TS, f_ol)
        i_res = int(np.argmin(abs(f_ol - f_res)))
        att.append(analysis.Attenuation(s, m_peak, preds[s].peak_attenuation_db,
                                        float(on_grid.open_loop_db.max() - on_grid.closed_loop_db.max()), m_res,
                                        float(on_grid.attenuation_db[i_res]), f_res,
                                        RESEARCH_ATTENUATION_DB.get(s, float("nan"))))
    return ClosedLoop(f_pred, preds, att)


# ------------------------------------------------------------------ the whole outcome

@dataclass
class DemoOutcome:
    """Everything the report renders (``ahis_bringup.report.demo_report``).

    ``results`` is results.json as it will be written (numbers, file paths relative to the
    report folder); the other fields are the stage results the plots and tables need."""

    plan: DemoPlan
    results: dict[str, Any]
    command: Identified                      # motor-speed command → roll, open loop, fitted
    twin_command: TransferFunction           # the twin's command → roll (twin.command_to_roll_chain)
    disturbance: Identified                  # roll moment → roll, open loop, fitted
    closed: dict[str, Identified]            # roll moment → roll per compensator setting (tables)
    closed_loop: ClosedLoop
    drops: dict[str, DropComparison] = field(default_factory=dict)
    safety: Any = None                       # the last /safety/status (SafetyStatus) or None
