"""Display decimation of the 1 kHz streams, and the per-topic display rates.

A display channel keeps the first sample at or after each point of a grid
k/rate in *sample time* (the messages' ``header.stamp``), not in wall time:
every topic decimated to the same rate keeps the same ticks (roll angle and
pressure samples line up on the scope), the rate is exact in the signal's own
time in both clock modes (lockstep stamps are k·Ts), and a sample lost on the
way shifts one kept sample instead of the grid. Samples are forwarded
unchanged (no averaging): what a viewer decodes is what the graph published.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ahis_common.topics import TICK_RATE_HZ, TOPICS, Topic, by_name

FULL_RATE = "full"
"""Rate keyword: every sample."""
FULL_RATE_SUFFIX = "/full_rate"
"""Channel-name suffix of the undecimated channel of a 1 kHz stream."""
MAX_DISPLAY_RATE_HZ = TICK_RATE_HZ


class RateSpecError(ValueError):
    """A display-rate setting is invalid; the message says which entry and why."""


def is_tick_stream(t: Topic) -> bool:
    """True for the streams published every tick (1 kHz): those are decimated for display.

    /clock ticks too in lockstep.

    Parameters
    ----------
    t : Topic
        A topic of ahis_common.topics.

    Returns
    -------
    bool
        ``t.tick_stream``, or True for the ``clock`` topic.
    """
    return t.tick_stream or t.key == "clock"


class Decimator:
    """Keeps the first sample at or after each grid point ``k / rate_hz`` (sample time).

    Parameters
    ----------
    rate_hz : float or None
        Display rate [Hz] in sample time; None keeps every sample.
    """

    def __init__(self, rate_hz: float | None) -> None:
        if rate_hz is not None and not (math.isfinite(rate_hz) and rate_hz > 0):
            raise RateSpecError(f"display rate must be a positive number of Hz, got {rate_hz!r}")
        self.rate_hz = rate_hz
        self.period_ns = None if rate_hz is None else max(1, round(1e9 / rate_hz))
        self._next_ns: int | None = None
        self.kept = 0
        self.seen = 0

    def keep(self, stamp_ns: int) -> bool:
        """Whether the sample stamped ``stamp_ns`` [ns] goes to the display channel.

        Parameters
        ----------
        stamp_ns : int
            Sample time (``header.stamp``) [ns]. A stamp more than two periods before the next grid
            point (a clock reset) starts a new grid there.

        Returns
        -------
        bool
            True if the sample is kept (always True when ``rate_hz`` is None).
        """
        self.seen += 1
        p = self.period_ns
        if p is None:
            self.kept += 1
            return True
        nxt = self._next_ns
        # a stamp before the previous grid point: the clock was reset (graph restarted,
        # new lockstep run at t = 0); start a new grid there instead of going silent
        if nxt is None or stamp_ns >= nxt or stamp_ns < nxt - 2 * p:
            self._next_ns = (stamp_ns // p + 1) * p
            self.kept += 1
            return True
        return False


@dataclass(frozen=True)
class RatePlan:
    """Display rate [Hz] of every topic offered (None = every sample)."""

    rates: dict[str, float | None]

    def rate(self, topic_name: str) -> float | None:
        """Display rate of one topic.

        Parameters
        ----------
        topic_name : str
            ROS name of the topic (a key of ``rates``; KeyError otherwise).

        Returns
        -------
        float or None
            Rate [Hz], or None for every sample.
        """
        return self.rates[topic_name]


def parse_rate(text: str, where: str) -> float | None:
    """One rate value: a number of Hz in (0, 1000], or ``full``.

    Parameters
    ----------
    text : str
        The value, a number of Hz or ``full`` (case-insensitive); surrounding blanks are ignored.
    where : str
        What the value belongs to, for the error message.

    Returns
    -------
    float or None
        The rate [Hz], or None for ``full`` (every sample).

    Raises
    ------
    RateSpecError
        If ``text`` is not a number or ``full``, or the rate is outside (0, MAX_DISPLAY_RATE_HZ] Hz.
    """
    value = text.strip()
    if value.lower() == FULL_RATE:
        return None
    try:
        hz = float(value)
    except ValueError:
        raise RateSpecError(f"{where}: rate {value!r} is not a number of Hz or '{FULL_RATE}'") from None
    if not (math.isfinite(hz) and 0 < hz <= MAX_DISPLAY_RATE_HZ):
        raise RateSpecError(f"{where}: rate {value!r} must be in (0, {MAX_DISPLAY_RATE_HZ:g}] Hz "
                            f"(or '{FULL_RATE}' for every sample)")
    return hz


def rate_plan(display_rate_hz: float | str, topic_rates: str = "") -> RatePlan:
    """The display rate of every topic of ahis_common.topics.

    Parameters
    ----------
    display_rate_hz : float or str
        Rate [Hz] of every 1 kHz stream (``is_tick_stream``); ``full`` for no decimation.
        Slower topics (status, progress, markers) are forwarded as published.
    topic_rates : str
        Per-topic overrides, ``"/sensors/pressure=50,/rig/adc=full"`` (ROS names or
        ahis_common.topics keys); an override also applies to a slow topic.

    Returns
    -------
    RatePlan
        Rate [Hz] (None = every sample) of every topic, keyed by ROS name.

    Raises
    ------
    RateSpecError
        On an unknown topic, a malformed entry or a rate outside (0, 1000] Hz.
    """
    default = parse_rate(str(display_rate_hz), "display_rate_hz")
    rates: dict[str, float | None] = {t.name: (default if is_tick_stream(t) else None) for t in TOPICS.values()}
    for entry in (e.strip() for e in topic_rates.split(",")):
        if not entry:
            continue
        name, sep, value = entry.partition("=")
        if not sep or not name.strip():
            raise RateSpecError(f"topic_rates entry {entry!r}: expected TOPIC=HZ (e.g. /sensors/lvdt=200)")
        key = name.strip()
        try:
            t = by_name(key) if key.startswith("/") else TOPICS[key]
        except KeyError:
            raise RateSpecError(f"topic_rates entry {entry!r}: unknown topic {key!r}; known: "
                                f"{', '.join(t.name for t in TOPICS.values())}") from None
        rates[t.name] = parse_rate(value, f"topic_rates entry {entry!r}")
    return RatePlan(rates)
