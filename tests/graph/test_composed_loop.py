"""The rig loop in real time in the default (composed) layout: nothing lost, next to nothing missed (issue 14).

- A few seconds of the real-time loop recorded by the recorder (its own process): every
  1 kHz stream in the bag has every sequence number of the span it covers (a sample-gap
  test: a skipped tick or a dropped sample shows as a gap; no timing is asserted).
- LQG moderate armed on the real-time emulated graph for 30 s, no disturbance, then with a
  roll-moment sine at the twin's resonance: the compensator stays armed, the safety monitor
  never trips, the differential pressure stays below the monitor's warning level (80 % of
  the RIG.md §6 limit) and the compensator misses fewer than MAX_MISSED_FRACTION of the samples.
- Outside readers joining and leaving the armed loop, one after another: no trip, armed
  throughout; the loop process and the monitor listen and send on 127.0.0.1 only, without
  shared memory (``ahis_common.ros.use_loopback_udp``, which the recorder takes too).
"""
from __future__ import annotations

import os
import signal
import sys
import time

import numpy as np
import pytest
import rclpy
import yaml

from ahis_bringup.bench import STREAMS, bag_sample_counts
from ahis_bringup.graph import DEFAULT_LAYOUT
from ahis_common import limits as L
from ahis_common.paths import config_dir
from ahis_common.ros import call_service, subscription
from ahis_common.topics import service
from conftest import HELPERS
from harness import arm_compensator, wait_until

pytestmark = [pytest.mark.ros, pytest.mark.solo]
pytest.importorskip("ahis_plant_sim.nodes.plant")
pytest.importorskip("ahis_lqg.nodes.compensator")

LOOP = ("plant", "lvdt_sensor", "pressure_sensor", "roll_actuator", "compensator")
F_RES_HZ = 2.1        # the identified twin's roll resonance (RIG.md §8)
ARMED_S = 30.0
MAX_MISSED_FRACTION = 0.001
"""Issue 14's goal for the real-time loop (< 0.1 % of samples missed): a shared 2-core machine that
deschedules the loop process now and then costs a few samples in 30 000, which is not a fault of
the loop; the separate layout misses ~3 %."""


def _spin(node, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.02)


def test_composed_realtime_loop_records_every_sample(launcher, ros_node, tmp_path):
    procs = launcher.graph(LOOP + ("recorder",), "composed",
                           overrides={"plant": {"clock_mode": "realtime"}, "recorder": {"bag_root": str(tmp_path)}})
    assert procs["plant"] is procs["lvdt_sensor"]
    launcher.wait_ready(list(LOOP) + ["recorder"])
    # at the default receive buffer the recorder lost datagrams and its bag ended seconds short
    assert _udp_addresses(_pids(launcher)["recorder"]) == {"127.0.0.1"}, "the recorder is not on the loopback transport"
    req = service("record_start")[1].Request(name="composed_gaps")
    deadline = time.monotonic() + 60
    while True:
        r = call_service(ros_node, "record_start", req, timeout_s=60)
        if r.success or time.monotonic() > deadline:
            break
        _spin(ros_node, 0.5)
    assert r.success, r.message
    _spin(ros_node, 4.0)
    stop = call_service(ros_node, "record_stop", service("record_stop")[1].Request(), timeout_s=60)
    assert stop.success, stop.message
    counts = bag_sample_counts(stop.bag_path or r.bag_path)
    skipped = counts.skipped_ticks
    print("\n" + ", ".join(f"{k}: {rec}/{exp}" for k, (rec, exp) in counts.streams.items()))
    for name in STREAMS:
        recorded, expected = counts.streams[name]
        assert expected > 3000, f"{name}: only {expected} samples in 4 s"
        # a frame the plant skipped (a tick stall past MAX_CATCH_UP_TICKS) fails the test as a lost one does
        assert recorded == expected, (f"{name}: {expected - recorded} of {expected} samples missing; "
                                      f"the plant skipped {skipped} frames (PlantTruth.skipped_ticks)")


