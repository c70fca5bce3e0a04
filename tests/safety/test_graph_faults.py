"""Faults on the emulated rig graph (real plant, sensors, compensator, safety monitor; real time),
in both layouts (ahis_bringup.graph.LAYOUTS) where the fault exists in both.

- Killing the compensator mid-run (composed: in a process of its own beside the loop; separate:
  its own node process, the plant in lockstep): the plant's command watchdog stops the motor
  within its watchdog time, PlantTruth says why, and the safety monitor trips on the lost
  command stream.
- Killing the rig-loop container (composed layout): the plant goes with it (no frame after
  the kill), and the safety monitor, in its own process, trips on the lost streams.
- Killing the safety monitor (composed): the compensator trips itself on its silence, and the
  plant's command goes to zero.
- An aggressive controller pushed into saturation at the roll resonance: the
  monitor trips, and no PlantTruth message ever shows a quantity at or past its
  RIG.md §6 limit.
"""
from __future__ import annotations

import os
import signal
import time

import pytest
import rclpy

from ahis_bringup.graph import LAYOUTS
from ahis_common import limits as L
from ahis_common.ros import call_service, stamp_to_ns, subscription
from ahis_common.topics import MAX_CATCH_UP_TICKS
from ahis_common.topics import service, topic
from harness import arm_compensator, wait_until
from timeouts import DESIGN_CALL_S, SERVICE_CALL_S, STOP_SEEN_S

pytestmark = [pytest.mark.ros, pytest.mark.solo]
pytest.importorskip("ahis_plant_sim.nodes.plant")
pytest.importorskip("ahis_lqg.nodes.compensator")

NODES = ("plant", "lvdt_sensor", "pressure_sensor", "roll_actuator", "compensator", "safety_monitor")


def _plant_watchdog_s() -> float:
    from ahis_bringup.procs import share_dir
    from ahis_common.paramfile import load_parameters
    from ahis_plant_sim.nodes.plant import SCHEMA
    return load_parameters(share_dir("ahis_plant_sim") / "config" / "plant.yaml", SCHEMA, "plant")["command_watchdog_s"]


WATCHDOG_S = _plant_watchdog_s()   # the graph's plants run with their installed plant.yaml


@pytest.fixture
def graph_up(launcher, ros_node, request, layout):
    overrides = {}
    param = getattr(request, "param", None) or {}
    stale_s = param.get("stale_s")
    if stale_s:   # a longer stale timeout: the test is about limits, not about a loaded machine's stalls
        overrides["safety_monitor"] = {"stale_timeout_s": float(stale_s)}
    if "plant" in param:
        overrides["plant"] = dict(param["plant"])
    procs = launcher.graph(NODES, layout, overrides=overrides, own_process=param.get("own_process", ()))
    launcher.wait_ready(NODES)
    truths, statuses = [], []
    subs = [subscription(ros_node, "truth", truths.append), subscription(ros_node, "safety_status", statuses.append)]
    spin = lambda: rclpy.spin_once(ros_node, timeout_sec=0.02)  # noqa: E731
    # both sensor streams flowing before a test commands anything: a sensor node that joins late
    # (discovery in a long test session) is a stale stream to the monitor (seen as flaky trips)
    counts = {"lvdt": 0, "pressure": 0}
    probes = [subscription(ros_node, k, lambda _m, k=k: counts.__setitem__(k, counts[k] + 1)) for k in counts]
    wait_until(lambda: len(truths) > 200 and statuses and min(counts.values()) > 200, 90, spin,
               "plant truth, both sensor streams and the safety status")
    for p in probes:
        ros_node.destroy_subscription(p)
    yield procs, truths, statuses, spin
    for s in subs:
        ros_node.destroy_subscription(s)


def _arm(ros_node, mode="passive", preset=""):
    if mode != "passive":
        r = call_service(ros_node, "set_mode", service("set_mode")[1].Request(mode=mode, preset=preset), timeout_s=DESIGN_CALL_S)
        assert r.success, r.message
    r = arm_compensator(ros_node)
    assert r.success, r.message


def _arm_and_excite(ros_node) -> None:
    """Arm in passive mode and start the 1 Hz, 50 rad/s sine excitation: it alone reaches the motor."""
    _arm(ros_node)
    r = call_service(ros_node, "set_excitation", service("set_excitation")[1].Request(
        profile="sine", amplitude=50.0, frequency_hz=1.0), timeout_s=SERVICE_CALL_S)
    assert r.success, r.message


