"""Outputs of an identification: MODEL.yaml, Bode plot (PNG), Markdown report.

MODEL.yaml is what ``bin/ahis design lqg --model`` reads (ARCHITECTURE.md, Units):
``tf: {num: [...], den: [...]}`` highest power first, s in rad/s, and
``input_unit``/``output_unit`` named as in ``ahis_common.model_units.UNIT_TO_SI``.
"""
from __future__ import annotations

import datetime as _dt
from pathlib import Path
from typing import TYPE_CHECKING, Optional, Sequence

import numpy as np
import yaml

from ahis_plant_sim.core.lti import num_den, siso_response
from ahis_sysid.core.frf import FrfTable
from ahis_sysid.core.tf_fit import FitResult, OrderSelection

if TYPE_CHECKING:
    from control import TransferFunction


RESIDUE = 1e-9
"""A coefficient below this fraction of the polynomial's largest is left out of the text: far
below 4 significant digits, it is what a state-space → transfer-function conversion leaves of
an exact zero (the twin's command chain has 9.714e-09 beside 1817 where its integrator is)."""


def _poly_text(coeffs: Sequence[float]) -> str:
    n = len(coeffs) - 1
    cut = RESIDUE * max((abs(c) for c in coeffs), default=0.0)
    terms = []
    for i, c in enumerate(coeffs):
        p = n - i
        if abs(c) <= cut and len(coeffs) > 1:
            continue
        mag = f"{abs(c):.4g}"
        var = "" if p == 0 else ("s" if p == 1 else f"s^{p}")
        if var and mag == "1":
            mag = ""
        body = f"{mag} {var}".strip()
        terms.append(("- " if c < 0 else "+ ") + body)
    text = " ".join(terms) or "0"
    return text[2:] if text.startswith("+ ") else "-" + text[2:]


def tf_text(model: FitResult | TransferFunction) -> str:
    """A transfer function as text, ``(num) / (den)`` in powers of s (rad/s).

    Parameters
    ----------
    model : FitResult or control.TransferFunction
        A fitted model, or a SISO python-control transfer function (e.g. the twin's).

    Returns
    -------
    str
        E.g. ``(2.5) / (s^2 + 0.3 s + 40)``; coefficients to 4 significant digits, zero terms
        (and those below :data:`RESIDUE` of the largest) left out.
    """
    num, den = (model.num, model.den) if isinstance(model, FitResult) else num_den(model)
    return f"({_poly_text(num)}) / ({_poly_text(den)})"