def test_a_stalled_realtime_plant_reports_the_frames_it_skipped_in_its_truth(launcher, ros_node):
    """A bag tells a skip from a loss: PlantTruth.skipped_ticks grows by exactly the frames the
    sequence jumps over. The stall is forced (SIGSTOP 0.5 s ≫ MAX_CATCH_UP_TICKS periods)."""
    plant = launcher.node("plant", clock_mode="realtime")
    launcher.wait_ready(["plant"])
    seen: list[tuple[int, int]] = []
    subscription(ros_node, "truth", lambda m: seen.append((int(m.sequence), int(m.skipped_ticks))))

    def spin_until(count: int) -> None:
        deadline = time.monotonic() + 60
        while len(seen) < count:
            assert time.monotonic() < deadline, f"{len(seen)} PlantTruth messages, waited for {count}"
            rclpy.spin_once(ros_node, timeout_sec=0.05)
    spin_until(300)
    os.kill(plant.pid, signal.SIGSTOP)
    time.sleep(0.5)
    os.kill(plant.pid, signal.SIGCONT)
    spin_until(len(seen) + 1500)
    seqs = np.array([q for q, _ in seen])
    steps = np.diff(seqs)
    assert steps.min() >= 1, "a frame came twice or out of order"
    jumped = int((steps - 1).sum())
    assert seen[-1][1] - seen[0][1] == jumped, (seen[0], seen[-1], jumped)
    assert jumped >= 300, f"the 0.5 s stall skipped only {jumped} frames"


@pytest.fixture
def armed_rig(launcher, ros_node):
    """The real-time emulated graph (default layout) with the safety monitor, LQG moderate armed."""
    names = LOOP + ("safety_monitor",)
    launcher.graph(names, DEFAULT_LAYOUT, overrides={"plant": {"clock_mode": "realtime"}})
    launcher.wait_ready(list(names))
    seen = {"dp_peak": 0.0, "pressure": 0, "tripped": None, "disarmed": 0}
    status: list = []

    def on_pressure(m) -> None:
        seen["pressure"] += 1
        seen["dp_peak"] = max(seen["dp_peak"], abs(m.differential_pa))

    def on_safety(m) -> None:
        if m.tripped and seen["tripped"] is None:
            seen["tripped"] = m.trip_reason

    def on_status(m) -> None:
        status.append(m)

    subs = [subscription(ros_node, "pressure", on_pressure), subscription(ros_node, "safety_status", on_safety),
            subscription(ros_node, "controller_status", on_status)]
    spin = lambda: rclpy.spin_once(ros_node, timeout_sec=0.02)  # noqa: E731
    wait_until(lambda: status and status[-1].last_sequence > 500 and seen["pressure"] > 500, 90, spin,
               "readings at the compensator and the pressure stream")
    r = call_service(ros_node, "set_mode", service("set_mode")[1].Request(mode="lqg", preset="moderate"), timeout_s=60)
    assert r.success, r.message
    r = arm_compensator(ros_node)
    assert r.success, r.message
    wait_until(lambda: status[-1].armed, 30, spin, "the armed status")
    seen["dp_peak"] = 0.0
    yield status, seen
    for s in subs:
        ros_node.destroy_subscription(s)


def _hold_armed(ros_node, status, seen, seconds: float) -> None:
    first = status[-1]
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(ros_node, timeout_sec=0.02)
        assert seen["tripped"] is None, f"safety tripped after {seconds - (end - time.monotonic()):.1f} s: {seen['tripped']}"
    window = [s for s in status if s.last_sequence > first.last_sequence]
    last = window[-1]
    warn = L.WARN_FRACTION * L.limit_value("differential_pressure")
    print(f"\n{seconds:g} s armed: {last.last_sequence - first.last_sequence} ticks, missed "
          f"{last.missed_samples - first.missed_samples}, peak |Δp| {seen['dp_peak'] / 1e5:.2f} bar "
          f"(warning {warn / 1e5:.1f} bar), latency p50 {np.median([s.latency_s for s in window]) * 1e6:.0f} µs")
    assert all(s.armed for s in window), "disarmed during the run"
    assert last.last_sequence - first.last_sequence > 0.9 * seconds * 1000
    assert seen["dp_peak"] < warn, f"|Δp| reached {seen['dp_peak'] / 1e5:.2f} bar"
    ticks, missed = last.last_sequence - first.last_sequence, last.missed_samples - first.missed_samples
    assert missed <= MAX_MISSED_FRACTION * ticks, f"{missed} of {ticks} samples missed"


def test_lqg_moderate_armed_idle_rig_stays_armed_quiet_and_complete_for_30_s(armed_rig, ros_node):
    status, seen = armed_rig
    _hold_armed(ros_node, status, seen, ARMED_S)


