"""Plots of simulation runs (matplotlib, Agg backend: files only, no display).

Every axis says its quantity and unit; panels of limited quantities say the
peak as a percentage of the RIG.md §6 limit and draw the limit (dashed red)
when the peak passes half of it.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ahis_common.limits import LIMIT_BY_NAME  # noqa: E402

from ahis_studies.core.peaks import DISPLAY_UNITS  # noqa: E402
from ahis_studies.core.results import SimulationResult  # noqa: E402

SYSTEM_STYLE = {
    "conventional": dict(color="tab:gray", linestyle="--"),
    "passive HIS": dict(color="tab:blue", linestyle="-"),
}
ACTIVE_COLOR = "tab:red"


def _style(system: str) -> dict:
    return SYSTEM_STYLE.get(system, dict(color=ACTIVE_COLOR, linestyle="-"))


def _input_panel(ax, result: SimulationResult) -> None:
    if np.any(result.road_left) or np.any(result.road_right):
        ax.plot(result.time, 1e3 * result.road_left, label="left track w1", lw=0.8)
        ax.plot(result.time, 1e3 * result.road_right, label="right track w2", lw=0.8)
        ax.set_ylabel("road displacement [mm]")
        ax.legend(loc="upper right", fontsize=8)
        ax.set_title("input: road profile")
    else:
        ax.plot(result.time, result.lateral_acceleration, color="k", lw=1.0)
        ax.set_ylabel("lateral accel. a_l [m/s²]")
        ax2 = ax.twinx()
        ax2.plot(result.time, 1e-3 * result.roll_force, alpha=0)  # shares the shape: a second scale only
        ax2.set_ylabel("roll force f_r [kN]")
        ax.set_title("input: lateral acceleration (f_r = m_s·a_l·h/b)")


def _limited(ax, t, values_si, name: str, label: str, color="tab:red") -> None:
    unit, factor = DISPLAY_UNITS[name]
    lim = LIMIT_BY_NAME[name].limit
    ax.plot(t, factor * values_si, color=color, lw=1.0)
    peak = float(np.max(np.abs(values_si)))
    if peak > 0.5 * lim:
        for sign in (1, -1):
            ax.axhline(sign * factor * lim, color="red", ls="--", lw=0.8)
    ax.set_ylabel(f"{label} [{unit}]")
    ax.set_title(f"{label}: peak {factor * peak:.3g} {unit} ({100 * peak / lim:.0f} % of limit "
                 f"{factor * lim:.4g} {unit})", fontsize=9)


def plot_run(result: SimulationResult, path: str | Path) -> Path:
    """Time series of one run: input, roll, actuator, pressures, motor speed/torque, power, flow.

    Parameters
    ----------
    result : SimulationResult
        The run; its scenario and system name make the figure's title.
    path : str or pathlib.Path
        PNG file to write (4 × 2 panels, 90 dpi); an existing file is replaced.

    Returns
    -------
    pathlib.Path
        ``path`` as a Path, once the figure is saved and closed.
    """
    m = result.monitored()
    t = result.time
    fig, axes = plt.subplots(4, 2, figsize=(12, 11), sharex=True)
    ax = axes.ravel()
    _input_panel(ax[0], result)
    ax[1].plot(t, 1e3 * result.roll_angle, color="k", lw=1.0)
    ax[1].set_ylabel("roll angle φ_s [mrad]")
    ax[1].set_title(f"roll angle: peak {1e3 * np.max(np.abs(result.roll_angle)):.3g} mrad", fontsize=9)
    _limited(ax[2], t, m["actuator_displacement"], "actuator_displacement", "actuator displacement")
    ax[3].plot(t, 1e-5 * result.pressures[:, 0], lw=0.8, label="p1 upper left")
    ax[3].plot(t, 1e-5 * result.pressures[:, 1], lw=0.8, label="p2 upper right")
    ax[3].plot(t, 1e-5 * result.pressures[:, 2], lw=0.8, ls=":", label="p3 lower left")
    ax[3].plot(t, 1e-5 * result.pressures[:, 3], lw=0.8, ls=":", label="p4 lower right")
    dp = result.differential_pressure
    ax[3].plot(t, 1e-5 * dp, color="k", lw=1.2, label="Δp = p1 − p2")
    lim_dp = LIMIT_BY_NAME["differential_pressure"].limit
    if np.max(np.abs(dp)) > 0.5 * lim_dp:
        for sign in (1, -1):
            ax[3].axhline(sign * 1e-5 * lim_dp, color="red", ls="--", lw=0.8)
    ax[3].set_ylabel("pressure rel. to P [bar]")
    ax[3].set_title(f"HIS pressures: peak |Δp| {1e-5 * np.max(np.abs(dp)):.3g} bar "
                    f"({100 * np.max(np.abs(dp)) / lim_dp:.0f} % of {1e-5 * lim_dp:.3g} bar)", fontsize=9)
    ax[3].legend(loc="best", fontsize=7, ncol=2, framealpha=0.9)
    _limited(ax[4], t, m["motor_speed"], "motor_speed", "motor speed")
    _limited(ax[5], t, m["motor_torque"], "motor_torque", "motor torque")
    _limited(ax[6], t, m["mechanical_power"], "mechanical_power", "mechanical power")
    _limited(ax[7], t, m["volumetric_flow"], "volumetric_flow", "volumetric flow")
    return _save_time_plot(fig, axes, f"{result.scenario} — {result.system}", path)


def plot_comparison(results: list[SimulationResult], path: str | Path) -> Path:
    """Overlay of conventional / passive HIS / active HIS: input, roll angle, Δp, actuator displacement.

    Parameters
    ----------
    results : list of SimulationResult
        Runs of one scenario; the input panel and the title are taken from the first.
    path : str or pathlib.Path
        Where the 2 × 2 overlay is saved as PNG.

    Returns
    -------
    pathlib.Path
        The written file's path.
    """
    fig, axes = plt.subplots(2, 2, figsize=(12, 7.5), sharex=True)
    ax = axes.ravel()
    _input_panel(ax[0], results[0])
    for r in results:
        st = _style(r.system)
        ax[1].plot(r.time, 1e3 * r.roll_angle, lw=1.1, label=r.system, **st)
        if r.has_hydraulics:
            ax[2].plot(r.time, 1e-5 * r.differential_pressure, lw=1.0, label=r.system, **st)
            ax[3].plot(r.time, 1e3 * r.actuator_displacement, lw=1.0, label=r.system, **st)
    lim_dp = LIMIT_BY_NAME["differential_pressure"].limit
    for sign in (1, -1):
        ax[2].axhline(sign * 1e-5 * lim_dp, color="red", ls="--", lw=0.8,
                      label=f"limit ±{1e-5 * lim_dp:.3g} bar" if sign > 0 else None)
    ax[1].set_ylabel("roll angle φ_s [mrad]")
    ax[1].set_title("roll angle", fontsize=9)
    ax[2].set_ylabel("differential pressure Δp [bar]")
    ax[2].set_title("HIS differential pressure (no HIS in the conventional suspension)", fontsize=9)
    ax[3].set_ylabel("actuator displacement [mm]")
    ax[3].set_title("actuator displacement (zero for the passive HIS)", fontsize=9)
    for a in ax[1:]:
        a.legend(loc="best", fontsize=8, framealpha=0.9)
    return _save_time_plot(fig, axes, f"{results[0].scenario}: conventional vs passive HIS vs active HIS", path)


def _save_time_plot(fig, axes, title: str, path: str | Path) -> Path:
    """Grid on every panel, time axis labels on the bottom row, the title; written to ``path``."""
    for a in axes.ravel():
        a.grid(True, alpha=0.3)
    for a in axes[-1]:
        a.set_xlabel("time [s]")
    fig.suptitle(title, fontsize=12)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
