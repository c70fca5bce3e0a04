"""The sweep manager runs experiments in AdcFrame time, marks whole-period windows, and ends cleanly.

Runs against tests/helpers/fake_roll_rig.py (AdcFrame clock + roll actuator
stand-in) with the real recorder; the end-to-end sweep with the emulated
plant is tests/experiment/test_sweep_end_to_end.py.
"""
from __future__ import annotations

import math
import os
import re
import signal
import time

import numpy as np
import pytest

from ahis_bringup.graphcheck import wait_for_subscribers
from ahis_common.ros import call_service, publisher
from ahis_common.topics import service, topic
from ahis_sysid import bag as bagcore
from ahis_sysid.experiment_client import not_ready

from conftest import HELPERS
from harness import wait_until
from timeouts import DISCOVERY_S, SERVICE_CALL_S

pytestmark = pytest.mark.ros
FS = 1000.0


@pytest.fixture
def rig(launcher, ros_node, tmp_path):
    fake = launcher.python("fake_roll_rig", HELPERS / "fake_roll_rig.py")
    launcher.node("recorder", bag_root=str(tmp_path / "bags"))
    launcher.node("sweep_manager")
    launcher.wait_ready(["fake_roll_rig", "recorder", "sweep_manager"])
    for srv in ("sweep_start", "record_start", "set_disturbance"):
        name, cls = service(srv)
        c = ros_node.create_client(cls, name)
        assert c.wait_for_service(timeout_sec=DISCOVERY_S), name
        ros_node.destroy_client(c)
    assert wait_for_subscribers(ros_node, topic("disturbance_command").name, timeout_s=DISCOVERY_S)
    return {"fake": fake, "bags": tmp_path / "bags"}


def _start(ros_node, **fields):
    """StartSweep; retried while the manager has not yet seen the clock source's first frames (start-up)."""
    deadline = time.monotonic() + 60
    while True:
        resp = call_service(ros_node, "sweep_start", service("sweep_start")[1].Request(**fields), timeout_s=SERVICE_CALL_S)
        if resp.accepted or not not_ready(resp.message) or time.monotonic() > deadline:
            return resp
        time.sleep(0.2)


def _status(ros_node):
    return call_service(ros_node, "sweep_status", service("sweep_status")[1].Request(), timeout_s=SERVICE_CALL_S).progress


def _wait_end(ros_node, run_name, timeout_s=180):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        p = _status(ros_node)
        if p.run_name == run_name and p.state in ("done", "aborted", "failed"):
            return p
        time.sleep(0.3)
    raise TimeoutError(f"run {run_name} did not end: {_status(ros_node)}")


def _dist_windows(bag_dir, markers):
    from rosbags.highlevel import AnyReader
    seq, val = [], []
    with AnyReader([bag_dir]) as reader:
        conns = [c for c in reader.connections if c.topic == "/rig/disturbance_command"]
        for conn, _ts, raw in reader.messages(connections=conns):
            m = reader.deserialize(raw, conn.msgtype)
            seq.append(m.sequence)
            val.append(m.roll_moment_nm)
    seq, val = np.array(seq), np.array(val)
    out = []
    for mk in markers:
        sel = (seq >= mk.first_sequence) & (seq < mk.first_sequence + mk.sample_count)
        out.append((seq[sel], val[sel]))
    return out


