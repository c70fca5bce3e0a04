"""The live_view node on the emulated graph, seen by a Foxglove-protocol WebSocket client.

Real processes in a leased domain: the plant in lockstep (waiting for the roll
actuator, so sample time advances exactly 1 ms per tick however loaded the
machine is), the LVDT and pressure sensor nodes, the roll actuator and the
live view. The client is the ``websockets`` package speaking ``foxglove.sdk.v1``;
it decodes each message with mcap_ros2's decoder built from the schema text the
server advertised (as the Foxglove app does), and the test's own rclpy
subscription records what the graph published.
"""
from __future__ import annotations

import asyncio
import json
import struct
import threading
import time

import pytest

from ahis_bringup.graph import LIVE_VIEW
from ahis_common.ros import subscription, wait_for
from ahis_common.topics import topic

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.solo]
SUBPROTOCOL = "foxglove.sdk.v1"
DISPLAY_HZ = 100.0
PRESSURE_HZ = 25.0


class FoxgloveClient:
    """Subscribes to channels by topic name in a background thread; keeps (log time, decoded message)."""

    def __init__(self, url: str, topics: list[str]) -> None:
        self.url, self.topics = url, topics
        self.received: dict[str, list[tuple[int, object]]] = {t: [] for t in topics}
        self.advertised: dict[str, dict] = {}
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            asyncio.run(self._session())
        except BaseException as exc:  # noqa: BLE001 - reported by the test
            self.error = exc

    async def _session(self) -> None:
        from mcap_ros2._dynamic import generate_dynamic
        from websockets.asyncio.client import connect
        async with connect(self.url, subprotocols=[SUBPROTOCOL], compression=None, max_size=None) as ws:
            subs: dict[int, tuple[str, object]] = {}
            while not self._stop.is_set():
                try:
                    frame = await asyncio.wait_for(ws.recv(), 0.2)
                except asyncio.TimeoutError:
                    continue
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg["op"] == "advertise":
                        wanted = []
                        for ch in msg["channels"]:
                            self.advertised[ch["topic"]] = ch
                            if ch["topic"] in self.topics:
                                decode = generate_dynamic(ch["schemaName"], ch["schema"])[ch["schemaName"]]
                                subs[len(subs) + 1] = (ch["topic"], decode)
                                wanted.append({"id": len(subs), "channelId": ch["id"]})
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": wanted}))
                    continue
                op, sub_id, log_time = struct.unpack_from("<BIQ", frame)
                if op == 1 and sub_id in subs:
                    name, decode = subs[sub_id]
                    self.received[name].append((log_time, decode(frame[13:])))

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=10)


def test_foxglove_client_receives_the_published_roll_angle_at_the_display_rate(launcher, ros_node, tmp_path):
    launcher.node("plant", clock_mode="lockstep", lockstep_wait_for="[disturbance_command]")
    for name in ("lvdt_sensor", "pressure_sensor", "roll_actuator"):
        launcher.node(name)
    url_file = tmp_path / "live.json"
    launcher.start(LIVE_VIEW.name, LIVE_VIEW.argv({"port": 0, "url_file": str(url_file),
                                                   "display_rate_hz": DISPLAY_HZ,
                                                   "topic_rates": f"/sensors/pressure={PRESSURE_HZ:g}",
                                                   # polls at 5x the display rate: exact display rates up to
                                                   # 5x real time of the lockstep plant (the default 2x is
                                                   # exceeded by a lockstep graph on a quiet machine)
                                                   "poll_rate_hz": 5.0 * DISPLAY_HZ}))
    launcher.wait_ready()
    assert wait_for(url_file.exists, 60), launcher.logs()
    urls = json.loads(url_file.read_text())
    assert urls["websocket"].startswith("ws://127.0.0.1:")

    published: dict[int, float] = {}
    subscription(ros_node, "lvdt", lambda m: published.__setitem__(int(m.sequence), m.roll_angle_rad), drain=1000)
    lvdt, full, pressure = "/sensors/lvdt", "/sensors/lvdt/full_rate", "/sensors/pressure"
    client = FoxgloveClient(urls["websocket"], [lvdt, full, pressure])
    try:
        # at least 3 s of sample time on the display channel (the lockstep speed decides how long that takes)
        assert wait_for(lambda: len(client.received[lvdt]) >= 3 * DISPLAY_HZ or client.error is not None,
                        240, node=ros_node), (client.error, {k: len(v) for k, v in client.received.items()},
                                              launcher.logs())
        wait_for(lambda: False, 1.0, node=ros_node)          # what is in flight to the test's own subscription
    finally:
        client.stop()
    assert client.error is None, client.error

    ch = client.advertised[lvdt]
    assert (ch["encoding"], ch["schemaEncoding"], ch["schemaName"]) == ("cdr", "ros2msg", topic("lvdt").type_name)
    got = client.received[lvdt]
    # decoded values are what the graph published, to the bit: the live view forwards the CDR bytes
    matched = [(m.sequence, m.roll_angle_rad) for _t, m in got if m.sequence in published]
    assert len(matched) >= 0.95 * len(got), f"only {len(matched)} of {len(got)} received sequences seen published"
    assert all(roll == published[seq] for seq, roll in matched)
    assert any(roll != 0.0 for _s, roll in matched), "sensor noise makes the roll angle non-zero"
    assert all(t == m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for t, m in got)

    # display rate, in sample time (lockstep stamps are k·1 ms, so this does not depend on the machine's
    # speed): one sample per 10 ms grid cell; ±2 % covers the first and last cells of the span
    def rate(samples) -> float:
        stamps = [t for t, _m in samples]
        return (len(stamps) - 1) / ((stamps[-1] - stamps[0]) * 1e-9)
    assert rate(got) == pytest.approx(DISPLAY_HZ, rel=0.02)
    # pressure has no full-rate client here, so it is read as a tap (the latest sample, polled): a poll
    # that comes later than one grid cell loses that cell (by design: display samples may drop). So: never
    # two samples in one 1/PRESSURE_HZ cell (nothing above the asked rate) and at least half the cells
    # (a poll thread stalled by other load loses cells; a broken decimator gives 0 or 40x)
    cell_ns = round(1e9 / PRESSURE_HZ)
    cells = [t // cell_ns for t, _m in client.received[pressure]]
    assert all(b > a for a, b in zip(cells, cells[1:])), "two pressure samples in one display cell"
    assert 0.5 * PRESSURE_HZ <= rate(client.received[pressure]) <= PRESSURE_HZ * 1.05
    # the full-rate channel has every tick the observer's best-effort reader got: on this shared
    # machine it may lose a few (that is the design: display samples drop, loop samples never),
    # so ≥ 90 % of the ticks in its span, and about 1000/100 = 10 times the display channel's samples
    seqs = [m.sequence for _t, m in client.received[full]]
    assert len(seqs) > 100
    assert len(set(seqs)) >= 0.9 * (max(seqs) - min(seqs) + 1)
    assert rate(client.received[full]) == pytest.approx(1000.0, rel=0.1)
