"""The plant, sensor and roll-actuator nodes as real processes (isolated ROS domain)."""
from __future__ import annotations

import time

import numpy as np
import pytest

from ahis_bringup.graphcheck import wait_for_publishers
from ahis_common.ros import call_service, subscription
from ahis_common.topics import topic
from ahis_plant_sim.core.lti import frequency_response
from ahis_plant_sim.core.parameters import RigParameters
from ahis_plant_sim.core.rig import OUTPUTS, RigEmulator
from ahis_plant_sim.core.sensors import SensorConfig
from timeouts import DISCOVERY_S, GHOST_LEAVE_S, PROCESS_EXIT_S, SERVICE_CALL_S

pytestmark = pytest.mark.ros
SENSORS = ("lvdt_sensor", "pressure_sensor", "roll_actuator")


def _spin_until(node, predicate, timeout_s: float, what: str) -> None:
    import rclpy
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout_s} s waiting for {what}")
        rclpy.spin_once(node, timeout_sec=0.02)


def _set_profile(node, **fields):
    from ahis_msgs.srv import SetProfile
    req = SetProfile.Request()
    for key, value in fields.items():
        setattr(req, key, value)
    return call_service(node, "set_disturbance", req, timeout_s=SERVICE_CALL_S)


def _run_lockstep(launcher, ros_node, seconds: float, seed: int, profile: dict) -> dict[str, list]:
    """Start sensors + roll actuator, set the profile, run the plant in lockstep until it exits;
    return every received message of the recorded streams as tuples, in arrival order."""
    from ahis_bringup.graphcheck import node_names
    # a previous run's nodes should have left the graph, or stale counts could start the plant
    # before this run's readers match (a SIGKILLed one stays for the test profile's 5 s lease).
    # If one is still there, go on, and let the plant wait 2 s after its start conditions hold
    # (lockstep_start_delay_s below) — the completeness check still fails a run that started early.
    try:
        _spin_until(ros_node, lambda: not (set(SENSORS) | {"plant"}) & node_names(ros_node), GHOST_LEAVE_S,
                    "the previous run's nodes to leave the graph")
    except TimeoutError:
        print(f"\nstill in the graph after {GHOST_LEAVE_S} s: "
              f"{sorted((set(SENSORS) | {'plant'}) & node_names(ros_node))}")
    for name in SENSORS:
        launcher.node(name)
    launcher.wait_ready(SENSORS)
    res = _set_profile(ros_node, **profile)
    assert res.success and res.start_sequence == 0, res.message
    got: dict[str, list] = {"lvdt": [], "pressure": [], "truth": [], "disturbance_command": []}
    fields = {"lvdt": ("sequence", "roll_angle_rad", "bounce_m", "left_displacement_m", "valid"),
              "pressure": ("sequence", "left_pa", "right_pa", "differential_pa"),
              "truth": ("sequence", "roll_angle_rad", "roll_moment_nm", "missed_deadlines", "header"),
              "disturbance_command": ("sequence", "roll_moment_nm", "profile")}

    def recorder(key):
        def cb(msg):
            row = []
            for f in fields[key]:
                v = getattr(msg, f)
                row.append((v.stamp.sec, v.stamp.nanosec) if f == "header" else v)
            got[key].append(tuple(row))
        return cb
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    deep = QoSProfile(depth=50_000, reliability=ReliabilityPolicy.RELIABLE)  # never drop in the probe
    subs = [ros_node.create_subscription(topic(key).msg_class, topic(key).name, recorder(key), deep) for key in got]
    try:
        for key in ("lvdt", "pressure", "disturbance_command"):
            assert wait_for_publishers(ros_node, topic(key).name, timeout_s=DISCOVERY_S)
        plant = launcher.node("plant", clock_mode="lockstep", duration_s=seconds, seed=seed,
                              lockstep_wait_for="[disturbance_command]", lockstep_min_subscribers=3,
                              lockstep_timeout_s=2.0, lockstep_start_delay_s=2.0)
        n = round(seconds * 1000)
        try:
            # The sensor and command streams must arrive complete. PlantTruth is published by the
            # plant at full speed alongside AdcFrame, and this single-threaded probe can fall more
            # than the reader's sample limit behind it on a busy machine (seen: 1124 of 2000), so
            # truth is compared on the ticks that arrived (see the determinism test).
            complete = ("lvdt", "pressure", "disturbance_command")
            _spin_until(ros_node, lambda: all(len(got[k]) >= n for k in complete), 20 * seconds + 60,
                        f"{n} messages of each sensor and command stream")
        except TimeoutError as exc:
            counts = {k: len(v) for k, v in got.items()}
            raise TimeoutError(f"{exc}; received {counts}") from None
        _spin_until(ros_node, lambda: plant.popen.poll() is not None, PROCESS_EXIT_S, "the plant to exit")
        assert plant.popen.returncode == 0, plant.output()
    finally:
        for s in subs:
            ros_node.destroy_subscription(s)
        launcher.stop_all()
    return got


