"""The text frame of ``ahis monitor``: pure rendering of the rig's latest state.

The CLI collects the latest message of each topic into a :class:`RigView`
(plain numbers) and prints :func:`render` — plain text with optional ANSI
colour, so it works in any terminal and over SSH.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ahis_common import limits as L

_RED, _YEL, _GRN, _BOLD, _RST = "\x1b[31m", "\x1b[33m", "\x1b[32m", "\x1b[1m", "\x1b[0m"


@dataclass
class RigView:
    """Latest values seen on the rig topics (None: nothing received yet)."""

    roll_angle_rad: float | None = None
    bounce_m: float | None = None
    pressure_left_pa: float | None = None
    pressure_right_pa: float | None = None
    differential_pa: float | None = None
    motor_command_rad_s: float | None = None
    excitation_rad_s: float | None = None
    sequence: int | None = None
    controller_mode: str | None = None
    controller_preset: str = ""
    armed: bool | None = None
    stale_measurement: bool = False
    saturated: bool = False
    sweep_state: str | None = None
    sweep_run: str = ""
    sweep_percent: float = 0.0
    sweep_step: str = ""
    sweep_frequency_hz: float = 0.0
    sweep_message: str = ""
    safety_level: int | None = None
    tripped: bool | None = None
    trip_reason: str = ""
    names: list[str] = field(default_factory=list)
    values: list[float] = field(default_factory=list)
    peaks: list[float] = field(default_factory=list)
    warn_levels: list[float] = field(default_factory=list)
    limits: list[float] = field(default_factory=list)


def bar(fraction: float, width: int, warn_fraction: float = L.WARN_FRACTION) -> str:
    """``[#####|....]``-style bar of ``fraction`` of the limit (clipped to [0, 1]); '|' marks the warning level.

    Parameters
    ----------
    fraction : float
        Filled fraction of the bar (value / limit); non-finite gives a bar of '?'.
    width : int
        Cells between the brackets [characters].
    warn_fraction : float, optional
        Fraction where '|' is drawn in an unfilled cell (none at or beyond 1).

    Returns
    -------
    str
        The bar, ``width + 2`` characters.
    """
    if not math.isfinite(fraction):
        return "[" + "?" * width + "]"
    filled = int(round(min(max(fraction, 0.0), 1.0) * width))
    warn_at = int(round(warn_fraction * width))
    cells = ["#" if i < filled else ("|" if i == warn_at else ".") for i in range(width)]
    return "[" + "".join(cells) + "]"


def _fmt(value: float | None, scale: float = 1.0, spec: str = "8.2f") -> str:
    if value is None:
        return "   --   "
    return format(value * scale, spec)


def render(view: RigView, width: int = 80, colour: bool = False) -> str:
    """One frame of the monitor (a multi-line string, no trailing newline).

    Parameters
    ----------
    view : RigView
        The latest values (SI; shown in mrad, mm, bar and rpm).
    width : int, optional
        Terminal width [characters]: sets the limit bars' width; without colour, lines are cut to it (≥ 20).
    colour : bool, optional
        Colour the safety line and the limit rows with ANSI escapes.

    Returns
    -------
    str
        The frame's lines joined by newlines.
    """
    def c(code: str, text: str) -> str:
        return f"{code}{text}{_RST}" if colour else text

    lines = [c(_BOLD, "AHIS rig monitor") + (f"   tick {view.sequence}" if view.sequence is not None else "   (no ticks yet)")]
    if view.tripped is None:
        lines.append("SAFETY  -- no /safety/status received --")
    elif view.tripped:
        lines.append(c(_RED, f"SAFETY  TRIPPED: {view.trip_reason}"))
    else:
        lines.append(c(_YEL, "SAFETY  WARNING") if view.safety_level == 1 else c(_GRN, "SAFETY  ok (not tripped)"))
    mode = view.controller_mode if view.controller_mode is not None else "--"
    armed = "--" if view.armed is None else ("ARMED" if view.armed else "disarmed")
    extras = (" stale-measurement" if view.stale_measurement else "") + (" saturated" if view.saturated else "")
    lines.append(f"CONTROL mode {mode}{'/' + view.controller_preset if view.controller_preset else ''}  {armed}{extras}")
    lines.append(f"ROLL    {_fmt(view.roll_angle_rad, 1e3)} mrad   bounce {_fmt(view.bounce_m, 1e3)} mm")
    lines.append(f"PRESS   left {_fmt(view.pressure_left_pa, 1e-5)} bar  right {_fmt(view.pressure_right_pa, 1e-5)} bar"
                 f"  diff {_fmt(view.differential_pa, 1e-5)} bar")
    lines.append(f"MOTOR   command {_fmt(view.motor_command_rad_s, 60 / (2 * math.pi), '8.1f')} rpm"
                 f"  excitation {_fmt(view.excitation_rad_s, 60 / (2 * math.pi), '8.1f')} rpm")
    if view.sweep_state is None:
        lines.append("SWEEP   -- no experiment --")
    else:
        lines.append(f"SWEEP   {view.sweep_run} {view.sweep_state} step {view.sweep_step} "
                     f"{view.sweep_frequency_hz:.2f} Hz  {bar(view.sweep_percent / 100.0, 20, 2.0)} "
                     f"{view.sweep_percent:5.1f} %" + (f"  {view.sweep_message}" if view.sweep_message else ""))
    lines.append(f"LIMITS  (value / limit, '|' = {L.WARN_FRACTION:.0%} warning; peak since run start)")
    bar_w = max(10, width - 62)
    names = view.names or [lim.name for lim in L.LIMITS]
    for i, name in enumerate(names):
        lim = L.LIMIT_BY_NAME.get(name)
        limit = view.limits[i] if i < len(view.limits) else (lim.limit if lim else float("nan"))
        unit = lim.unit if lim else ""
        value = view.values[i] if i < len(view.values) else None
        peak = view.peaks[i] if i < len(view.peaks) else None
        frac = (value / limit) if value is not None and limit else float("nan")
        text = (f"  {name:<22.22} {bar(frac if value is not None else 0.0, bar_w)} "
                f"{(frac * 100 if value is not None else 0.0):5.1f} %  peak "
                f"{((peak or 0.0) / limit * 100 if limit else 0.0):5.1f} %  {limit:.4g} {unit}")
        if value is not None and frac >= 0.9:
            text = c(_RED, text)
        elif value is not None and frac >= L.WARN_FRACTION:
            text = c(_YEL, text)
        lines.append(text)
    return "\n".join(line if colour else line[:max(width, 20)] for line in lines)