def _loop_healthy(truths, ticks: int = 50) -> bool:
    """The plant's last ``ticks`` truths (as received) show a command that keeps changing (the 1 Hz
    excitation: every command differs) and no stop."""
    recent = truths[-ticks:]
    return (len(recent) == ticks and not any(t.safety_stop for t in recent)
            and len({t.motor_speed_command_rad_s for t in recent}) > ticks // 2)


def _monitor_sees_commanding(statuses) -> bool:
    """The safety monitor's own status shows the motor commanded: it has matched the loop's
    publishers and knows the rig is active, so a silent stream from now on is its fault to find.
    (The test node can see the loop before the monitor does: discovery is per participant.)"""
    s = statuses[-1]
    return abs(s.values[list(s.names).index("motor_speed")]) > 1.0


# Composed: the compensator in a process of its own, the rest of the loop composed: it can die
# alone, as on a separate controller computer. Separate: every node its own process, the plant in
# lockstep. (In real time, five Python processes at 1 kHz fall behind on two cores even quiet -
# readings reach the compensator over 250 ms late, it refuses them as too old and the watchdog
# stops the motor before any kill - so a real-time test there would measure that backlog, not
# the watchdog.) In lockstep the watchdog counts emulated ticks without a command; each such tick
# waits lockstep_timeout_s of wall time for the command, so a short one keeps the watchdog's 100
# ticks to a few seconds. The plant's watchdog is measured, not the monitor's: the monitor's stale
# timeout is long enough not to trip on a loaded machine's stall before the kill; after the kill
# it must still trip on the lost stream.
@pytest.mark.parametrize("layout, graph_up", [
    ("composed", {"stale_s": 5.0, "own_process": ("compensator",)}),
    ("separate", {"stale_s": 5.0, "plant": {"clock_mode": "lockstep", "lockstep_timeout_s": 0.02}}),
], indirect=["graph_up"], ids=["composed-realtime", "separate-lockstep"])
def test_killing_the_compensator_stops_the_motor_within_the_watchdog_time(graph_up, ros_node):
    procs, truths, statuses, spin = graph_up
    _arm_and_excite(ros_node)
    # kill a healthy loop only: a compensator process that falls behind its 1 kHz readings stops
    # answering them (by design), and the plant's watchdog then stops the motor before the kill
    wait_until(lambda: _loop_healthy(truths) and _monitor_sees_commanding(statuses), 60, spin,
               "the compensator commanding (its command changing, no plant stop) and the safety monitor seeing it")
    assert not statuses[-1].tripped, statuses[-1].trip_reason
    os.kill(procs["compensator"].pid, signal.SIGKILL)
    n_before = len(truths)
    wait_until(lambda: any(t.safety_stop for t in truths[n_before:]), 30, spin, "the plant's stop")
    i_stop = n_before + next(i for i, t in enumerate(truths[n_before:]) if t.safety_stop)
    stop = truths[i_stop]
    # the compensator's last command: the last tick whose received command differs from the one before
    # (the 1 Hz sine excitation changes every command; after the kill the plant holds the last value)
    i_last = max(i for i in range(1, i_stop + 1)
                 if truths[i].motor_speed_command_rad_s != truths[i - 1].motor_speed_command_rad_s)
    # frames the plant skipped meanwhile (PlantTruth.skipped_ticks: its process was not running, so
    # no tick could check the watchdog; their physics held the last command) are not watchdog time
    skipped = stop.skipped_ticks - truths[i_last].skipped_ticks
    stop_after_ticks = stop.sequence - truths[i_last].sequence - skipped
    assert "watchdog" in stop.stop_reason or "safety" in stop.stop_reason, stop.stop_reason
    # emulated ticks from the last command to the stop: the watchdog time (wall clock, measured on
    # receipt), + the frames a late plant publishes at once to catch up (MAX_CATCH_UP_TICKS: ticks
    # that cost no wall time), + 20 ticks (the plant checks each tick)
    assert stop_after_ticks <= WATCHDOG_S * 1000 + MAX_CATCH_UP_TICKS + 20, \
        (stop_after_ticks, f"{skipped} frames skipped not counted", stop.stop_reason)
    wait_until(lambda: statuses[-1].tripped, 30, spin, "the safety trip")
    print(f"\ncompensator SIGKILL -> plant stop after {stop_after_ticks} ticks ({skipped} skipped): {stop.stop_reason!r}; "
          f"safety: {statuses[-1].trip_reason!r}")
    wait_until(lambda: abs(truths[-1].motor_speed_rad_s) < 1e-3 * L.MAX_MOTOR_SPEED_RAD_S, 30, spin,
               "the motor at rest")


@pytest.mark.parametrize("layout", ["composed"])
@pytest.mark.parametrize("graph_up", [{"stale_s": 1.0}], indirect=True)
def test_killing_the_rig_loop_container_takes_the_plant_with_it_and_trips_the_monitor(graph_up, ros_node):
    procs, truths, statuses, spin = graph_up
    assert procs["plant"] is procs["compensator"], "composed: one process"
    _arm_and_excite(ros_node)
    wait_until(lambda: abs(truths[-1].motor_speed_command_rad_s) > 1.0, 60, spin, "the compensator commanding")
    wait_until(lambda: _monitor_sees_commanding(statuses), 30, spin, "the safety monitor to see the motor commanded")
    os.kill(procs["plant"].pid, signal.SIGKILL)
    killed_ns = time.time_ns()
    procs["plant"].popen.wait(timeout=10)
    wait_until(lambda: statuses[-1].tripped, 30, spin, "the safety trip on the lost streams")
    n_after = len(truths)
    t_end = time.monotonic() + 1.0
    while time.monotonic() < t_end:
        spin()
    # a killed process publishes nothing: what arrives after the trip is this process's backlog of
    # frames sampled (stamped with their sample's wall time) and written before the kill
    late = truths[n_after:]
    assert all(stamp_to_ns(t.header.stamp) <= killed_ns for t in late), "frames sampled after the kill"
    assert "stale" in statuses[-1].trip_reason or "lost" in statuses[-1].trip_reason, statuses[-1].trip_reason
    print(f"\nrig_loop SIGKILL -> safety: {statuses[-1].trip_reason!r}")


@pytest.mark.parametrize("layout", ["composed"])
@pytest.mark.parametrize("graph_up", [{"stale_s": 1.0}], indirect=True)
def test_killing_the_safety_monitor_trips_the_compensator_and_the_motor_command_goes_to_zero(graph_up, ros_node):
    """The monitor runs in its own process; the composed loop goes on without it. The compensator
    (in the container, its executor the real-time EventsExecutor) trips itself when the monitor's
    status stops: the excitation ends and the plant receives zero commands."""
    procs, truths, statuses, spin = graph_up
    controller: list = []
    sub = subscription(ros_node, "controller_status", controller.append)
    try:
        _arm_and_excite(ros_node)
        wait_until(lambda: _loop_healthy(truths) and _monitor_sees_commanding(statuses), 60, spin,
                   "the compensator commanding and the safety monitor seeing it")
        os.kill(procs["safety_monitor"].pid, signal.SIGKILL)
        procs["safety_monitor"].popen.wait(timeout=10)
        wait_until(lambda: controller and "safety monitor silent" in controller[-1].message, 30, spin,
                   lambda: f"the compensator's trip (its last status: {controller[-1].message if controller else None!r})")
        assert not controller[-1].armed
        n = len(truths)
        wait_until(lambda: len(truths) > n + 300, 30, spin, "plant truths after the trip")
        # the command the plant held: zero from the first tick after the trip (give it 100 ticks of backlog)
        held = {t.motor_speed_command_rad_s for t in truths[n + 100:]}
        assert held == {0.0}, sorted(held)[:5]
        print(f"\nsafety monitor SIGKILL -> {controller[-1].message!r}")
    finally:
        ros_node.destroy_subscription(sub)


@pytest.mark.parametrize("layout", LAYOUTS)
# the monitor's stale timeout long enough that a sensor stream the separate layout leaves silent for
# over 1 s (seen at the monitor on a quiet machine, issue 14) does not end the run before a limit can
@pytest.mark.parametrize("graph_up", [{"stale_s": 5.0}], indirect=True)
def test_armed_compensator_driven_toward_the_end_stop_stops_before_any_limit_in_plant_truth(graph_up, ros_node, layout):
    """The largest excitation the compensator accepts, slow enough to run the actuator past its travel.

    At 0.3 Hz the clamp speed integrates to ±125 mm, beyond the ±100 mm end stop. Passive mode,
    armed: the excitation reaches the motor unopposed (a feedback law would oppose it; an LQG
    that samples every tick cancels most of a 0.3 Hz motor excitation). Two safety layers can
    end the run, whichever comes first, and the test accepts either, as long as no PlantTruth
    shows a quantity at or past its RIG.md §6 limit:
    - the monitor's prediction trips on a limit (the plant then holds zero motor speed);
    - the body rolls the LVDTs out of their range first (on the twin, after ~25 mm of actuator
      travel), and the compensator answers every invalid roll reading with zero speed; a
      compensator that lags its readings (the separate layout) does not answer them, and the
      monitor trips on the LVDT stream that has held no valid reading for its stale timeout.
    (A saturated command alone does not trip: the compensator clamps below the flow trip
    level, tests/safety/test_safety_core.py.)
    """
    procs, truths, statuses, spin = graph_up
    controller: list = []
    sub = subscription(ros_node, "controller_status", controller.append)
    try:
        _arm(ros_node)
    except TimeoutError as exc:
        if layout != "separate":
            raise
        # the compensator refusing to arm on stale readings is its correct answer; what this test
        # is about (the end stop) is then out of reach, and the composed case still tests it
        pytest.skip(f"separate layout behind its 1 kHz streams on this machine (issue 14): {exc}")
    r = call_service(ros_node, "set_excitation", service("set_excitation")[1].Request(
        profile="sine", amplitude=L.MAX_CONTROLLER_MOTOR_SPEED_RAD_S, frequency_hz=0.3, ramp_s=1.0), timeout_s=SERVICE_CALL_S)
    assert r.success, r.message
    n0 = len(truths)
    nan0 = controller[-1].nan_measurements if controller else 0

    def stopped_on_invalid_readings() -> bool:
        return bool(controller) and controller[-1].nan_measurements > nan0 + 100 \
            and controller[-1].motor_speed_command_rad_s == 0.0

    wait_until(lambda: statuses[-1].tripped or stopped_on_invalid_readings(), 90, spin,
               "a safety trip or the compensator stopping on out-of-range readings")
    ros_node.destroy_subscription(sub)
    if statuses[-1].tripped:
        reason = statuses[-1].trip_reason
        lvdt_out_of_range = reason.startswith(f"stale sensor stream: {topic('lvdt').name} ") and "invalid" in reason
        assert lvdt_out_of_range or any(lim.name in reason for lim in L.LIMITS), \
            f"tripped, but neither on a limit nor on out-of-range LVDTs: {reason}"
        # the test's own subscription may be seconds behind the graph (the separate layout under
        # load): the truths are judged up to the plant's stop, however late it arrives
        looked = [n0]

        def stop_seen() -> bool:   # only the truths that arrived since the last look
            new, looked[0] = truths[looked[0]:], len(truths)
            return any(t.safety_stop for t in new)
        wait_until(stop_seen, STOP_SEEN_S, spin, f"the plant's stop after the monitor's trip ({reason})")
    t_end = time.monotonic() + 2.0        # the aftermath: drive coasting, body ringing
    while time.monotonic() < t_end:
        spin()
    run = truths[n0:]
    assert run, "no truth during the run"
    flagged = [t for t in run if t.limit_flags]
    assert not flagged, f"limit flags {flagged[0].limit_flags:#x} at tick {flagged[0].sequence}; " \
                        f"trip: {statuses[-1].trip_reason}"
    worst = {}
    for t in run:
        q = L.monitored_quantities(t.actuator_displacement_m, t.actuator_speed_m_s, t.differential_pressure_pa)
        q["motor_speed"] = t.motor_speed_rad_s
        for name, v in q.items():
            worst[name] = max(worst.get(name, 0.0), abs(v) / L.limit_value(name))
    how = f"trip: {statuses[-1].trip_reason}" if statuses[-1].tripped else \
        f"compensator zero on {controller[-1].nan_measurements - nan0} out-of-range readings"
    print(f"\n{how}\npeak true fraction of each limit: " + ", ".join(f"{k} {v:.2f}" for k, v in worst.items()))
    assert max(worst.values()) < 1.0, worst
    if statuses[-1].tripped:
        assert any(t.safety_stop for t in run)
