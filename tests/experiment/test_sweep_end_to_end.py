"""End to end: a lockstep sweep on the emulated plant, recorded, opened by independent readers.

Runs the real plant in lockstep, sensors, roll actuator, the compensator (passive: it answers
every LVDT reading with a zero command, so the plant's wait for the motor command keeps the LVDT
sensor in step, as in the emulated graph), recorder and sweep manager. Skipped until the plant's
nodes are installed (branch plant).
"""
from __future__ import annotations

import time

import numpy as np
import pytest

from ahis_bringup.graph import available, graph
from ahis_common.ros import call_service
from ahis_common.topics import service
from ahis_sysid import bag as bagcore
from timeouts import SERVICE_CALL_S

pytestmark = [pytest.mark.ros, pytest.mark.slow]
NEED = ("plant", "lvdt_sensor", "pressure_sensor", "roll_actuator", "compensator", "recorder", "sweep_manager")


def _installed():
    return {s.name for s in available(graph("emulated"))}


@pytest.mark.skipif(not set(NEED) <= _installed(), reason="emulated plant nodes not installed yet (branch plant)")
def test_lockstep_sweep_on_the_emulated_plant_is_recorded_and_marked(launcher, ros_node, tmp_path):
    launcher.node("plant", clock_mode="lockstep")       # waits for both commands (plant.yaml)
    for name in ("lvdt_sensor", "pressure_sensor", "roll_actuator", "compensator"):
        launcher.node(name)
    launcher.node("recorder", bag_root=str(tmp_path))
    launcher.node("sweep_manager")
    launcher.wait_ready(NEED)

    freqs = [1.0, 2.1, 4.0]
    req = service("sweep_start")[1].Request(frequencies_hz=freqs, amplitude=50.0, settle_time_s=1.0,
                                            settle_cycles=2, record_periods=3, run_name="e2e")
    deadline = time.monotonic() + 90
    while True:
        resp = call_service(ros_node, "sweep_start", req, timeout_s=SERVICE_CALL_S)
        if resp.accepted or "AdcFrames" not in resp.message or time.monotonic() > deadline:
            break
        time.sleep(0.5)
    assert resp.accepted, resp.message
    deadline = time.monotonic() + 600
    while True:
        p = call_service(ros_node, "sweep_status", service("sweep_status")[1].Request(), timeout_s=SERVICE_CALL_S).progress
        if p.state in ("done", "aborted", "failed"):
            break
        assert time.monotonic() < deadline, "sweep did not end"
        time.sleep(0.5)
    assert p.state == "done", p.message

    bag_dir = tmp_path / "e2e"
    meta = bagcore.read_metadata(bag_dir)
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Reader
    with Reader(bag_dir) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == counts
    seen: dict[str, int] = {}
    roll: dict[int, float] = {}
    dist: dict[int, float] = {}
    with AnyReader([bag_dir]) as reader:
        for conn, _ts, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)       # every message, from the embedded definitions
            seen[conn.topic] = seen.get(conn.topic, 0) + 1
            if conn.topic == "/sensors/lvdt":
                roll[int(msg.sequence)] = msg.roll_angle_rad
            elif conn.topic == "/rig/disturbance_command":
                dist[int(msg.sequence)] = msg.roll_moment_nm
    assert seen == {k: v for k, v in counts.items() if v}
    # what the plant and the roll actuator published is recorded without a gap (lockstep: every tick)
    assert len(dist) == max(dist) - min(dist) + 1
    from mcap.reader import make_reader
    with open(bag_dir / "e2e_0.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    assert sum(summary.statistics.channel_message_counts.values()) == meta["message_count"]

    markers = bagcore.read_step_markers(bag_dir)
    assert len(markers) == len(freqs)
    for mk, f in zip(markers, freqs):
        assert abs(mk.frequency_hz - f) <= 0.01 * f
        seqs = range(mk.first_sequence, mk.first_sequence + mk.sample_count)
        # the roll actuator's command over the window: a steady sine of exactly `periods` periods
        # (the sweep manager's start ticks and the roll actuator's agree); 1e-6: float rounding
        w = np.array([dist[k] for k in seqs])                 # lockstep: no sample lost
        ws = np.abs(np.fft.rfft(w))
        assert np.argmax(ws) == mk.periods
        assert np.delete(ws, mk.periods).max() < 1e-6 * ws[mk.periods]
        assert ws[mk.periods] * 2 / len(w) == pytest.approx(50.0, rel=1e-6)
        # the measured roll responds at the excitation line, well above the noise floor (the 3-period
        # windows also hold the slow transient in bins 1-2, so the line need not be the maximum)
        # LVDT reading k is answered by motor command k, which the plant awaits before tick k+1, so a
        # reading can go missing only after a missed lockstep deadline (lockstep_timeout_s, a stall of
        # half a second); up to 20 % missing is tolerated and interpolated for the spectrum.
        have = [k for k in seqs if k in roll]
        assert len(have) >= 0.8 * len(seqs), f"{len(seqs) - len(have)} LVDT samples missing"
        y = np.interp(np.array(seqs), np.array(have), np.array([roll[k] for k in have]))
        spec = np.abs(np.fft.rfft(y - y.mean()))
        assert spec[mk.periods] > 5 * np.median(spec)
