"""The recorder node records every rig stream at 1 kHz without drops, and a killed one is repairable."""
from __future__ import annotations

import os
import signal
import sys
import time

import pytest

from ahis_bringup.graphcheck import wait_for_subscribers
from ahis_common.ros import call_service
from ahis_common.topics import recorded_topics, service, topic
from ahis_sysid import bag as bagcore

from conftest import HELPERS
from timeouts import DISCOVERY_S, SERVICE_CALL_S

pytestmark = pytest.mark.ros
STREAMS = ("adc", "motor_command", "disturbance_command", "truth", "lvdt", "pressure")


def _start_recorder(launcher, ros_node, root):
    proc = launcher.node("recorder", bag_root=str(root))
    launcher.wait_ready(["recorder"])
    for key in STREAMS:
        assert wait_for_subscribers(ros_node, topic(key).name, timeout_s=DISCOVERY_S), key
    return proc


def _record_start(ros_node, name):
    resp = call_service(ros_node, "record_start", service("record_start")[1].Request(name=name), timeout_s=SERVICE_CALL_S)
    assert resp.success, resp.message
    return resp


def _wait_exit(proc, timeout_s):
    deadline = time.monotonic() + timeout_s
    while proc.popen.poll() is None:
        assert time.monotonic() < deadline, f"{proc.name} still running"
        time.sleep(0.1)
    return proc.output()


def _sequences(bag_dir):
    from rosbags.highlevel import AnyReader
    seqs: dict[str, list[int]] = {}
    with AnyReader([bag_dir]) as reader:
        for conn, _ts, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            seqs.setdefault(conn.topic, []).append(int(getattr(msg, "sequence", -1)))
    return seqs


def test_every_stream_at_1khz_is_recorded_without_a_gap(launcher, ros_node, tmp_path):
    ticks = 5000  # 5 s at 1 kHz x 6 streams in the default suite; the 60 s run is benchmarks/recorder_zero_drops.py
    _start_recorder(launcher, ros_node, tmp_path)
    resp = _record_start(ros_node, "streams")
    assert resp.bag_path == str(tmp_path / "streams")
    # The helper publishes with a 5 s history: with topics.STREAM_QOS (depth 200 = 0.2 s) a sample the
    # transport drops under heavy machine load cannot be resent before Fast DDS's next heartbeat (~3 s)
    # and is lost at the publisher, not in the recorder; benchmarks/recorder_throughput.py shows both.
    from ahis_bringup.procs import start_process
    pub = start_process("rig_streams", [sys.executable, str(HELPERS / "rig_streams.py"), str(ticks), "1000",
                                        ",".join(STREAMS)], launcher.log_dir,
                        env=dict(launcher.env, RIG_STREAMS_DEPTH="5000"))
    launcher.procs.append(pub)   # stopped with the others at teardown
    out = _wait_exit(pub, 180)
    assert f"adc={ticks}" in out, out
    stop = call_service(ros_node, "record_stop", service("record_stop")[1].Request(), timeout_s=SERVICE_CALL_S)
    assert stop.success and stop.message_count == ticks * len(STREAMS), stop.message

    meta = bagcore.read_metadata(tmp_path / "streams")
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    seqs = _sequences(tmp_path / "streams")
    for key in STREAMS:
        name = topic(key).name
        assert seqs[name] == list(range(ticks)), f"{name}: gaps or duplicates"
        assert counts[name] == ticks
    assert set(counts) == {t.name for t in recorded_topics()}  # every recorded topic is in the bag


def test_an_existing_bag_name_is_refused_and_the_recorder_keeps_running(launcher, ros_node, tmp_path):
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "keep.txt").write_text("x")
    _start_recorder(launcher, ros_node, tmp_path)
    req = service("record_start")[1].Request(name="taken")
    resp = call_service(ros_node, "record_start", req, timeout_s=SERVICE_CALL_S)
    assert not resp.success and "never overwritten" in resp.message
    assert (tmp_path / "taken" / "keep.txt").read_text() == "x"
    bad = call_service(ros_node, "record_start", service("record_start")[1].Request(name="a/../b"), timeout_s=SERVICE_CALL_S)
    assert not bad.success and "bad bag name" in bad.message
    clock = call_service(ros_node, "record_start", service("record_start")[1].Request(name="c", topics=["/clock"]),
                         timeout_s=SERVICE_CALL_S)
    assert not clock.success and "not a recorded topic" in clock.message
    unknown = call_service(ros_node, "record_start", service("record_start")[1].Request(name="u", topics=["/nope"]),
                           timeout_s=SERVICE_CALL_S)
    assert not unknown.success and "unknown topic" in unknown.message
    ok = _record_start(ros_node, "fresh")
    # the same start again (a client whose first answer was lost) is answered as the first; another is refused
    again = _record_start(ros_node, "fresh")
    assert again.bag_path == ok.bag_path and "repeated" in again.message
    other = call_service(ros_node, "record_start", service("record_start")[1].Request(name="other"),
                         timeout_s=SERVICE_CALL_S)
    assert not other.success and "stop it first" in other.message and other.bag_path == ok.bag_path
    subset = call_service(ros_node, "record_start", service("record_start")[1].Request(name="fresh", topics=["/clock"]),
                          timeout_s=SERVICE_CALL_S)
    assert not subset.success and not (tmp_path / "other").exists()
    stop = call_service(ros_node, "record_stop", service("record_stop")[1].Request(), timeout_s=SERVICE_CALL_S)
    assert stop.success and stop.bag_path == ok.bag_path
    # the same stop again (a client whose first answer was lost) finds nothing open and names the bag closed
    again = call_service(ros_node, "record_stop", service("record_stop")[1].Request(), timeout_s=SERVICE_CALL_S)
    assert not again.success and "not recording" in again.message
    assert (again.bag_path, again.message_count) == (stop.bag_path, stop.message_count)