def test_stepped_sweep_marks_one_whole_period_window_per_frequency(rig, ros_node):
    freqs = [2.0, 3.3, 7.0]
    resp = _start(ros_node, frequencies_hz=freqs, amplitude=40.0, settle_time_s=0.3, settle_cycles=1,
                  record_periods=3, run_name="sweep1")
    assert resp.accepted, resp.message
    assert resp.step_count == 3 and resp.bag_path == str(rig["bags"] / "sweep1")
    end = _wait_end(ros_node, "sweep1")
    assert end.state == "done", end.message
    bag_dir = rig["bags"] / "sweep1"

    markers = bagcore.read_step_markers(bag_dir)
    assert [m.step_index for m in markers] == [0, 1, 2]
    for mk, f in zip(markers, freqs):
        assert mk.kind == "stepped_sine" and mk.channel == "disturbance" and mk.periods == 3
        assert abs(mk.frequency_hz - f) <= 0.01 * f                    # snapped by at most 1 %
        assert mk.sample_count * mk.frequency_hz / FS == pytest.approx(3, abs=1e-9)  # exact whole periods
        # window times are AdcFrame stamps (k·1 ms here): start = first sample, end exclusive
        assert mk.window_start_ns == mk.first_sequence * 1_000_000
        assert mk.window_end_ns - mk.window_start_ns == mk.sample_count * 1_000_000
    for mk, (seq, val) in zip(markers, _dist_windows(bag_dir, markers)):
        assert list(seq) == list(range(mk.first_sequence, mk.first_sequence + mk.sample_count))
        spec = np.abs(np.fft.rfft(val))
        # the recorded excitation is a steady sine of the marker's frequency: all energy in bin `periods`
        # (1e-6: float rounding of the sine; leakage of a wrong window would be ~1e-2)
        assert np.argmax(spec) == mk.periods
        assert np.delete(spec, mk.periods).max() < 1e-6 * spec[mk.periods]
        assert spec[mk.periods] * 2 / mk.sample_count == pytest.approx(40.0, rel=1e-6)

    from rosbags.rosbag2 import Reader
    meta = bagcore.read_metadata(bag_dir)
    with Reader(bag_dir) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts == {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    assert counts["/experiment/step_marker"] == 3


def test_bad_requests_get_a_reason_and_the_manager_keeps_running(rig, ros_node):
    bad = [
        (dict(frequencies_hz=[1.0, 0.0]), "> 0"),
        (dict(start_hz=4.0, stop_hz=2.0), "above start_hz"),
        (dict(step_hz=-0.5), "step_hz"),
        (dict(frequencies_hz=[300.0]), "sampling supports"),
        (dict(amplitude=1e6), "limit"),
        (dict(channel="motor_speed", amplitude=1e6), "limit"),
        (dict(amplitude=float("nan")), "finite"),
        (dict(frequencies_hz=[float("inf")]), "finite"),
        (dict(channel="sideways"), "channel"),
    ]
    for fields, why in bad:
        resp = _start(ros_node, **fields)
        assert not resp.accepted and why in resp.message, (fields, resp.message)
    assert _status(ros_node).state == "idle"
    # motor-speed channel without a compensator: refused, names the missing service
    resp = _start(ros_node, channel="motor_speed", frequencies_hz=[1.0])
    assert not resp.accepted and "/compensator/set_excitation" in resp.message
    # a controller mode without a compensator: refused, names the missing service
    resp = _start(ros_node, frequencies_hz=[1.0], controller_mode="lqg")
    assert not resp.accepted and "/compensator/set_mode" in resp.message
    assert not (rig["bags"] / resp.run_name).exists() if resp.run_name else True
    drop = call_service(ros_node, "drop_test", service("drop_test")[1].Request(hold_moment_nm=-1e5), timeout_s=SERVICE_CALL_S)
    assert not drop.accepted and "limit" in drop.message
    ok = _start(ros_node, frequencies_hz=[5.0], settle_time_s=0.2, settle_cycles=1, record_periods=2, run_name="after_bad")
    assert ok.accepted, ok.message
    assert _wait_end(ros_node, "after_bad").state == "done"


def test_stop_ends_the_run_cleanly_with_excitation_zero_and_a_finalised_bag(rig, ros_node):
    resp = _start(ros_node, run_name="long", settle_time_s=5.0)   # default 100-step band
    assert resp.accepted, resp.message
    again = _start(ros_node, frequencies_hz=[1.0])
    assert not again.accepted and "already running" in again.message
    time.sleep(1.0)
    stop = call_service(ros_node, "sweep_stop", service("sweep_stop")[1].Request(reason="operator"), timeout_s=SERVICE_CALL_S)
    assert stop.success, stop.message
    end = _wait_end(ros_node, "long")
    assert end.state == "aborted" and "operator" in end.message
    meta = bagcore.read_metadata(rig["bags"] / "long")      # finalised: metadata.yaml exists
    assert meta["message_count"] > 0
    assert "profile none" in rig["fake"].output().strip().splitlines()[-1]


def test_lost_clock_source_aborts_the_run_and_the_bag_is_still_finalised(rig, ros_node):
    resp = _start(ros_node, run_name="lost", settle_time_s=5.0)
    assert resp.accepted, resp.message
    time.sleep(1.0)
    os.kill(rig["fake"].pid, signal.SIGKILL)
    end = _wait_end(ros_node, "lost", timeout_s=60)
    assert end.state == "aborted" and "lost node" in end.message
    assert bagcore.read_metadata(rig["bags"] / "lost")["message_count"] > 0


def test_safety_trip_aborts_the_run(rig, ros_node):
    resp = _start(ros_node, run_name="trip", settle_time_s=5.0)
    assert resp.accepted, resp.message
    pub = publisher(ros_node, "safety_status")
    msg = topic("safety_status").msg_class(tripped=True, level=2, trip_reason="differential_pressure 30 bar > 28 bar")
    time.sleep(0.5)
    pub.publish(msg)
    end = _wait_end(ros_node, "trip", timeout_s=60)
    assert end.state == "aborted" and "safety trip" in end.message and "differential_pressure" in end.message
    ros_node.destroy_publisher(pub)


def test_multisine_and_drop_test_runs_mark_their_windows(rig, ros_node):
    resp = _start(ros_node, kind="multisine", start_hz=1.0, stop_hz=5.0, step_hz=1.0, record_periods=2,
                  settle_time_s=0.5, run_name="ms")
    assert resp.accepted, resp.message
    assert _wait_end(ros_node, "ms").state == "done"
    (mk,) = bagcore.read_step_markers(rig["bags"] / "ms")
    assert mk.kind == "multisine" and mk.frequencies_hz == pytest.approx([1, 2, 3, 4, 5])
    assert mk.sample_count == 2000
    drop = call_service(ros_node, "drop_test", service("drop_test")[1].Request(
        hold_moment_nm=30.0, hold_time_s=0.5, record_time_s=0.7, run_name="drop"), timeout_s=SERVICE_CALL_S)
    assert drop.accepted, drop.message
    assert _wait_end(ros_node, "drop").state == "done"
    (dm,) = bagcore.read_step_markers(rig["bags"] / "drop")
    assert dm.kind == "drop_test" and dm.sample_count == 700
    (seq, val), = _dist_windows(rig["bags"] / "drop", [dm])
    assert np.all(val == 0.0)                    # released for the whole recorded window
    assert len(seq) == 700


def test_motor_speed_channel_sets_the_mode_and_excites_through_the_compensator(launcher, ros_node, tmp_path):
    fake = launcher.python("fake_roll_rig", HELPERS / "fake_roll_rig.py", "500", "--compensator")
    launcher.node("recorder", bag_root=str(tmp_path))
    launcher.node("sweep_manager")
    launcher.wait_ready(["fake_roll_rig", "recorder", "sweep_manager"])
    name, cls = service("set_excitation")
    c = ros_node.create_client(cls, name)
    assert c.wait_for_service(timeout_sec=DISCOVERY_S)
    ros_node.destroy_client(c)
    first = _start(ros_node, channel="motor_speed", controller_mode="lqg", controller_preset="x",
                 frequencies_hz=[4.0], amplitude=10.0, run_name="m0", settle_time_s=0.2)
    assert first.accepted, first.message
    assert _wait_end(ros_node, "m0").state == "done"
    run = _start(ros_node, channel="motor_speed", controller_mode="integral", frequencies_hz=[4.0],
                     amplitude=10.0, run_name="m1", settle_time_s=0.2, settle_cycles=1, record_periods=2)
    assert run.accepted, run.message
    assert _wait_end(ros_node, "m1").state == "done"
    assert "mode integral" in fake.output()
    (mk,) = bagcore.read_step_markers(tmp_path / "m1")
    assert mk.channel == "motor_speed" and mk.controller_mode == "integral" and mk.amplitude == 10.0
    from rosbags.highlevel import AnyReader
    exc = {}
    with AnyReader([tmp_path / "m1"]) as reader:
        conns = [x for x in reader.connections if x.topic == "/rig/motor_speed_command"]
        for conn, _ts, raw in reader.messages(connections=conns):
            m = reader.deserialize(raw, conn.msgtype)
            exc[m.sequence] = m.excitation_rad_s
    x = np.array([exc[k] for k in range(mk.first_sequence, mk.first_sequence + mk.sample_count)])
    spec = np.abs(np.fft.rfft(x))
    assert np.argmax(spec) == 2 and spec[2] * 2 / len(x) == pytest.approx(10.0, rel=1e-6)


def test_shutting_the_manager_down_mid_run_zeroes_the_excitation_and_closes_the_bag(launcher, ros_node, tmp_path):
    fake = launcher.python("fake_roll_rig", HELPERS / "fake_roll_rig.py")
    launcher.node("recorder", bag_root=str(tmp_path))
    mgr = launcher.node("sweep_manager")
    launcher.wait_ready(["fake_roll_rig", "recorder", "sweep_manager"])
    resp = _start(ros_node, run_name="shutdown", settle_time_s=5.0)
    assert resp.accepted, resp.message
    time.sleep(1.0)
    os.kill(mgr.pid, signal.SIGINT)
    deadline = time.monotonic() + 60
    while mgr.popen.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.1)
    assert "profile none" in fake.output().strip().splitlines()[-1]
    assert bagcore.read_metadata(tmp_path / "shutdown")["message_count"] > 0


