"""``ahis replay``: a replayed bag, re-recorded by a subscriber, gives the same FRF table."""
from __future__ import annotations

import time
from pathlib import Path

import pytest
from numpy.testing import assert_array_equal

from ahis_sysid.bag import BagReader
from ahis_sysid.core.identify import identify_bag
from ahis_sysid.core.synthetic_bag import StepSpec, TopicSpec, simulate_stepped_sine, write_bag, write_run_bag

pytestmark = pytest.mark.ros
REPO = Path(__file__).resolve().parents[2]
IN = "/rig/disturbance_command.roll_moment_nm"
OUT = "/sensors/lvdt.roll_angle_rad"
KEYS = ("/sensors/lvdt", "/rig/disturbance_command", "/experiment/step_marker", "/experiment/progress")


def test_replayed_bag_rerecorded_gives_the_same_frf_table(ros_node, launcher, tmp_path):
    import rclpy
    from ahis_common.ros import qos_profile
    from ahis_common.topics import by_name

    run = simulate_stepped_sine([-97.64, 1.063e4], [1, 1.547, 176.7],
                                [StepSpec(f, 2, 0.5, 800.0) for f in (2.0, 4.0, 5.0)],
                                input_scale=1e-3, output_scale=1e3, noise_std=2e-5)
    bag = write_run_bag(tmp_path / "original", run)
    original = BagReader(bag, KEYS)
    expected = {t: original.channels[t].count for t in KEYS}

    received: dict[str, list[tuple[int, bytes]]] = {t: [] for t in KEYS}
    # the topics' QoS, with a deep reader history: the DDS layer queues what this (slow, Python)
    # test process has not taken yet, so a burst is not dropped by keep-last
    subs = []
    for t in KEYS:
        q = qos_profile(by_name(t).qos)
        q.depth = 20000
        subs.append(ros_node.create_subscription(
            by_name(t).msg_class, t, (lambda topic: lambda data: received[topic].append((time.time_ns(), data)))(t),
            q, raw=True))
    try:
        proc = launcher.start("replay", [str(REPO / "bin" / "ahis"), "replay", str(bag), "--rate", "1",
                                         "--wait-for-subscribers", "60"])
        deadline = time.monotonic() + 180
        last_change, last_total = time.monotonic(), -1
        while time.monotonic() < deadline:
            rclpy.spin_once(ros_node, timeout_sec=0.05)
            total = sum(len(v) for v in received.values())
            if total != last_total:
                last_change, last_total = time.monotonic(), total
            if all(len(received[t]) >= expected[t] for t in KEYS):
                break
            if not proc.alive() and time.monotonic() - last_change > 10.0:
                break   # replay finished and nothing more arrives
        assert {t: len(v) for t, v in received.items()} == expected, launcher.logs()
    finally:
        for s in subs:
            ros_node.destroy_subscription(s)

    topics = list(KEYS)
    specs = [TopicSpec(t, original.channels[t].type_name) for t in topics]
    msgs = sorted(((topics.index(t), ts, data) for t in topics for ts, data in received[t]), key=lambda m: m[1])
    rerecorded = write_bag(tmp_path / "rerecorded", specs, msgs)

    a = identify_bag(bag, IN, OUT).table
    b = identify_bag(rerecorded, IN, OUT).table
    assert_array_equal(a.freq_hz, b.freq_hz)        # same bytes, same windows: identical numbers
    assert_array_equal(a.response, b.response)
    assert_array_equal(a.std_magnitude_db, b.std_magnitude_db)


def test_replay_with_clock_ticks_the_bags_log_time_across_its_whole_span_between_sparse_messages(
        ros_node, launcher, tmp_path):
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from ahis_common.ros import qos_profile
    from ahis_common.topics import by_name

    run = simulate_stepped_sine([-97.64, 1.063e4], [1, 1.547, 176.7],
                                [StepSpec(f, 2, 0.5, 800.0) for f in (2.0, 4.0, 5.0)],
                                input_scale=1e-3, output_scale=1e3, noise_std=2e-5)
    bag = write_run_bag(tmp_path / "original", run)
    log_times = [t for _ch, t, _d in BagReader(bag).messages()]
    marker = "/experiment/step_marker"      # only the sparse markers are replayed: the clock must tick on its own
    markers = [t for ch, t, _d in BagReader(bag, [marker]).messages()]
    clocks: list[int] = []
    got_markers: list[bytes] = []
    subs = [ros_node.create_subscription(Clock, "/clock", lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec),
                                         QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)),
            ros_node.create_subscription(by_name(marker).msg_class, marker, got_markers.append,
                                         qos_profile(by_name(marker).qos), raw=True)]
    try:
        proc = launcher.start("replay", [str(REPO / "bin" / "ahis"), "replay", str(bag), "--rate", "4", "--clock",
                                         "--topics", marker, "--wait-for-subscribers", "60"])
        deadline = time.monotonic() + 180
        while proc.alive() and time.monotonic() < deadline:
            rclpy.spin_once(ros_node, timeout_sec=0.05)
        for _ in range(20):
            rclpy.spin_once(ros_node, timeout_sec=0.05)
        assert proc.popen.returncode == 0, launcher.logs()
    finally:
        for s in subs:
            ros_node.destroy_subscription(s)
    assert len(got_markers) == len(markers), launcher.logs()
    assert clocks, launcher.logs()
    span = markers[-1] - markers[0]
    assert span > 0.5 * (log_times[-1] - log_times[0])      # the markers bracket the run: a long clock span
    # bag time, not wall time, every 10 ms of it from the first replayed message to the last
    # (best effort: a sample may drop on the way; 10 % allowed, a per-message clock gives ~1 %)
    assert all(b >= a for a, b in zip(clocks, clocks[1:])), "the clock went backwards"
    assert min(clocks) >= markers[0] and max(clocks) <= markers[-1]
    assert max(clocks) - min(clocks) >= span - 50_000_000
    assert 0.9 * span / 10_000_000 <= len(clocks) <= span / 10_000_000 + 2
