"""Content of the safety monitor's /diagnostics (diagnostic_msgs/DiagnosticArray), as plain data.

ROS convention (REP 107 / diagnostic_updater): one DiagnosticStatus per
component, level OK/WARN/ERROR/STALE, a short message, and key/value pairs.
The node turns :class:`StatusEntry` into diagnostic_msgs.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from ahis_common.limits import WARN_FRACTION
from ahis_safety.core.monitor import LEVEL_OK, LEVEL_TRIP, LEVEL_WARN, Snapshot

DIAG_OK, DIAG_WARN, DIAG_ERROR, DIAG_STALE = 0, 1, 2, 3
"""diagnostic_msgs/DiagnosticStatus levels."""

HARDWARE_ID = "ahis_rig_actuator"


@dataclass
class StatusEntry:
    name: str
    level: int
    message: str
    hardware_id: str = HARDWARE_ID
    values: list[tuple[str, str]] = field(default_factory=list)


def diagnostic_entries(snap: Snapshot, node_name: str = "safety_monitor") -> list[StatusEntry]:
    """Three statuses: the latch, the limits (value/peak/limit each), the streams.

    Parameters
    ----------
    snap : Snapshot
        The monitor's state (:meth:`SafetyMonitor.snapshot`; SI, limits order).
    node_name : str, optional
        Prefix of the status names.

    Returns
    -------
    list of StatusEntry
        The trip latch (level from the snapshot's), the rig limits (RIG.md §6; ERROR at or above a
        trip level, WARN at or above a warning level) and the streams (STALE when one is stale).
    """
    latch_level = {LEVEL_OK: DIAG_OK, LEVEL_WARN: DIAG_WARN, LEVEL_TRIP: DIAG_ERROR}[snap.level]
    if snap.tripped and snap.trip is not None:
        latch_msg = f"TRIPPED: {snap.trip.reason}"
    elif snap.warnings:
        latch_msg = "warning: " + ", ".join(snap.warnings) + f" above {WARN_FRACTION:.0%} of the limit"
    else:
        latch_msg = "ok"
    latch = StatusEntry(f"{node_name}: trip latch", latch_level, latch_msg, values=[
        ("tripped", str(snap.tripped).lower()),
        ("trip_reason", snap.trip.reason if snap.trip else ""),
        ("trip_stamp_ns", str(snap.trip.stamp_ns) if snap.trip else ""),
        ("run_name", snap.run_name),
    ])
    limit_values: list[tuple[str, str]] = []
    worst = DIAG_OK
    for i, name in enumerate(snap.names):
        unit = snap.units[i]
        frac = snap.values[i] / snap.limits[i] if snap.limits[i] else 0.0
        limit_values += [
            (f"{name} [{unit}]", f"{snap.values[i]:.6g}"),
            (f"{name} predicted [{unit}]", f"{snap.predicted[i]:.6g}"),
            (f"{name} peak [{unit}]", f"{snap.peaks[i]:.6g}"),
            (f"{name} limit [{unit}]", f"{snap.limits[i]:.6g}"),
            (f"{name} fraction of limit", f"{frac:.3f}"),
        ]
        if snap.values[i] >= snap.trip_levels[i]:
            worst = DIAG_ERROR
        elif snap.values[i] >= snap.warn_levels[i]:
            worst = max(worst, DIAG_WARN)
    msg = {DIAG_OK: f"all quantities below {WARN_FRACTION:.0%} of their limits",
           DIAG_WARN: "above warning level: " + ", ".join(snap.warnings),
           DIAG_ERROR: "a quantity is at or above its trip level"}[worst]
    limits_entry = StatusEntry(f"{node_name}: rig limits (RIG.md §6)", worst, msg, values=limit_values)
    streams = StatusEntry(f"{node_name}: sensor and command streams",
                          DIAG_STALE if snap.stale else DIAG_OK,
                          ("stale: " + ", ".join(snap.stale)) if snap.stale else "streams alive",
                          values=[("stale", ", ".join(snap.stale)),
                                  ("actuator_displacement_estimate_m", f"{snap.displacement_m:.6g}")])
    return [latch, limits_entry, streams]