def _goal(key, **fields):
    from ahis_common.topics import action
    return action(key)[1].Goal(**fields)


def _run_action(ros_node, key, goal, **kwargs):
    """The action, sent again while the manager is not ready (its first AdcFrames not seen yet)."""
    from ahis_sysid.experiment_client import run_experiment
    return run_experiment(ros_node, key, goal, server_timeout_s=DISCOVERY_S, ready_timeout_s=60.0, **kwargs)


def test_the_sweep_action_sends_progress_as_feedback_and_the_closed_bag_as_result(rig, ros_node):
    feedback = []
    result = _run_action(ros_node, "sweep", _goal("sweep", frequencies_hz=[4.0, 8.0], settle_time_s=0.2, settle_cycles=1,
                                                  record_periods=2, run_name="act1"), on_feedback=feedback.append)
    assert result.state == "done", result.message
    assert (result.run_name, result.bag_path) == ("act1", str(rig["bags"] / "act1"))
    assert (result.steps_recorded, result.step_count) == (2, 2) and result.elapsed_s > 0
    assert feedback and feedback[-1].state == "done" and feedback[-1].percent == 100.0
    percents = [p.percent for p in feedback]
    assert percents == sorted(percents) and {p.state for p in feedback} >= {"settling", "recording"}
    assert {p.step_index for p in feedback} == {0, 1} and all(p.bag_path == result.bag_path for p in feedback)
    assert len(bagcore.read_metadata(rig["bags"] / "act1")["topics_with_message_count"]) > 0

    drop = _run_action(ros_node, "drop_test", _goal("drop_test", hold_time_s=0.3, record_time_s=0.4, run_name="act_drop"))
    assert drop.state == "done" and drop.steps_recorded == 1, drop.message


