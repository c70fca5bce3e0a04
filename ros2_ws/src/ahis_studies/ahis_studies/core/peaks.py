"""Peak-value tables: the RIG.md §5 quantities of a run against the RIG.md §6 limits."""
from __future__ import annotations

import csv
import io
from dataclasses import dataclass

import numpy as np

from ahis_common.limits import LIMITS, RPM_TO_RAD_S, WARN_FRACTION

from ahis_studies.core.results import SimulationResult

DISPLAY_UNITS: dict[str, tuple[str, float]] = {
    "actuator_displacement": ("mm", 1e3),
    "actuator_speed": ("mm/s", 1e3),
    "axial_load": ("kN", 1e-3),
    "mechanical_power": ("W", 1.0),
    "motor_speed": ("rpm", 1.0 / RPM_TO_RAD_S),
    "motor_torque": ("N·m", 1.0),
    "volumetric_flow": ("L/min", 60e3),
    "differential_pressure": ("bar", 1e-5),
}
"""Unit each quantity is shown in (display only; the values stay SI) and the SI→display factor."""


@dataclass(frozen=True)
class PeakRow:
    """Peak of one monitored quantity: max |value| over the run, SI."""

    name: str
    label: str
    peak: float          # SI
    time_of_peak: float  # [s]
    limit: float         # SI
    unit: str            # SI unit

    @property
    def fraction(self) -> float:
        return self.peak / self.limit

    @property
    def status(self) -> str:
        if self.peak > self.limit:
            return "EXCEEDED"
        return "warning" if self.peak > WARN_FRACTION * self.limit else "ok"

    def display(self) -> tuple[str, float, float]:
        """The peak and limit in the display unit of DISPLAY_UNITS.

        Returns
        -------
        unit : str
            Display unit.
        peak, limit : float
            Peak and limit in that unit.
        """
        unit, factor = DISPLAY_UNITS[self.name]
        return unit, self.peak * factor, self.limit * factor


def peak_table(result: SimulationResult) -> list[PeakRow]:
    """One row per limit in ahis_common.limits.LIMITS, in that order.

    Parameters
    ----------
    result : SimulationResult
        The run; its monitored quantities (:meth:`SimulationResult.monitored`) and time axis are read.

    Returns
    -------
    list of PeakRow
        Max |value| of each monitored quantity (SI), the time it first occurs [s], and its limit.
    """
    series = result.monitored()
    rows = []
    for lim in LIMITS:
        values = np.abs(np.asarray(series[lim.name], dtype=float))
        k = int(np.argmax(values))
        rows.append(PeakRow(lim.name, lim.label, float(values[k]), float(result.time[k]), lim.limit, lim.unit))
    return rows


def exceeded(rows: list[PeakRow]) -> list[str]:
    """Names of the quantities whose peak passed their RIG.md §6 limit.

    Parameters
    ----------
    rows : list of PeakRow
        A peak table (:func:`peak_table`); only each row's ``status`` is tested.

    Returns
    -------
    list of str
        Names of the rows with status ``EXCEEDED`` (peak > limit), in table order.
    """
    return [r.name for r in rows if r.status == "EXCEEDED"]


def peak_table_markdown(rows: list[PeakRow], title: str = "") -> str:
    """The peak table as Markdown: each quantity's peak, limit, % of limit, time of the peak and
    status, in display units (``PeakRow.display``).

    Parameters
    ----------
    rows : list of PeakRow
        A peak table, one Markdown line per row in its order.
    title : str
        Heading (``### title``, then a blank line) above the table; none if empty.

    Returns
    -------
    str
        The Markdown text (heading, header row, one row per quantity), ending in a newline.
    """
    lines = [f"### {title}", ""] if title else []
    lines += ["| quantity | peak | limit | % of limit | at t [s] | status |", "|---|---:|---:|---:|---:|---|"]
    for r in rows:
        unit, peak, limit = r.display()
        status = f"**{r.status}**" if r.status != "ok" else "ok"
        lines.append(f"| {r.name.replace('_', ' ')} | {peak:.4g} {unit} | {limit:.4g} {unit} | "
                     f"{100 * r.fraction:.1f} | {r.time_of_peak:.3f} | {status} |")
    return "\n".join(lines) + "\n"


