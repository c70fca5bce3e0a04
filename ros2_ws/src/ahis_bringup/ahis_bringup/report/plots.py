"""PNG plots of the demo report (matplotlib, Agg). Measured data as markers, models as lines."""
from __future__ import annotations

from pathlib import Path

import numpy as np

COLORS = {"open loop": "tab:blue", "moderate": "tab:orange", "aggressive": "tab:green", "twin": "tab:gray"}


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _wrap_to(ref_deg: float, phase_deg: np.ndarray) -> np.ndarray:
    return phase_deg + 360.0 * np.round((ref_deg - phase_deg[0]) / 360.0)



def _finish(plt, fig, axes, path, *, which: str, fontsize: int, ncol: int) -> Path:
    """Grid and legend on every axis, then write the figure (100 dpi) and close it."""
    for ax in axes:
        ax.grid(True, which=which, alpha=0.3)
        ax.legend(loc="best", fontsize=fontsize, ncol=ncol)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)

def command_bode_png(path, f_meas, g_meas, f_model, g_fit, g_twin, *, fit_label: str, twin_label: str,
                     title: str, std_db=None, std_deg=None) -> Path:
    """Command → roll: measured points (±1σ bars when ``std_db``/``std_deg`` are given), the fit, twin."""
    plt = _plt()
    fig, (am, ap) = plt.subplots(2, 1, sharex=True, figsize=(7.5, 6.2))
    am.semilogx(f_model, 20 * np.log10(np.abs(g_twin)), "--", color=COLORS["twin"], lw=2, label=twin_label)
    am.semilogx(f_model, 20 * np.log10(np.abs(g_fit)), "-", color="tab:red", lw=1.5, label=fit_label)
    am.errorbar(f_meas, 20 * np.log10(np.abs(g_meas)), yerr=std_db, fmt="o", color="k", ms=5, capsize=2,
                label="measured (stepped sine" + (", ±1σ)" if std_db is not None else ")"))
    pt = np.degrees(np.unwrap(np.angle(g_twin)))
    pf = _wrap_to(pt[0], np.degrees(np.unwrap(np.angle(g_fit))))
    pm = np.degrees(np.unwrap(np.angle(g_meas)))
    pm = pm + 360.0 * np.round((np.interp(f_meas[0], f_model, pt) - pm[0]) / 360.0)
    ap.semilogx(f_model, pt, "--", color=COLORS["twin"], lw=2, label="twin")
    ap.semilogx(f_model, pf, "-", color="tab:red", lw=1.5, label="fit")
    ap.errorbar(f_meas, pm, yerr=std_deg, fmt="o", color="k", ms=5, capsize=2, label="measured")
    am.set_ylabel("|roll/command| [dB re 1 mrad/cmd unit]")
    ap.set_ylabel("phase [deg]")
    ap.set_xlabel("frequency [Hz]")
    am.set_title(title)
    return _finish(plt, fig, (am, ap), path, which="both", fontsize=8, ncol=1)


def closed_loop_png(path, measured: dict, predicted: dict, f_pred, *, title: str) -> Path:
    """Disturbance → roll magnitude: measured (markers) and predicted (lines) per setting; attenuation below.

    measured: name → (freq_hz, complex FRF) ; predicted: name → complex FRF on f_pred.
    """
    plt = _plt()
    fig, (am, aa) = plt.subplots(2, 1, sharex=True, figsize=(7.5, 6.4), gridspec_kw={"height_ratios": [2, 1]})
    for name, g in predicted.items():
        am.semilogx(f_pred, 20 * np.log10(np.abs(g)), "-", color=COLORS.get(name), lw=1.5,
                    label=f"{name}: predicted" + (" (identified model)" if name == "open loop" else ""))
    for name, (f, g) in measured.items():
        am.semilogx(f, 20 * np.log10(np.abs(g)), "o", color=COLORS.get(name), ms=5, mec="k", mew=0.5,
                    label=f"{name}: measured")
    ol_pred = predicted.get("open loop")
    ol_meas = measured.get("open loop")
    for name in predicted:
        if name == "open loop":
            continue
        if ol_pred is not None:
            aa.semilogx(f_pred, 20 * np.log10(np.abs(ol_pred) / np.abs(predicted[name])), "-",
                        color=COLORS.get(name), lw=1.5, label=f"{name}: predicted")
        if ol_meas is not None and name in measured:
            f, g = measured[name]
            fo, go = ol_meas
            idx = [int(np.argmin(abs(fo - x))) for x in f]
            aa.semilogx(f, 20 * np.log10(np.abs(go[idx]) / np.abs(g)), "o", color=COLORS.get(name), ms=5,
                        mec="k", mew=0.5, label=f"{name}: measured")
    aa.axhline(0, color="k", lw=0.8)
    am.set_ylabel("|roll / roll moment| [dB re 1 mrad/kN·m]")
    aa.set_ylabel("attenuation [dB]")
    aa.set_xlabel("frequency [Hz]")
    am.set_title(title)
    return _finish(plt, fig, (am, aa), path, which="both", fontsize=7, ncol=2)


def drop_png(path, runs: dict, *, title: str) -> Path:
    """Drop tests: measured roll (line) vs predicted (dashed), differential pressure below.

    runs: name → dict(t=..., roll_mrad=..., t_pred=..., roll_pred_mrad=..., dp_bar=...); roll relative
    to the roll before the hold (an actuator left off-centre offsets it in passive mode).
    """
    plt = _plt()
    fig, (ar, ap) = plt.subplots(2, 1, sharex=True, figsize=(7.5, 6.2))
    for name, r in runs.items():
        c = COLORS.get(name)
        ar.plot(r["t"], r["roll_mrad"], "-", color=c, lw=0.8, alpha=0.55, label=f"{name}: measured")
        if r.get("t_pred") is not None:   # on top, darker: the prediction runs through the noisy record
            ar.plot(r["t_pred"], r["roll_pred_mrad"], "--", color="k", lw=2.2, zorder=3)
            ar.plot(r["t_pred"], r["roll_pred_mrad"], "--", color=c, lw=1.4, zorder=4, label=f"{name}: predicted")
        ap.plot(r["t"], r["dp_bar"], "-", color=c, lw=1.0, label=name)
    ar.axvline(0, color="k", lw=0.8, ls=":")
    ap.axvline(0, color="k", lw=0.8, ls=":")
    ar.set_ylabel("roll − roll before the hold [mrad]")
    ap.set_ylabel("differential pressure [bar]")
    ap.set_xlabel("time after release [s]")
    ar.set_title(title)
    return _finish(plt, fig, (ar, ap), path, which="major", fontsize=7, ncol=2)