def test_a_cancelled_sweep_action_closes_its_bag_and_says_so(rig, ros_node):
    import rclpy
    from rclpy.action import ActionClient
    from ahis_common.topics import action
    from action_msgs.msg import GoalStatus
    name, cls = action("sweep")
    client = ActionClient(ros_node, cls, name)
    assert client.wait_for_server(timeout_sec=DISCOVERY_S)
    deadline = time.monotonic() + 60
    while True:     # sent again while the manager is not ready (its first AdcFrames not seen yet)
        recording = []
        sent = client.send_goal_async(_goal("sweep", frequencies_hz=[2.0, 3.0, 4.0], settle_time_s=0.2,
                                            settle_cycles=1, record_periods=4, run_name="act_cancel"),
                                      feedback_callback=lambda m, rec=recording: rec.append(m.feedback.progress))
        while not sent.done() and time.monotonic() < deadline:
            rclpy.spin_once(ros_node, timeout_sec=0.05)
        handle = sent.result()
        assert handle.accepted
        result = handle.get_result_async()
        # until the first step is marked, or the run ended (refused)
        while not result.done() and not any(p.state == "recording" and p.step_index == 1 for p in recording):
            assert time.monotonic() < deadline + 120, [p.state for p in recording[-3:]]
            rclpy.spin_once(ros_node, timeout_sec=0.05)
        if not (result.done() and not_ready(result.result().result.message) and time.monotonic() < deadline):
            break
        time.sleep(0.5)
    assert not result.done(), result.result().result.message
    handle.cancel_goal_async()
    while not result.done():
        assert time.monotonic() < deadline + 240
        rclpy.spin_once(ros_node, timeout_sec=0.05)
    client.destroy()
    assert result.result().status == GoalStatus.STATUS_CANCELED
    res = result.result().result
    assert res.state == "cancelled" and "cancelled after 1 of 3 steps" in res.message, res.message
    assert res.steps_recorded == 1 and res.bag_path == str(rig["bags"] / "act_cancel")
    # closed with what it recorded: finalised, and its one marked window is there
    assert bagcore.read_metadata(rig["bags"] / "act_cancel")["message_count"] > 0
    with bagcore.BagReader(rig["bags"] / "act_cancel") as reader:
        assert [m.frequency_hz for m in reader.step_markers()] == [2.0]
    assert "profile none" in rig["fake"].output().strip().splitlines()[-1]