def test_lockstep_sine_disturbance_gives_the_model_roll_amplitude_and_phase(launcher, ros_node):
    f0, amp, seconds = 1.0, 200.0, 8.0
    got = _run_lockstep(launcher, ros_node, seconds, seed=1,
                        profile=dict(profile="sine", amplitude=amp, frequency_hz=f0, ramp_s=2.0))
    assert max(r[3] for r in got["truth"]) == 0        # no missed deadline
    lvdt = {r[0]: r[1] for r in got["lvdt"]}
    cmd = {r[0]: r[1] for r in got["disturbance_command"]}
    window = range(4000, 8000)                           # 4 whole periods after the ramp and settling
    y = np.array([lvdt[k] for k in window])
    u = np.array([cmd[k] for k in window])
    Y, U = np.fft.rfft(y), np.fft.rfft(u)
    b = int(np.argmax(np.abs(U[1:]))) + 1                # excitation bin (RIG.md §10)
    assert b == round(f0 * len(window) / 1000)
    measured = Y[b] / U[b]
    emu = RigEmulator("identified", RigParameters(), SensorConfig())
    expected = frequency_response(emu.discrete, [f0])[0, OUTPUTS.index("roll_angle"), 1]
    # tolerance 0.2 dB / 2°: sensor noise in the bin is ~0.03 % of the response; what is left of
    # the start transient after the 2 s cosine ramp and 2 s settling is < 1 %
    assert abs(20 * np.log10(abs(measured / expected))) < 0.2
    assert abs(np.degrees(np.angle(measured / expected))) < 2.0


def test_same_seed_twice_gives_identical_message_streams(launcher, ros_node):
    profile = dict(profile="multisine", amplitude=150.0, start_hz=0.5, stop_hz=5.0, duration_s=2.0)
    a = _run_lockstep(launcher, ros_node, 2.0, seed=5, profile=profile)
    b = _run_lockstep(launcher, ros_node, 2.0, seed=5, profile=profile)
    for key in ("lvdt", "pressure", "disturbance_command"):
        assert len(a[key]) == len(b[key]) == 2000, key
        assert a[key] == b[key], f"{key} stream differs"
    # truth (ground truth, no stamps compared): identical on every tick both runs received
    ta = {r[0]: r[:4] for r in a["truth"]}
    tb = {r[0]: r[:4] for r in b["truth"]}
    common = sorted(set(ta) & set(tb))
    assert len(common) >= 200, f"too few truth messages in common: {len(common)}"
    assert [ta[k] for k in common] == [tb[k] for k in common], "truth stream differs"
    assert any(r[1] != 0 for r in a["disturbance_command"])


def test_set_profile_refuses_bad_requests_and_changes_nothing(launcher, ros_node):
    launcher.node("roll_actuator")
    launcher.wait_ready(["roll_actuator"])
    bad = _set_profile(ros_node, profile="square", amplitude=10.0)
    assert not bad.success and "unknown profile 'square'" in bad.message
    big = _set_profile(ros_node, profile="sine", amplitude=1e5, frequency_hz=1.0)
    assert not big.success and "exceeds the channel's limit" in big.message
    nan = _set_profile(ros_node, profile="sine", amplitude=float("nan"), frequency_hz=1.0)
    assert not nan.success and "finite" in nan.message
    # nothing changed: a frame still gets a zero 'none' command
    from ahis_msgs.msg import AdcFrame
    from ahis_common.ros import publisher
    replies = []
    sub = subscription(ros_node, "disturbance_command", replies.append)
    pub = publisher(ros_node, "adc")
    try:
        assert wait_for_publishers(ros_node, topic("disturbance_command").name, timeout_s=DISCOVERY_S)
        frame = AdcFrame(sequence=7)
        _spin_until(ros_node, lambda: ros_node.count_subscribers(topic("adc").name) >= 1, 30, "adc subscriber")

        def poke():
            if not replies:
                pub.publish(frame)
            return bool(replies)
        _spin_until(ros_node, poke, 30, "a DisturbanceCommand")
        assert replies[0].sequence == 7 and replies[0].profile == "none" and replies[0].roll_moment_nm == 0.0
    finally:
        ros_node.destroy_subscription(sub)
        ros_node.destroy_publisher(pub)


