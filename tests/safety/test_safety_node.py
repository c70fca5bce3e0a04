"""safety_monitor as a real process: latched status, trip on a limit, reset policy, stale streams, bad config."""
from __future__ import annotations

import math
import os

import pytest
import rclpy
import yaml

from ahis_bringup.graphcheck import wait_for_subscribers
from ahis_common import limits as L
from ahis_common import scheduling
from ahis_common.paths import share_dir
from ahis_common.ros import call_service, publisher, subscription
from ahis_common.topics import service as service_of, topic
from harness import wait_until
from timeouts import DISCOVERY_S, SERVICE_CALL_S

pytestmark = [pytest.mark.ros, pytest.mark.solo]

SAFETY_CONFIG = share_dir("ahis_safety") / "config" / "safety.yaml"
FLOW_MOTOR = L.motor_speed_from_actuator_speed(L.LIMIT_BY_NAME["volumetric_flow"].limit / L.ACTUATOR_AREA_M2)


class Probe:
    """Publishers of the rig inputs and the monitor's outputs, on the test's node."""

    def __init__(self, node):
        self.node = node
        self.statuses, self.diags = [], []
        self.pubs = {k: publisher(node, k) for k in ("motor_command", "pressure", "lvdt", "controller_status")}
        self.subs = [subscription(node, "safety_status", self.statuses.append),
                     subscription(node, "diagnostics", self.diags.append)]
        self.seq = 0

    def close(self):
        for s in self.subs:
            self.node.destroy_subscription(s)
        for p in self.pubs.values():
            self.node.destroy_publisher(p)

    def spin(self):
        rclpy.spin_once(self.node, timeout_sec=0.02)

    def tick(self, command_rad_s: float = 0.0, dp_pa: float = 0.0):
        self.seq += 1
        m = topic("motor_command").msg_class(sequence=self.seq, motor_speed_rad_s=float(command_rad_s))
        self.pubs["motor_command"].publish(m)
        self.pubs["pressure"].publish(topic("pressure").msg_class(sequence=self.seq, differential_pa=float(dp_pa),
                                                                  valid=True))
        self.pubs["lvdt"].publish(topic("lvdt").msg_class(sequence=self.seq, valid=True))

    def latest(self):
        return self.statuses[-1] if self.statuses else None


@pytest.fixture
def monitor(launcher, ros_node):
    proc = launcher.node("safety_monitor")
    launcher.wait_ready(["safety_monitor"])
    probe = Probe(ros_node)
    for key in probe.pubs:   # each topic matches on its own: a stream still unmatched reads as silent
        assert wait_for_subscribers(ros_node, topic(key).name, timeout_s=DISCOVERY_S), key
    wait_until(lambda: probe.latest() is not None, 30, probe.spin, "the latched SafetyStatus")
    yield probe, proc
    probe.close()


def test_status_is_latched_untripped_with_every_limit_at_start(monitor):
    probe, _proc = monitor
    st = probe.latest()
    assert not st.tripped and list(st.names) == [lim.name for lim in L.LIMITS]
    assert list(st.limits) == pytest.approx([lim.limit for lim in L.LIMITS])


def test_every_thread_of_the_monitor_runs_at_its_real_time_priority(monitor):
    # a normal-priority monitor beside the real-time loop and one CPU hog was descheduled long
    # enough for false stale trips (benchmarks/stream_silence.py); DDS's receive threads count too
    _probe, proc = monitor
    expected = yaml.safe_load(SAFETY_CONFIG.read_text())["safety_monitor"]["ros__parameters"]["scheduling_priority"]
    if "SCHED_FIFO refused" in proc.output():
        pytest.skip("this machine refuses SCHED_FIFO (no CAP_SYS_NICE)")
    tids = [int(t) for t in os.listdir(f"/proc/{proc.pid}/task")]
    assert len(tids) > 3, tids     # the executor's thread and DDS's
    policies = {tid: scheduling.policy(tid) for tid in tids}
    assert set(policies.values()) == {(os.SCHED_FIFO, expected)}, policies


def test_command_past_the_trip_level_latches_and_reset_follows_the_policy(monitor, ros_node, launcher):
    probe, proc = monitor
    for _ in range(5):
        probe.tick(0.5 * FLOW_MOTOR)
    probe.tick(0.95 * FLOW_MOTOR)
    wait_until(lambda: probe.latest().tripped, 20, probe.spin, "a tripped SafetyStatus")
    st = probe.latest()
    assert "volumetric_flow" in st.trip_reason and st.level == st.TRIP
    wait_until(lambda: any(any(s.message.startswith("TRIPPED") for s in d.status) for d in probe.diags),
               20, probe.spin, "a TRIPPED /diagnostics entry")
    _name, trigger = service_of("safety_reset")
    refused = call_service(ros_node, "safety_reset", trigger.Request(), timeout_s=SERVICE_CALL_S)
    assert not refused.success and "disarm" in refused.message
    for _ in range(10):
        probe.tick(0.0)
        probe.spin()
    accepted = call_service(ros_node, "safety_reset", trigger.Request(), timeout_s=SERVICE_CALL_S)
    assert accepted.success, accepted.message
    wait_until(lambda: not probe.latest().tripped, 20, probe.spin, "an untripped status after the reset")
    assert proc.alive()


def test_armed_controller_with_silent_sensors_trips_as_stale(monitor):
    probe, _proc = monitor
    probe.pubs["controller_status"].publish(topic("controller_status").msg_class(mode="lqg", armed=True))
    probe.tick(0.0)
    wait_until(lambda: probe.latest().tripped, 20, probe.spin, "a stale-stream trip")
    assert "stale" in probe.latest().trip_reason


def test_non_finite_pressure_trips_and_the_node_stays_alive(monitor):
    probe, proc = monitor
    probe.tick(0.0, dp_pa=math.nan)
    wait_until(lambda: probe.latest().tripped, 20, probe.spin, "a non-finite trip")
    assert "non-finite" in probe.latest().trip_reason and proc.alive()


def test_a_bad_params_file_is_refused_naming_file_and_line(launcher, tmp_path):
    bad = tmp_path / "safety.yaml"
    bad.write_text("safety_monitor:\n  ros__parameters:\n    trip_fraction: 0.9\n    prediction_horizon_s: -1\n")
    proc = launcher.node("safety_monitor", params_file=bad)
    assert proc.popen.wait(timeout=60) == 2
    assert f"{bad}:4" in proc.output() and "prediction_horizon_s" in proc.output()