def test_sigterm_finalises_the_open_bag(launcher, ros_node, tmp_path):
    rec = _start_recorder(launcher, ros_node, tmp_path)
    _record_start(ros_node, "term")
    pub = launcher.python("rig_streams", HELPERS / "rig_streams.py", "500", "1000", "adc")
    _wait_exit(pub, 120)
    os.kill(rec.pid, signal.SIGTERM)
    _wait_exit(rec, 60)
    assert _sequences(tmp_path / "term")["/rig/adc"] == list(range(500))


def test_sigkill_mid_run_then_repair_gives_every_message_up_to_the_last_chunk(launcher, ros_node, tmp_path):
    rec = _start_recorder(launcher, ros_node, tmp_path)
    _record_start(ros_node, "killed")
    pub = launcher.python("rig_streams", HELPERS / "rig_streams.py", "3000", "1000", "adc,lvdt")
    _wait_exit(pub, 120)
    time.sleep(2.5)  # > flush_period_s (1 s): everything received is in complete chunks on disk
    os.kill(rec.pid, signal.SIGKILL)
    _wait_exit(rec, 30)
    bag_dir = tmp_path / "killed"
    assert not (bag_dir / "metadata.yaml").exists()
    report = bagcore.repair(bag_dir)
    assert report.counts["/rig/adc"] == 3000 and report.counts["/sensors/lvdt"] == 3000
    seqs = _sequences(bag_dir)
    assert seqs["/rig/adc"] == list(range(3000))


def test_samples_lost_to_a_recorder_that_fell_behind_are_reported_at_the_stop(launcher, ros_node, tmp_path):
    """A recorder stopped (SIGSTOP) longer than its socket's receive buffer and the writer's history
    hold loses samples; DDS says so, and the stop's answer names the topic with a count no larger
    than the bag's real gap."""
    from ahis_bringup.procs import start_process
    rec = _start_recorder(launcher, ros_node, tmp_path)
    _record_start(ros_node, "behind")
    # 5 kHz for 6 s; the writer keeps the last 40 ms. Stopped 3 s, the recorder owes ~15 000
    # datagrams, over twice what its 4 MB receive buffer held here (~6 500: 3 500 of 10 000 lost in 2 s)
    ticks, rate, depth = 30000, 5000, 200
    pub = start_process("rig_streams", [sys.executable, str(HELPERS / "rig_streams.py"), str(ticks), str(rate), "adc"],
                        launcher.log_dir, env=dict(launcher.env, RIG_STREAMS_DEPTH=str(depth)))
    launcher.procs.append(pub)
    import rclpy
    from ahis_common.ros import subscription
    seen = []
    probe = subscription(ros_node, "adc", seen.append)   # the stream flows: stop the recorder now
    try:
        deadline = time.monotonic() + 60
        while not seen:
            assert time.monotonic() < deadline and pub.alive(), pub.output()
            rclpy.spin_once(ros_node, timeout_sec=0.05)
    finally:
        ros_node.destroy_subscription(probe)
    os.kill(rec.pid, signal.SIGSTOP)
    try:
        time.sleep(3.0)
    finally:
        os.kill(rec.pid, signal.SIGCONT)
    out = _wait_exit(pub, 120)
    assert f"adc={ticks}" in out, out
    stop = call_service(ros_node, "record_stop", service("record_stop")[1].Request(), timeout_s=SERVICE_CALL_S)
    assert stop.success, stop.message
    seqs = _sequences(tmp_path / "behind")["/rig/adc"]
    missing = ticks - len(set(seqs))
    assert missing > 0, "the recorder lost nothing: the test did not make it fall behind"
    import re
    said = re.search(r"samples lost \(DDS's count, at least\): /rig/adc (\d+)", stop.message)
    assert said, stop.message
    assert 0 < int(said.group(1)) <= missing, (stop.message, missing)