def write_model_yaml(path: str | Path, fit: FitResult, *, input_unit: str, output_unit: str,
                     source: str = "", channel: str = "") -> Path:
    """Write MODEL.yaml (tf highest power first, s in rad/s, units, statistics, provenance).

    Parameters
    ----------
    path : str or pathlib.Path
        The file to write (overwritten).
    fit : FitResult
        The model, its statistics and coefficient standard errors.
    input_unit : str
        Unit of the model's input, as in ``ahis_common.model_units.UNIT_TO_SI`` (e.g. kN·m).
    output_unit : str
        Unit of the model's output (e.g. mrad).
    source : str
        Provenance: the bag or table the model was identified from.
    channel : str
        Provenance: the channels identified.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = Path(path)
    s = fit.statistics
    doc = {
        "tf": {"num": [float(v) for v in fit.num], "den": [float(v) for v in fit.den]},
        "input_unit": input_unit,
        "output_unit": output_unit,
        "statistics": {"fit_percent": s.fit_percent, "mse": s.mse, "fpe": s.fpe, "aic": s.aic,
                       "n_points": s.n_points, "n_parameters": s.n_parameters},
        "uncertainty": {"num_std": [float(v) for v in fit.num_std],
                        "den_std": [0.0] + [float(v) for v in fit.den_std]},
        "stable": fit.stable, "marginally_stable": fit.marginal,
        "provenance": {"tool": "ahis identify / ahis fit (ahis_sysid)", "source": source, "channel": channel,
                       "poles": fit.n_poles, "zeros": fit.n_zeros, "stability_enforced": fit.enforce_stability,
                       "weighted": fit.weighted,
                       "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")},
    }
    path.write_text("# Identified model (RIG.md §10): G(s) = num(s)/den(s), s in rad/s, highest power first.\n"
                    + yaml.safe_dump(doc, sort_keys=False, allow_unicode=True))
    return path


def bode_png(path: str | Path, table: FrfTable, fit: Optional[FitResult], *, input_unit: str = "",
             output_unit: str = "", title: str = "") -> Path:
    """Bode plot: measured points (with ±1σ error bars when known) and the fitted model.

    Parameters
    ----------
    path : str or pathlib.Path
        The PNG file to write.
    table : FrfTable
        The measured points (frequency axis in Hz, magnitude in dB, phase in deg).
    fit : FitResult or None
        The model drawn over 1/1.5 of the lowest to 1.5× the highest measured frequency; None: points only.
    input_unit : str
        Input unit for the magnitude axis label.
    output_unit : str
        Output unit for the magnitude axis label.
    title : str
        Plot title (none when empty).

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    fig, (ax_m, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(7.5, 6.5))
    f = table.freq_hz
    mag = table.magnitude_db
    phase = table.phase_deg
    unit = f" [dB re 1 {output_unit}/{input_unit}]" if input_unit or output_unit else " [dB]"
    ax_m.errorbar(f, mag, yerr=table.std_magnitude_db, fmt="o", ms=4, capsize=2, label="measured (±1σ)"
                  if table.std_magnitude_db is not None else "measured")
    ax_p.errorbar(f, phase, yerr=table.std_phase_deg, fmt="o", ms=4, capsize=2, label="measured")
    if fit is not None:
        fd = np.geomspace(f.min() / 1.5, f.max() * 1.5, 400)
        G = siso_response(fit.model, fd)
        model_phase = np.degrees(np.unwrap(np.angle(G)))
        # both are unwrapped; put the model on the data's branch (they may differ by 360°)
        model_phase += 360.0 * round((phase[0] - np.interp(f[0], fd, model_phase)) / 360.0)
        label = f"fit: {fit.n_poles} poles, {fit.n_zeros} zeros, {fit.statistics.fit_percent:.1f} %"
        ax_m.semilogx(fd, 20 * np.log10(np.abs(G)), "-", label=label)
        ax_p.semilogx(fd, model_phase, "-", label="fit")
    ax_m.set_xscale("log")
    ax_m.set_ylabel("magnitude" + unit)
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel("frequency [Hz]")
    for ax in (ax_m, ax_p):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    if title:
        ax_m.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def candidate_table(selection: OrderSelection) -> list[str]:
    """The candidates of an order selection as Markdown table lines, then the rule and notes.

    Parameters
    ----------
    selection : OrderSelection
        The fitted candidates and the chosen one.

    Returns
    -------
    list of str
        Markdown lines: the table (one row per candidate, the chosen one marked), the rule, the notes.
    """
    from ahis_sysid.core.tf_fit import CHI2_SIGNIFICANCE
    lines = ["| poles | zeros | fit % | weighted fit % | MSE | FPE | AIC | χ²/dof | p(χ²) | stable | rejected because |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    opt = (lambda v, fmt: "–" if v is None else format(v, fmt))
    for c in selection.candidates:
        s = c.statistics
        mark = " **← chosen**" if c is selection.best else ""
        stable = ("yes" if c.stable else "no") + (" (integrator)" if c.integrator else "")
        lines.append(f"| {c.n_poles} | {c.n_zeros} | {s.fit_percent:.2f} | {opt(s.weighted_fit_percent, '.2f')} | "
                     f"{s.mse:.4g} | {s.fpe:.4g} | {s.aic:.4g} | {opt(s.chi2_per_dof, '.3g')} | "
                     f"{opt(s.chi2_p, '.2g')} | {stable} | {'; '.join(c.rejected)}{mark} |")
    lines += ["", f"Chosen: {selection.best.n_poles} poles, {selection.best.n_zeros} zeros — {selection.rule}"
              + (f" (χ² test at the {CHI2_SIGNIFICANCE:g} level)" if selection.criterion == "chi2" else "") + "."]
    lines += [f"- {n}" for n in selection.notes]
    return lines


def markdown_report(path: str | Path, fit: Optional[FitResult], table: FrfTable, *, title: str,
                    input_unit: str, output_unit: str, source: str = "",
                    selection: Optional[OrderSelection] = None, extra: Sequence[str] = (),
                    bode_name: str = "") -> Path:
    """The statistics of a fit (RIG.md §10 definitions) and the FRF points, as Markdown.

    Parameters
    ----------
    path : str or pathlib.Path
        The Markdown file to write (overwritten).
    fit : FitResult or None
        The chosen model; None: the report has no model section.
    table : FrfTable
        The FRF points listed at the end (f [Hz], magnitude [dB], phase [deg], std, coherence).
    title : str
        The report's heading.
    input_unit : str
        Unit of the input.
    output_unit : str
        Unit of the output.
    source : str
        The bag or table the points came from (omitted when empty).
    selection : OrderSelection, optional
        When given, the order-selection table is included.
    extra : sequence of str
        Further Markdown lines placed before the FRF points.
    bode_name : str
        File name of a Bode plot to embed (none when empty).

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = Path(path)
    lines = [f"# {title}", ""]
    if source:
        lines += [f"Source: `{source}`", ""]
    lines += [f"{len(table)} FRF points, {table.freq_hz.min():g}–{table.freq_hz.max():g} Hz; "
              f"input in {input_unit}, output in {output_unit}.", ""]
    if fit is not None:
        s = fit.statistics
        lines += ["## Model", "", f"G(s) = {tf_text(fit)}   (s in rad/s)", "",
                  "| statistic | value |", "|---|---|",
                  f"| poles / zeros | {fit.n_poles} / {fit.n_zeros} |",
                  f"| fit to estimation data (unweighted, RIG.md §10) | {s.fit_percent:.2f} % |",
                  f"| weighted fit (1/σ²) | {'–' if s.weighted_fit_percent is None else format(s.weighted_fit_percent, '.2f') + ' %'} |",
                  f"| χ²/dof against the points' std (p) | {'–' if s.chi2_per_dof is None else f'{s.chi2_per_dof:.3g} ({s.chi2_p:.2g})'} |",
                  f"| MSE | {s.mse:.4g} |", f"| FPE | {s.fpe:.4g} |", f"| AIC | {s.aic:.4g} |",
                  f"| free coefficients d / N = 2·N_f | {s.n_parameters} / {2 * s.n_points} |",
                  f"| stable | {'yes' + (' (marginally: pole on the imaginary axis)' if fit.marginal else '') if fit.stable else 'NO'} |",
                  f"| weighting | {'1/σ²' if fit.weighted else 'none'} |", "",
                  "Definitions (RIG.md §10): MSE = Σ|G − Ĝ|²/N_f; FPE = MSE·(1 + d/N)/(1 − d/N); "
                  "fit = 100·(1 − ‖G − Ĝ‖/‖G‖); weighted fit = the same with √w(G − Ĝ), √w·G; "
                  "χ² = Σ 2|G − Ĝ|²/σ² on N − d degrees of freedom.", "",
                  "| coefficient | value | standard error |", "|---|---|---|"]
        n = len(fit.num) - 1
        for i, (v, e) in enumerate(zip(fit.num, fit.num_std)):
            lines.append(f"| b{n - i} | {v:.6g} | {e:.3g} |")
        m = len(fit.den) - 1
        for i, (v, e) in enumerate(zip(fit.den[1:], fit.den_std)):
            lines.append(f"| a{m - 1 - i} | {v:.6g} | {e:.3g} |")
        lines += ["", "Poles [rad/s]: " + ", ".join(f"{p:.4g}" for p in fit.poles), ""]
        if fit.unconstrained is not None:
            u = fit.unconstrained
            lines += ["Unconstrained optimum (stability not enforced): "
                      f"G(s) = {tf_text(u)}, fit {u.statistics.fit_percent:.2f} %, MSE {u.statistics.mse:.4g}, "
                      f"FPE {u.statistics.fpe:.4g}, poles " + ", ".join(f"{p:.4g}" for p in u.poles), ""]
        for note in fit.notes:
            lines.append(f"- {note}")
        lines.append("")
    if selection is not None:
        lines += [f"## Order selection ({selection.criterion.upper()})", ""] + candidate_table(selection) + [""]
    if bode_name:
        lines += [f"![Bode plot]({bode_name})", ""]
    lines += list(extra)
    lines += ["## FRF points", "", "| f [Hz] | magnitude [dB] | phase [deg] | σ mag [dB] | σ phase [deg] | coherence |",
              "|---|---|---|---|---|---|"]
    opt = (lambda a, i, fmt: "" if a is None else format(a[i], fmt))
    for i in range(len(table)):
        lines.append(f"| {table.freq_hz[i]:g} | {table.magnitude_db[i]:.3f} | {table.phase_deg[i]:.2f} | "
                     f"{opt(table.std_magnitude_db, i, '.3g')} | {opt(table.std_phase_deg, i, '.3g')} | "
                     f"{opt(table.coherence, i, '.4f')} |")
    path.write_text("\n".join(lines) + "\n")
    return path