def test_plant_rejects_a_bad_parameter_override_and_a_bad_file(launcher, ros_node, tmp_path):
    p = launcher.node("plant", plant_model="quantum")
    _spin_until(ros_node, lambda: p.popen.poll() is not None, PROCESS_EXIT_S, "the plant to exit")
    assert p.popen.returncode == 2
    assert "key 'plant_model': must be one of physical, identified, got 'quantum'" in p.output()
    from ahis_plant_sim.core.parameters import package_config_dir
    bad = tmp_path / "rig_parameters.yaml"
    bad.write_text((package_config_dir() / "rig_parameters.yaml").read_text().replace("k_t: 172.0e3", "k_t: -1"))
    q = launcher.node("plant", rig_parameters_file=str(bad))
    _spin_until(ros_node, lambda: q.popen.poll() is not None, PROCESS_EXIT_S, "the plant to exit")
    assert q.popen.returncode == 2
    line = next(i for i, ln in enumerate(bad.read_text().splitlines(), 1) if ln.startswith("k_t:"))
    assert f"{bad}:{line}: key 'k_t': must be > 0" in q.output()


def test_plant_parameters_are_declared_typed_and_refuse_changes_they_cannot_apply(launcher, ros_node):
    """What ``ros2 param set /plant seed abc`` and ``ros2 param describe /plant seed`` do, through
    rclpy's own parameter client (the /plant/set_parameters and describe_parameters services)."""
    from rcl_interfaces.msg import ParameterType
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    launcher.node("plant", clock_mode="lockstep", seed=11)      # lockstep, nothing awaited: it waits at tick 0
    client = AsyncParameterClient(ros_node, "plant")
    assert client.wait_for_services(timeout_sec=DISCOVERY_S), "the plant's parameter services"

    def answer(future):
        _spin_until(ros_node, future.done, SERVICE_CALL_S, "a parameter service answer")
        return future.result()
    for name, value in (("seed", "abc"), ("seed", -5), ("lockstep_timeout_s", -1.0), ("clock_mode", "bogus_mode")):
        [res] = answer(client.set_parameters([Parameter(name, value=value)])).results
        assert not res.successful and res.reason, (name, value)
    [desc] = answer(client.describe_parameters(["seed"])).descriptors
    assert desc.name == "seed" and desc.type == ParameterType.PARAMETER_INTEGER and desc.read_only
    [value] = answer(client.get_parameters(["seed"])).values
    assert value.integer_value == 11


def test_plant_takes_a_standard_params_file_and_refuses_a_bad_one_naming_its_line(launcher, ros_node, tmp_path):
    """``ros2 run ahis_plant_sim plant --ros-args --params-file FILE``, as a launch file passes it."""
    from rclpy.parameter_client import AsyncParameterClient
    from ahis_bringup.graph import graph
    spec = next(s for s in graph("emulated") if s.name == "plant")
    good = tmp_path / "good.yaml"
    good.write_text("plant:\n  ros__parameters:\n    clock_mode: lockstep\n    seed: 13\n")
    launcher.start("plant", spec.argv() + ["--params-file", str(good)])
    client = AsyncParameterClient(ros_node, "plant")
    assert client.wait_for_services(timeout_sec=DISCOVERY_S), "the plant's parameter services"
    future = client.get_parameters(["seed", "clock_mode"])
    _spin_until(ros_node, future.done, SERVICE_CALL_S, "a parameter service answer")
    seed, mode = future.result().values
    assert (seed.integer_value, mode.string_value) == (13, "lockstep")

    bad = tmp_path / "bad.yaml"
    bad.write_text("plant:\n  ros__parameters:\n    seed: 13\n    command_watchdog_s: -0.1\n")
    q = launcher.start("plant_bad", spec.argv() + ["--params-file", str(bad)], nodes=())
    _spin_until(ros_node, lambda: q.popen.poll() is not None, PROCESS_EXIT_S, "the plant to exit")
    assert q.popen.returncode == 2
    assert f"{bad}:4: key 'command_watchdog_s': must be > 0" in q.output(), q.output()


def test_the_real_time_timing_report_counts_every_frame_of_the_run(launcher, tmp_path):
    """The plant's timing report (``ahis bench loop`` reads it): ``ticks`` are the tick thread's
    wake-ups, ``frames`` every tick of the run; a wake-up after a stall publishes the frames it owes
    (``late_ticks``) or skips them (``missed_ticks``), so both are fractions of the frames, never
    of the wake-ups (a loaded separate layout reported 146 % missed that way)."""
    import json
    report = tmp_path / "timing.json"
    plant = launcher.node("plant", duration_s=0.5, timing_report_file=str(report), realtime_spin_s=1e-4)
    plant.popen.wait(timeout=PROCESS_EXIT_S)
    assert plant.popen.returncode == 0, plant.output()
    rep = json.loads(report.read_text())
    assert rep["spin_s"] == 0.0, "a tick thread at normal scheduling (its own process) only sleeps"
    assert rep["frames"] == 500                                       # 0.5 s at 1 kHz
    # every frame is a wake-up's own, owed by one or skipped; the run can end inside a catch-up
    # burst, whose owed frames were counted late but not all published
    from ahis_common.topics import MAX_CATCH_UP_TICKS
    owed = rep["ticks"] + rep["late_ticks"] + rep["missed_ticks"]
    assert rep["frames"] <= owed <= rep["frames"] + MAX_CATCH_UP_TICKS, rep
