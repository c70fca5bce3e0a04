"""Device sample time → host clock, for AdcFrame.header.stamp (ARCHITECTURE.md: stamp = sample time)."""
from __future__ import annotations

from ahis_rig_bridge.core import framing as fr


class DeviceClock:
    """Device sample time (µs counter, wraps at 2³²) → host wall-clock nanoseconds.

    stamp = anchor + t_device, anchored at the first frame; re-anchored to the
    host clock when the device time runs ahead of the host (the first frame
    came late: the anchor settles on the fastest delivery) or has fallen behind
    by more than ``resync_s`` for DRIFT_HOLD_S on end (crystal drift, ~50 ppm,
    grows that slowly; a host that read late for a while is not drift, and its
    frames keep their sample times). Stamps stay strictly increasing across a
    re-anchoring, so consumers may rely on their order.
    """

    DRIFT_HOLD_S = 1.0
    """How long every frame must lag more than ``resync_s`` before the anchor moves later [s]."""

    def __init__(self, resync_s: float):
        self.resync_ns = int(resync_s * 1e9)
        self.resyncs = 0
        self.reset()

    def reset(self) -> None:
        """Forget the anchor, the wrap count and the last stamps (a new link); ``resyncs`` is kept."""
        self.anchor_ns: int | None = None
        self._last_us: int | None = None
        self._epoch = 0
        self._last = {"device": -1, "host": -1}     # each time base keeps its own order
        self._behind_since_ns: int | None = None      # host time of the first frame of a lagging run

    def device_ns(self, device_us: int) -> int:
        """The device's own time (unwrapped µs counter) in ns, strictly increasing.

        Parameters
        ----------
        device_us : int
            The frame's device timestamp [µs] (u32 counter, wraps at 2³²).

        Returns
        -------
        int
            Unwrapped device time [ns]; the last stamp + 1 ns when it would not exceed it.
        """
        self._unwrap(device_us)
        return self._after_last("device", (self._epoch * fr.SEQUENCE_MODULUS + device_us) * 1000)

    def _after_last(self, base: str, stamp: int) -> int:
        """``stamp``, or the last stamp of ``base`` + 1 ns when it would not exceed it."""
        last = self._last[base]
        if stamp <= last:
            stamp = last + 1
        self._last[base] = stamp
        return stamp

    def _unwrap(self, device_us: int) -> None:
        if self._last_us is not None and device_us < self._last_us and self._last_us - device_us > (1 << 31):
            self._epoch += 1
        self._last_us = device_us

    def stamp_ns(self, device_us: int, host_ns: int) -> int:
        """Host wall-clock stamp of the sample the device took at ``device_us``.

        Anchors at the first call; re-anchors to ``host_ns`` (counted in ``resyncs``) when the
        stamp would lie after ``host_ns``, or when it has lain more than ``resync_s`` before it
        for every frame of the last DRIFT_HOLD_S.

        Parameters
        ----------
        device_us : int
            The frame's device timestamp [µs] (u32 counter, wraps at 2³²).
        host_ns : int
            Host wall-clock time by which the device had taken the sample [ns]: when the frame
            was read (for frames read together, :meth:`stamps_ns` gives each its own).

        Returns
        -------
        int
            The sample's stamp on the host clock [ns], strictly greater than the previous stamp.
        """
        self._unwrap(device_us)
        t_ns = (self._epoch * fr.SEQUENCE_MODULUS + device_us) * 1000
        if self.anchor_ns is None:
            self.anchor_ns = host_ns - t_ns
        stamp = self.anchor_ns + t_ns
        behind = host_ns - stamp > self.resync_ns
        if not behind:
            self._behind_since_ns = None
        elif self._behind_since_ns is None:
            self._behind_since_ns = host_ns
        if stamp > host_ns or (behind and host_ns - self._behind_since_ns >= self.DRIFT_HOLD_S * 1e9):
            self.resyncs += 1
            self.anchor_ns = host_ns - t_ns
            stamp = host_ns
            self._behind_since_ns = None
        return self._after_last("host", stamp)

    def stamps_ns(self, device_us: list[int], host_ns: int) -> list[int]:
        """Host stamps of frames read together at ``host_ns``, oldest first.

        The newest frame was sampled by ``host_ns``, and each older one by ``host_ns`` minus its
        device-time distance to the newest: that bound, not the read time itself, is what each
        frame is stamped against, so frames that queued up while the host was late keep their
        sample spacing instead of all looking just sampled.

        Parameters
        ----------
        device_us : list of int
            The frames' device timestamps [µs] (u32 counter, wraps at 2³²), oldest first.
        host_ns : int
            Host wall-clock time when the frames were read [ns].

        Returns
        -------
        list of int
            One stamp per frame [ns], as :meth:`stamp_ns` gives it.
        """
        if not device_us:
            return []
        newest = device_us[-1]
        return [self.stamp_ns(t, host_ns - ((newest - t) % fr.SEQUENCE_MODULUS) * 1000) for t in device_us]