def peak_table_csv(rows: list[PeakRow], extra: dict[str, str] | None = None) -> str:
    """CSV with SI and display values; ``extra`` columns (e.g. scenario, system) prefix every row.

    Parameters
    ----------
    rows : list of PeakRow
        A peak table, one CSV line per row.
    extra : dict of str to str, optional
        Column name → value, written first in every row.

    Returns
    -------
    str
        The CSV text: a header line (the ``extra`` names first), then one line per quantity.
    """
    extra = extra or {}
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([*extra, "quantity", "peak_si", "unit_si", "limit_si", "peak_display", "limit_display",
                "unit_display", "percent_of_limit", "time_of_peak_s", "status"])
    for r in rows:
        unit, peak, limit = r.display()
        w.writerow([*extra.values(), r.name, f"{r.peak:.6g}", r.unit, f"{r.limit:.6g}", f"{peak:.6g}",
                    f"{limit:.6g}", unit, f"{100 * r.fraction:.3f}", f"{r.time_of_peak:.4f}", r.status])
    return buf.getvalue()


@dataclass(frozen=True)
class RollSummary:
    """Roll figures of one run for the comparison table."""

    system: str
    peak_roll: float   # max |φ_s| [rad]
    rms_roll: float    # RMS φ_s [rad]
    peak_bounce: float  # max |x_s| [m]
    peak_differential_pressure: float  # [Pa]
    peak_actuator_displacement: float  # [m]


def roll_summary(result: SimulationResult) -> RollSummary:
    """Peak and RMS roll, peak bounce, peak differential pressure and peak actuator
    displacement of one run (SI).

    Parameters
    ----------
    result : SimulationResult
        The run; its system name, roll angle, bounce, Δp and actuator displacement series are read.

    Returns
    -------
    RollSummary
        Peak |φ_s| and RMS φ_s [rad], peak |x_s| [m], peak |p1 − p2| [Pa], peak |Δx_a| [m].
    """
    return RollSummary(
        result.system,
        float(np.max(np.abs(result.roll_angle))),
        float(np.sqrt(np.mean(result.roll_angle ** 2))),
        float(np.max(np.abs(result.bounce))),
        float(np.max(np.abs(result.differential_pressure))),
        float(np.max(np.abs(result.actuator_displacement))),
    )


def comparison_markdown(summaries: list[RollSummary], title: str = "") -> str:
    """The systems side by side as Markdown (mrad, mm, bar), RMS roll relative to the first.

    Parameters
    ----------
    summaries : list of RollSummary
        One per system; the first is the reference of the RMS ratio.
    title : str
        Heading line ``### title`` over the comparison; an empty title gives none.

    Returns
    -------
    str
        The Markdown text, one row per summary in the given order, ending in a newline.
    """
    lines = [f"### {title}", ""] if title else []
    base = summaries[0].rms_roll if summaries else 0.0
    lines += ["| system | peak roll [mrad] | RMS roll [mrad] | RMS roll vs " + (summaries[0].system if summaries else "") +
              " | peak bounce [mm] | peak Δp [bar] | peak actuator disp. [mm] |",
              "|---|---:|---:|---:|---:|---:|---:|"]
    for s in summaries:
        ratio = f"{s.rms_roll / base:.3f}" if base > 0 else "—"
        lines.append(f"| {s.system} | {1e3 * s.peak_roll:.3f} | {1e3 * s.rms_roll:.3f} | {ratio} | "
                     f"{1e3 * s.peak_bounce:.3f} | {1e-5 * s.peak_differential_pressure:.3g} | "
                     f"{1e3 * s.peak_actuator_displacement:.3g} |")
    return "\n".join(lines) + "\n"


def comparison_csv(summaries: list[RollSummary], scenario: str) -> str:
    """The systems side by side as CSV, one row per system, SI units (column names say which).

    Parameters
    ----------
    summaries : list of RollSummary
        One per system.
    scenario : str
        Scenario name, written in the first column of every row.

    Returns
    -------
    str
        The CSV text: the fixed header (scenario, system, then the SI figures), one line per system.
    """
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["scenario", "system", "peak_roll_rad", "rms_roll_rad", "peak_bounce_m",
                "peak_differential_pressure_pa", "peak_actuator_displacement_m"])
    for s in summaries:
        w.writerow([scenario, s.system, f"{s.peak_roll:.6g}", f"{s.rms_roll:.6g}", f"{s.peak_bounce:.6g}",
                    f"{s.peak_differential_pressure:.6g}", f"{s.peak_actuator_displacement:.6g}"])
    return buf.getvalue()