def test_lqg_moderate_armed_with_a_resonant_roll_moment_stays_armed_for_30_s(armed_rig, ros_node):
    status, seen = armed_rig
    r = call_service(ros_node, "set_disturbance", service("set_disturbance")[1].Request(
        profile="sine", amplitude=30.0, frequency_hz=F_RES_HZ, ramp_s=1.0), timeout_s=30)
    assert r.success, r.message
    _hold_armed(ros_node, status, seen, ARMED_S)


def _pids(launcher) -> dict[str, int]:
    """Process id by node name of what ``launcher`` started; the rig-loop container as "loop"."""
    return {st.nodes[0] if len(st.nodes) == 1 else "loop": st.proc.pid for st in launcher.started}


def _udp_addresses(pid: int) -> set[str]:
    """Local IPv4 addresses of the UDP sockets process ``pid`` holds (from /proc)."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    addresses = set()
    with open("/proc/net/udp") as fh:
        next(fh)
        for line in fh:
            fields = line.split()
            if fields[9] in inodes:
                ip = bytes.fromhex(fields[1].split(":")[0])[::-1]   # little-endian hex
                addresses.add(".".join(str(b) for b in ip))
    return addresses


JOINS = 3
JOIN_HOLD_S = 3.0


def _fds_and_threads(pid: int) -> tuple[list[str], dict[int, tuple[int, int]]]:
    """Fast DDS shared-memory segments mapped by process ``pid``, and its threads' (policy, priority)."""
    with open(f"/proc/{pid}/maps") as fh:
        shared = [line.split()[-1] for line in fh if "/dev/shm/fastrtps_" in line or "/dev/shm/fastdds_" in line]
    threads = {}
    for tid in map(int, os.listdir(f"/proc/{pid}/task")):
        try:
            threads[tid] = (os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority)
        except ProcessLookupError:
            continue
    return shared, threads


def test_readers_joining_the_armed_loop_leave_it_armed_and_untripped(armed_rig, ros_node, launcher):
    """Two stalls made a joining reader trip the armed loop, about one join in three on this
    machine: (1) with shared memory, a writer's first write to a new reader's process opens that
    process's port in the writing thread (the tick thread; in the monitor, the thread that
    receives the streams), where Fast DDS's port check can sleep ~333 ms; (2) the tick thread
    waiting on a DDS thread of its own process that held a writer's lock at normal priority
    while the new reader's start-up had the CPU. So the loop and the monitor talk UDP on
    127.0.0.1 only, and every thread of the loop process is real-time. Three joins make a pass
    by luck unlikely; the monitor's stale-stream trip (100 ms) is the criterion, not a count of
    missed samples, which a 2-core machine starting a reader's Python can cost now and then."""
    status, seen = armed_rig
    pids = _pids(launcher)
    for name in ("loop", "safety_monitor"):
        addresses = _udp_addresses(pids[name])
        assert addresses == {"127.0.0.1"}, f"{name}: UDP sockets on {addresses}"
        shared, _ = _fds_and_threads(pids[name])
        assert not shared, f"{name} maps Fast DDS shared-memory segments: {shared[:2]}"
    _, threads = _fds_and_threads(pids["loop"])
    normal = [tid for tid, (pol, _p) in threads.items() if pol != os.SCHED_FIFO]
    assert not normal, f"loop process threads at normal scheduling: {normal} of {len(threads)}"
    plant_yaml = yaml.safe_load((config_dir("ahis_plant_sim") / "plant.yaml").read_text())["plant"]["ros__parameters"]
    assert max(p for _pol, p in threads.values()) == plant_yaml["tick_priority"]
    spin = f"tick thread: spin {plant_yaml['realtime_spin_s'] * 1e6:g} µs before each deadline"
    loop = next(st.proc for st in launcher.started if "plant" in st.nodes)
    assert spin in loop.output(), "the real-time tick thread spins as plant.yaml says"
    first = status[-1]
    for i in range(JOINS):
        reader = launcher.start(f"stream_reader_{i}", [sys.executable, str(HELPERS / "stream_reader.py")],
                                nodes=["stream_reader"])
        _spin(ros_node, JOIN_HOLD_S)
        assert reader.alive(), reader.output()
        reader.stop()
        _spin(ros_node, 1.0)
        assert seen["tripped"] is None, f"safety tripped at join {i + 1}: {seen['tripped']}"
    window = [s for s in status if s.last_sequence > first.last_sequence]
    assert all(s.armed for s in window), "disarmed while readers joined"
    print(f"\n{JOINS} joins: missed {window[-1].missed_samples - first.missed_samples} of "
          f"{window[-1].last_sequence - first.last_sequence} samples")
