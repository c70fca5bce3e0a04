"""What the scope page is told by the server: limits, channels and URLs (``/config.json``).

The limit lines the page draws come from ``ahis_common.limits`` (RIG.md §6, the one
definition) through :func:`scope_config`; the page hard-codes no rig number.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from urllib.parse import quote

from ahis_common import limits as L
from ahis_common.topics import TICK_PERIOD_S, topic

FOXGLOVE_APP = "https://app.foxglove.dev"
RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)
PA_TO_BAR = 1e-5


@dataclass(frozen=True)
class Urls:
    page: str
    websocket: str
    foxglove: str

    def as_dict(self) -> dict[str, str]:
        """The three URLs as a dict.

        Returns
        -------
        dict of str to str
            ``{"page": ..., "websocket": ..., "foxglove": ...}``.
        """
        return {"page": self.page, "websocket": self.websocket, "foxglove": self.foxglove}


def urls(address: str, port: int) -> Urls:
    """The page, WebSocket and Foxglove-app URLs of a live view listening on ``address:port``.

    Parameters
    ----------
    address : str
        Bind address; a wildcard (``0.0.0.0``, ``::``, ``[::]`` or empty) is shown as ``127.0.0.1``,
        an IPv6 address is bracketed.
    port : int
        TCP port of the live view.

    Returns
    -------
    Urls
        ``http://host:port/``, ``ws://host:port`` and the Foxglove-app URL that opens that WebSocket.
    """
    host = "127.0.0.1" if address in ("0.0.0.0", "", "::", "[::]") else address
    if ":" in host and not host.startswith("["):
        host = f"[{host}]"
    ws = f"ws://{host}:{port}"
    return Urls(f"http://{host}:{port}/", ws, f"{FOXGLOVE_APP}/?ds=foxglove-websocket&ds.url={quote(ws, safe='')}")


def scope_config(trip_fraction: float, display_rate_hz: float | None) -> dict:
    """The page's configuration: channel names, and every limit line in display units.

    Parameters
    ----------
    trip_fraction : float
        The safety monitor's trip level as a fraction of each limit (ahis_safety).
    display_rate_hz : float or None
        Rate of the 1 kHz display channels [Hz] (None: every sample).

    Returns
    -------
    dict
        ``display_rate_hz``, ``tick_period_s`` [s], the channel (topic) names, the motor-speed
        lines [rpm] (clamp, limit, warn, trip, rated limit, label), the differential-pressure lines
        [bar] (limit, warn, trip, label), ``warn_fraction`` and ``trip_fraction``.
    """
    speed = L.LIMIT_BY_NAME["motor_speed"]
    dp = L.LIMIT_BY_NAME["differential_pressure"]
    return {
        "display_rate_hz": display_rate_hz,
        "tick_period_s": TICK_PERIOD_S,    # places status values (stamped on the wall clock) by tick index
        "channels": {key: topic(key).name for key in
                     ("lvdt", "pressure", "motor_command", "disturbance_command", "controller_status",
                      "safety_status", "sweep_progress")},
        "motor_speed_rpm": {
            # the drive clips at the binding motor-speed limit (flow, RIG.md §6); the
            # compensator clamps below it; the safety monitor warns / trips at fractions of it
            "clamp": L.MAX_CONTROLLER_MOTOR_SPEED_RAD_S * RAD_S_TO_RPM,
            "limit": L.MAX_MOTOR_SPEED_RAD_S * RAD_S_TO_RPM,
            "warn": L.WARN_FRACTION * L.MAX_MOTOR_SPEED_RAD_S * RAD_S_TO_RPM,
            "trip": trip_fraction * L.MAX_MOTOR_SPEED_RAD_S * RAD_S_TO_RPM,
            "rated_limit": speed.limit * RAD_S_TO_RPM,
            "label": f"motor speed: clamp {L.CONTROLLER_COMMAND_FRACTION:.0%}, warn {L.WARN_FRACTION:.0%}, "
                     f"trip {trip_fraction:.0%} of the flow-limited {L.MAX_MOTOR_SPEED_RAD_S * RAD_S_TO_RPM:.0f} rpm",
        },
        "differential_pressure_bar": {
            "limit": dp.limit * PA_TO_BAR,
            "warn": dp.warn * PA_TO_BAR,
            "trip": trip_fraction * dp.limit * PA_TO_BAR,
            "label": dp.label,
        },
        "warn_fraction": L.WARN_FRACTION,
        "trip_fraction": trip_fraction,
    }