def test_with_use_sim_time_the_log_times_follow_clock(launcher, ros_node, tmp_path):
    """``use_sim_time:=true``: log time = /clock at reception (ros2 bag record --use-sim-time), so a bag
    of an experiment in emulated time spans the experiment's time, not the wall time it took."""
    import rclpy
    from ahis_common.ros import publisher
    launcher.node("recorder", bag_root=str(tmp_path), use_sim_time=True)
    launcher.wait_ready(["recorder"])
    assert wait_for_subscribers(ros_node, topic("adc").name, timeout_s=DISCOVERY_S)
    clock_pub, adc_pub = publisher(ros_node, "clock"), publisher(ros_node, "adc")
    assert wait_for_subscribers(ros_node, topic("clock").name, timeout_s=DISCOVERY_S)   # the recorder's TimeSource
    _record_start(ros_node, "sim")
    clock, frame = topic("clock").msg_class(), topic("adc").msg_class()
    step_s, n = 10, 20                    # 10 s of /clock per frame, published every 20 ms of wall time
    wall0 = time.monotonic()
    for k in range(n):
        clock.clock.sec = 1000 + step_s * k
        clock_pub.publish(clock)
        time.sleep(0.01)                  # the recorder's clock has this tick before the frame
        frame.sequence = k
        adc_pub.publish(frame)
        rclpy.spin_once(ros_node, timeout_sec=0.01)
    wall_s = time.monotonic() - wall0
    time.sleep(0.5)
    stop = call_service(ros_node, "record_stop", service("record_stop")[1].Request(), timeout_s=SERVICE_CALL_S)
    assert stop.success, stop.message
    with bagcore.BagReader(tmp_path / "sim", [topic("adc").name]) as reader:
        log_s = reader.series(topic("adc").name, ["sequence"]).log_time_ns * 1e-9
    assert len(log_s) == n
    # each frame carries the /clock of its own tick, or the one before when it overtook it
    assert log_s.min() >= 1000 - 1e-6 and log_s.max() <= 1000 + step_s * (n - 1) + 1e-6
    assert log_s.max() - log_s.min() >= step_s * (n - 3), (log_s, wall_s)   # not the ~0.5 s of wall time


def _wait_seen(ros_node, key, sequence, timeout_s=60.0):
    """Block until this test node has received ``key``'s sample ``sequence`` (the publisher is mid-stream)."""
    import rclpy
    from ahis_common.ros import qos_profile
    seen = []
    sub = ros_node.create_subscription(topic(key).msg_class, topic(key).name, lambda m: seen.append(m.sequence),
                                       qos_profile(topic(key).qos))
    try:
        deadline = time.monotonic() + timeout_s
        while not seen or seen[-1] < sequence:
            assert time.monotonic() < deadline, f"{topic(key).name}: sample {sequence} not seen"
            rclpy.spin_once(ros_node, timeout_sec=0.05)
    finally:
        ros_node.destroy_subscription(sub)


def test_a_stop_until_a_tick_keeps_recording_until_every_stream_reached_it(launcher, ros_node, tmp_path):
    """The stop arrives while the streams are still publishing (as when a loaded recorder lags the
    plant): with ``until_sequence`` the bag still ends at that tick on every stream."""
    ticks = 2000
    _start_recorder(launcher, ros_node, tmp_path)
    _record_start(ros_node, "until")
    launcher.python("rig_streams", HELPERS / "rig_streams.py", str(ticks), "1000", "adc,lvdt")
    _wait_seen(ros_node, "adc", 200)    # ~1.8 s of the stream still to come
    req = service("record_stop")[1].Request(until_sequence=ticks - 1, wait_s=30.0)
    stop = call_service(ros_node, "record_stop", req, timeout_s=SERVICE_CALL_S + 30)
    assert stop.success and list(stop.short_topics) == [], stop.message
    seqs = _sequences(tmp_path / "until")
    for key in ("adc", "lvdt"):
        assert seqs[topic(key).name][-1] == ticks - 1, (key, len(seqs[topic(key).name]))
    assert stop.message_count == sum(len(v) for v in seqs.values())


def test_a_stop_names_the_streams_that_never_reached_its_tick_and_bad_waits_are_refused(launcher, ros_node, tmp_path):
    _start_recorder(launcher, ros_node, tmp_path)
    _record_start(ros_node, "short")
    pub = launcher.python("rig_streams", HELPERS / "rig_streams.py", "300", "0", "adc")
    _wait_exit(pub, 120)
    stop_type = service("record_stop")[1]
    for bad in (float("nan"), -1.0, 61.0, float("inf")):
        refused = call_service(ros_node, "record_stop", stop_type.Request(until_sequence=1000, wait_s=bad),
                               timeout_s=SERVICE_CALL_S)
        assert not refused.success and "wait_s" in refused.message and "stays open" in refused.message, bad
    # the bag is still open and still whole: the stream stopped at tick 299, so the wait runs out
    t0 = time.monotonic()
    stop = call_service(ros_node, "record_stop", stop_type.Request(until_sequence=1000, wait_s=0.5),
                        timeout_s=SERVICE_CALL_S + 1)
    assert time.monotonic() - t0 >= 0.5
    assert stop.success and list(stop.short_topics) == [topic("adc").name], stop.message
    assert topic("adc").name in stop.message and "1000" in stop.message
    assert _sequences(tmp_path / "short")[topic("adc").name] == list(range(300))