def test_a_bad_goal_is_refused_with_the_reason_and_the_manager_keeps_running(rig, ros_node):
    bad = _run_action(ros_node, "sweep", _goal("sweep", amplitude=float("nan")))
    assert bad.state == "refused" and "finite" in bad.message and not bad.bag_path
    drop = _run_action(ros_node, "drop_test", _goal("drop_test", hold_moment_nm=-1e5))
    assert drop.state == "refused" and "limit" in drop.message
    ok = _run_action(ros_node, "sweep", _goal("sweep", frequencies_hz=[5.0], settle_time_s=0.2, settle_cycles=1,
                                              record_periods=2, run_name="act_after_bad"))
    assert ok.state == "done", ok.message


def test_a_goal_sent_before_any_clock_frame_is_refused_as_not_ready_and_sent_again_until_the_wait_ends(
        launcher, ros_node):
    from ahis_sysid.experiment_client import run_experiment
    launcher.node("sweep_manager")         # no clock source: it can never become ready
    launcher.wait_ready(["sweep_manager"])
    t0 = time.monotonic()
    result = run_experiment(ros_node, "sweep", _goal("sweep", frequencies_hz=[1.0]), server_timeout_s=DISCOVERY_S,
                            ready_timeout_s=2.0)
    waited = time.monotonic() - t0
    assert result.state == "refused" and not_ready(result.message), result.message
    assert "/rig/adc" in result.message       # names the missing clock source
    assert waited >= 2.0, f"gave up after {waited:.2f} s, before its ready wait"
    once = run_experiment(ros_node, "sweep", _goal("sweep", amplitude=float("nan")), server_timeout_s=DISCOVERY_S,
                          ready_timeout_s=30.0)
    assert once.state == "refused" and not not_ready(once.message) and "finite" in once.message


def test_a_recorder_start_answered_late_is_sent_again_and_the_run_goes_on(launcher, ros_node):
    # the answer comes after the manager's 1 s service timeout, as a reply dropped by a server that
    # has not yet discovered the manager's reply reader does not come at all
    launcher.python("fake_roll_rig", HELPERS / "fake_roll_rig.py")
    recorder = launcher.python("late_recorder", HELPERS / "late_recorder.py", "2.5")
    manager = launcher.node("sweep_manager", service_timeout_s=1.0)
    launcher.wait_ready(["fake_roll_rig", "late_recorder", "sweep_manager"])
    resp = _start(ros_node, frequencies_hz=[5.0], settle_time_s=0.2, settle_cycles=1, record_periods=2, run_name="late")
    assert resp.accepted, resp.message
    assert resp.bag_path.endswith("/late")
    assert _wait_end(ros_node, "late").state == "done"
    assert "sending the request again" in manager.output()
    # the first start's late answer comes after the second's (the run may be over by then)
    wait_until(lambda: recorder.output().count("start late answered") == 2, SERVICE_CALL_S,
               what=f"both starts answered: {recorder.output()}")
    assert recorder.output().count("start late answered after 0 s") == 1


def test_a_recorder_stop_answered_late_is_sent_again_and_the_run_ends_with_its_bag_closed(launcher, ros_node):
    # an unanswered stop left the bag open, and the next run was refused with "already recording"
    launcher.python("fake_roll_rig", HELPERS / "fake_roll_rig.py")
    recorder = launcher.python("late_recorder", HELPERS / "late_recorder.py", "0", "2.5")
    # the stop's own timeout is service_timeout_s + record_stop_wait_s = 1.5 s, under the 2.5 s delay
    manager = launcher.node("sweep_manager", service_timeout_s=1.0, record_stop_wait_s=0.5)
    launcher.wait_ready(["fake_roll_rig", "late_recorder", "sweep_manager"])
    resp = _start(ros_node, frequencies_hz=[5.0], settle_time_s=0.2, settle_cycles=1, record_periods=2,
                  run_name="late_stop")
    assert resp.accepted, resp.message
    end = _wait_end(ros_node, "late_stop")
    assert end.state == "done" and "did not close the bag" not in end.message, end.message
    assert "sending the request again" in manager.output()
    wait_until(lambda: recorder.output().count("stop answered") == 2, SERVICE_CALL_S,
               what=f"both stops answered: {recorder.output()}")
    # a completed run's stop asks for the bag to reach the run's last tick (the post-roll's end)
    asked = re.findall(r"stop request until_sequence=(\d+) wait_s=(\S+)", recorder.output())
    assert len(asked) == 2 and all(int(k) > 0 and w == "0.5" for k, w in asked), asked
