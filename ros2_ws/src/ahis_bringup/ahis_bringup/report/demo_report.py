"""The ``ahis demo`` report: plots, report.md / report.html and results.json of a
:class:`ahis_bringup.workflow.DemoOutcome` (rendering only: every number comes from the outcome)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ahis_bringup.report import analysis, plots
from ahis_bringup.report.document import Section, in_folder, referenced_files, write_report
from ahis_bringup.report.plan import fmt_duration, grid_text
from ahis_plant_sim.core.lti import siso_response


class ReportError(RuntimeError):
    """The report could not be completed (the message names what is missing)."""


def write(out: Path, o) -> None:
    """Write the report of the outcome ``o`` (DemoOutcome) into the folder ``out``.

    Raises
    ------
    ReportError
        when the report references a file that is not in ``out``.
    """
    from ahis_plant_sim.core.twin import MOMENT_TO_ROLL
    from ahis_sysid.core.report import tf_text

    plan, res, safety = o.plan, o.results, o.safety
    ident_c, fit_c = o.command.ident, o.command.fit
    ident_d, fit_d = o.disturbance.ident, o.disturbance.fit
    twin_cmd, closed = o.twin_command, o.closed
    preds, f_pred, att = o.closed_loop.predictions, o.closed_loop.f_pred_hz, o.closed_loop.attenuation
    drops = {s: c.plot for s, c in o.drops.items()}

    def rel(p) -> str:
        return in_folder(out, p)

    img = out / "plots"
    img.mkdir(exist_ok=True)
    fm = np.geomspace(min(plan.grid_hz) / 1.5, max(plan.grid_hz) * 1.5, 400)
    plots.command_bode_png(img / "command_roll_bode.png", ident_c.table.freq_hz, ident_c.table.response, fm,
                           siso_response(fit_c.model, fm), siso_response(twin_cmd, fm),
                           fit_label=f"identified: {fit_c.n_poles} poles, {fit_c.n_zeros} zeros ({fit_c.statistics.fit_percent:.1f} % fit)",
                           twin_label="twin (RIG.md §8 chain, emulated plant)" if res["plant"] == "identified"
                           else "twin (RIG.md §8, reference only: plant is physical)",
                           title="Motor-speed command → roll, open loop",
                           std_db=ident_c.table.std_magnitude_db, std_deg=ident_c.table.std_phase_deg)
    measured = {"open loop": (ident_d.table.freq_hz, ident_d.table.response)}
    measured.update({s: (closed[s].table.freq_hz, closed[s].table.response) for s in closed})
    predicted = {"open loop": siso_response(fit_d.model, f_pred)}
    ol_pred = predicted["open loop"]
    for s, p in preds.items():
        # closed loop = identified open loop × predicted sensitivity (ahis_lqg.core.predict)
        predicted[s] = ol_pred / 10 ** (p.attenuation_db / 20) * np.exp(1j * 0)
    plots.closed_loop_png(img / "closed_loop.png", measured, predicted, f_pred,
                          title="Roll moment → roll: open loop and LQG closed loops")
    plots.drop_png(img / "drop_tests.png", drops, title=f"Drop tests: release of {plan.drop_hold_moment_nm:g} N·m")

    cf = res["command_fit"]
    sec = []
    s = Section("Summary")
    s.text(f"Plant: **{res['plant']}** ({'identified twin, RIG.md §8' if res['plant'] == 'identified' else 'first-principles model, RIG.md §3–5'}), "
           f"lockstep clock. {grid_text(plan)} "
           f"({'one multisine' if plan.multisine else 'stepped sines'}; settle ≥ {plan.timing.settle_time_s:g} s and "
           f"{plan.timing.settle_cycles} periods, {plan.timing.periods} periods recorded per step). "
           f"Whole demo {fmt_duration(res['wall_s'])} wall time; lockstep ran at {res['lockstep_speed']:.2f}× real time.")
    s.table(["setting", "measured peak attenuation [dB]", "predicted peak attenuation [dB]",
             "predicted on the grid points [dB]", "measured at the resonance [dB]", "predicted at the resonance [dB]",
             "research (real rig) [dB]"],
            [[a.setting, f"{a.measured_peak_db:.1f}", f"{a.predicted_peak_db:.1f}", f"{a.predicted_peak_grid_db:.1f}",
              f"{a.measured_at_res_db:.1f} (at {a.f_res_hz:.2f} Hz)", f"{a.predicted_at_res_db:.1f}", f"≈ {a.research_db:g}"]
             for a in att])
    s.text("Peak attenuation = open-loop peak − closed-loop peak of |roll/roll moment| (what the research reports); "
           "measured on the grid points, predicted from the identified open-loop models and the compensator "
           "(discrete loop at 1 ms, as in lockstep).")
    ref = {k: v["eq_8_2_design_on_twin_peak_attenuation_db"] for k, v in res["designs"].items()}
    s.text("Why more than the research: the same weights designed on the research's chapter-8 controller model "
           "(eq 8.2, whose zero differs from the plant's) predict "
           + ", ".join(f"{v:.1f} dB ({k})" for k, v in ref.items())
           + " on this emulated plant — the research's ≈ 4 / 8 dB. Designed on a model identified from the plant "
           "itself, the same weights act on the right dynamics. (The emulated rig is the §8 twin; the real rig "
           "adds what the twin leaves out.)")
    sec.append(s)

    s = Section("1. Motor-speed command → roll (open loop)")
    s.text(f"Sweep of the motor-speed command ({plan.command_amplitude_rad_s:g} rad/s amplitude, added by the sweep "
           f"manager with the compensator passive), identified in research units (command unit → mrad) "
           f"with {fit_c.n_poles} poles and {fit_c.n_zeros} zeros"
           + (" (orders chosen by `--orders auto`: `identification/command_roll/orders.md`)" if cf.get("orders") == "auto" else "")
           + ":")
    s.text(f"`G(s) = {tf_text(fit_c)}` (s in rad/s), fit {cf['fit_percent']:.2f} %, stable {cf['stable']}.")
    s.text(f"Twin (the emulated plant's chain u̇→u→y, RIG.md §8): `G(s) = {tf_text(twin_cmd)}`. "
           f"Largest difference between the identified model and the twin over the {cf['points']} measured "
           f"points ({cf['band_hz'][0]:.3g}–{cf['band_hz'][1]:.3g} Hz): **{cf['max_abs_error_vs_twin_db']:.2f} dB**.")
    s.image(rel(img / "command_roll_bode.png"), "Command → roll: measured points, identified model, twin")
    s.files([rel(out / "identification/command_roll/frf.csv"), rel(out / "identification/command_roll/MODEL.yaml"),
             rel(out / "identification/command_roll/bode.png")])
    sec.append(s)

    s = Section("2. LQG compensators")
    s.text("Designed from the identified model (realised in the eq 8.2 form so the chapter-8 weights apply as on the rig; "
           "`compensators/design_model.yaml`) with `ahis design lqg` (ahis_lqg): continuous LQR Q = diag(1, 1, 1, q44), "
           "R = 1, q44 = 1e5 (moderate) / 1e7 (aggressive); current-estimate Kalman filter with the sensor-noise Rn.")
    s.table(["setting", "K", "gain margin [dB]", "phase margin [deg]", "file"],
            [[k, " ".join(f"{v:.4g}" for v in v_["K"]), f"{v_['gain_margin_db']:.1f}", f"{v_['phase_margin_deg']:.0f}",
              f"`{v_['file']}`"] for k, v_ in res["designs"].items()])
    s.files([rel(out / "compensators/design_model.yaml")] + [v_["file"] for v_ in res["designs"].values()])
    sec.append(s)

    s = Section("3–4. Closed loop: predicted vs measured")
    s.text(f"Roll-moment sweeps ({plan.disturbance_amplitude_nm:g} N·m) open loop (compensator passive) and closed loop "
           f"(controller_mode lqg with each compensator file). Open-loop disturbance model identified with {fit_d.n_poles} poles, {fit_d.n_zeros} zeros: "
           f"`{tf_text(fit_d)}` (kN·m → mrad), fit {fit_d.statistics.fit_percent:.2f} %; twin: "
           f"`{tf_text(MOMENT_TO_ROLL)}`.")
    s.image(rel(img / "closed_loop.png"), "Roll moment → roll: measured (markers) vs predicted (lines); attenuation below")
    rows = []
    fo = ident_d.table.freq_hz
    for i, f in enumerate(fo):
        row = [f"{f:g}", f"{analysis.db(ident_d.table.response[i]):.2f}"]
        for st in closed:
            fc, gc = closed[st].table.freq_hz, closed[st].table.response
            j = int(np.argmin(abs(fc - f)))
            pa = float(np.interp(f, f_pred, preds[st].attenuation_db))
            row += [f"{analysis.db(gc[j]):.2f}" if abs(fc[j] - f) < 0.02 * f else "–",
                    f"{analysis.db(ident_d.table.response[i]) - analysis.db(gc[j]):.2f}" if abs(fc[j] - f) < 0.02 * f else "–",
                    f"{pa:.2f}"]
        rows.append(row)
    hdr = ["f [Hz]", "open loop [dB re mrad/kN·m]"]
    for st in closed:
        hdr += [f"{st} [dB]", f"{st} att. measured [dB]", f"{st} att. predicted [dB]"]
    s.table(hdr, rows)
    s.files([rel(out / "identification" / n / "frf.csv") for n in
             ["disturbance_roll_open"] + [f"disturbance_roll_{st}" for st in closed]]
            + [rel(out / "identification/disturbance_roll_open/MODEL.yaml")])
    sec.append(s)

    s = Section("5. Drop tests")
    s.text(f"Hold {plan.drop_hold_moment_nm:g} N·m for {plan.drop_hold_s:g} s, release, record {plan.drop_record_s:g} s. "
           "Predicted: the identified models (closed with each compensator as it runs, 1 ms) driven by the roll "
           "moment actually applied (the recorded DisturbanceCommand, ramp and hold included), starting from the "
           "roll measured before the hold — in passive mode the actuator stays where the previous stage left it, "
           "which offsets the open-loop roll.")
    s.image(rel(img / "drop_tests.png"), "Drop tests: measured roll vs predicted response; differential pressure")
    s.table(["run", "roll before the hold [mrad]", "roll before release [mrad] (predicted)",
             "peak |roll| after release, from the pre-hold roll [mrad] (predicted)",
             "rms measured − predicted after release [mrad]", "peak |Δp| [bar]"],
            [[k, f"{v_['roll_before_hold_mrad']:.2f}",
              f"{v_['roll_before_release_mrad']:.2f} ({v_['predicted_before_release_mrad']:.2f})",
              f"{v_['peak_abs_roll_after_release_mrad']:.2f} ({v_['predicted_peak_abs_roll_after_release_mrad']:.2f})",
              f"{v_['rms_error_after_release_mrad']:.2f}", f"{v_['peak_abs_dp_bar']:.2f}"]
             for k, v_ in res["drops"].items()])
    sec.append(s)

    s = Section("Safety")
    if safety is None:
        s.text("No /safety/status message was received (the safety monitor did not report).")
    else:
        s.text(f"Safety monitor: {'**TRIPPED**: ' + safety.trip_reason if safety.tripped else 'not tripped'} "
               f"(level {['OK', 'WARN', 'TRIP'][min(2, int(safety.level))]} at the end).")
        s.table(["quantity", "peak", "warning", "limit", "unit", "peak / limit"],
                [[n, f"{p:.4g}", f"{w:.4g}", f"{lim:.4g}", u, f"{100 * p / lim:.1f} %" if lim else "–"]
                 for n, p, w, lim, u in zip(safety.names, safety.peaks, safety.warn_levels, safety.limits, safety.units)])
    sec.append(s)

    s = Section("Files")
    s.text("Bags (rosbag2 MCAP) of every run, node logs in `logs/`, all numbers in `results.json`.")
    s.files([v_["bag"] for v_ in res["runs"].values()] + ["results.json"])
    sec.append(s)

    (out / "results.json").write_text(json.dumps(res, indent=1, default=float))
    write_report(out, "Active-HIS rig: identification, LQG design and closed-loop validation (ahis demo)", sec)
    missing = [p for p in referenced_files(sec) if not (out / p).exists()]
    if missing:
        raise ReportError(f"report references missing files: {missing}")
