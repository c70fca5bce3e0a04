"""``safety_monitor``: RIG.md §5 quantities vs the §6 limits, latched trip, /diagnostics.

Thin shell around :class:`ahis_safety.core.monitor.SafetyMonitor` (the design,
why it is conservative, and the reset policy are documented there).

Subscribes: /rig/motor_speed_command, /sensors/pressure, /sensors/lvdt (the 1 kHz
streams, taken every ``stream_period_s`` by a thread of their own that also runs the
stale-stream watchdog), /compensator/status (armed), /experiment/progress (a new run
zeroes peaks and the displacement integral).
Publishes: /safety/status (SafetyStatus, transient-local: latched for late
joiners, at ``status_rate_hz`` and at once on a trip or reset) and /diagnostics.
Service: /safety/reset (std_srvs/Trigger) — the only way to clear a trip.
"""
from __future__ import annotations

import math
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from ahis_common.cdr import HEADER_STAMP, ScalarReader
from ahis_common.paths import config_dir
from ahis_common.ros_parameters import load_node_configuration
from ahis_common.ros import PolledStreams, publisher, run_node, service_server, stamp_from_ns, subscription
from ahis_common.scheduling import fifo_process
from ahis_common.topics import topic
from ahis_safety.core.diagnostics import diagnostic_entries
from ahis_safety.core.monitor import SCHEMA, WRITABLE, SafetyConfig, SafetyConfigError, SafetyMonitor, Trip

RUNNING_STATES = ("starting", "settling", "recording")
# what the core judges of each 1 kHz stream, read from the raw message (ahis_common.cdr)
MOTOR_COMMAND = ScalarReader(topic("motor_command").msg_class, ("motor_speed_rad_s", "sequence") + HEADER_STAMP)
PRESSURE = ScalarReader(topic("pressure").msg_class, ("differential_pa", "valid") + HEADER_STAMP)
LVDT = ScalarReader(topic("lvdt").msg_class,
                    ("roll_angle_rad", "left_displacement_m", "right_displacement_m", "valid") + HEADER_STAMP)


class SafetyMonitorNode(Node):
    def __init__(self, own_process: bool = False, **node_options) -> None:
        """``own_process``: this node is its process's only one (its ``main``), so it may set the
        whole process's scheduling (``scheduling_priority``); built beside others, in a test or
        a container, it leaves the process as it is."""
        super().__init__("safety_monitor", **node_options)
        # the core is shared by the stream thread (readings, watchdog) and the executor's callbacks
        self._lock = threading.Lock()
        conf = load_node_configuration(self, SCHEMA, config_dir("ahis_safety") / "safety.yaml", "safety_monitor",
                                       writable={WRITABLE[0]: self._set_trip_fraction})
        cfg, path = conf.values, conf.source
        try:
            self.core = SafetyMonitor(SafetyConfig.from_parameters(cfg), started_s=time.monotonic())
        except SafetyConfigError as exc:
            raise ValueError(f"{path}: {exc}") from None
        self.status_msg_class = topic("safety_status").msg_class
        self.status_pub = publisher(self, "safety_status")
        self.diag_pub = publisher(self, "diagnostics")
        # The 1 kHz streams and the watchdog are off the executor: each of its wake-ups rebuilds
        # the wait set over all ~40 of the node's entities (parameter services, timers, QoS
        # event handlers), ~1 ms of CPU on a slow afternoon (idle, no streams: 11.5 % of a core
        # with the watchdog a 100 Hz timer, 5.1 % at 40 Hz); with the streams on it as well,
        # 31 % of a core, and 18 % with them here (benchmarks/safety_monitor_cpu.py).
        # The thread judges the readings it took before it judges their silence, so a backlog
        # of this node's own is never a stale stream.
        self.streams = PolledStreams(self, cfg["stream_period_s"], after_poll=self.on_watchdog)
        self.streams.subscribe("motor_command", self.on_motor_command, raw=True)
        self.streams.subscribe("pressure", self.on_pressure, raw=True)
        self.streams.subscribe("lvdt", self.on_lvdt, raw=True)
        self._next_watchdog_s = 0.0
        subscription(self, "controller_status", self.on_controller)
        subscription(self, "sweep_progress", self.on_progress)
        service_server(self, "safety_reset", self.on_reset)
        self.create_timer(1.0 / cfg["status_rate_hz"], self.publish_status)
        self.create_timer(1.0 / cfg["diagnostics_rate_hz"], self.publish_diagnostics)
        self.publish_status()
        self.get_logger().info(f"safety monitor up: trip at {cfg['trip_fraction']:.0%} of each limit, "
                               f"horizon {cfg['prediction_horizon_s'] * 1e3:.0f} ms, "
                               f"stale timeout {cfg['stale_timeout_s'] * 1e3:.0f} ms, "
                               f"{self._raise_priority(cfg['scheduling_priority'], own_process)}")
        self.streams.start()   # after the scheduling: the thread inherits it

    def close(self) -> None:
        self.streams.close()

    def _set_trip_fraction(self, value: float) -> None:
        with self._lock:
            self.core.set_trip_fraction(value)

    def _raise_priority(self, priority: int, own_process: bool) -> str:
        # A normal-priority monitor on a loaded two-core machine is descheduled for hundreds of ms
        # (benchmarks/stream_silence.py: up to 0.6 s beside one CPU hog and the real-time loop),
        # and while its DDS receive threads wait the streams look silent to its watchdog: a false
        # stale trip. Every thread, DDS's included, so that readings are received as well as judged.
        if priority == 0:
            return "normal scheduling"
        if not own_process:
            return f"scheduling left to the host process (scheduling_priority {priority} applies when run alone)"
        try:
            fifo_process(priority)
        except OSError as exc:
            self.get_logger().warning(f"scheduling_priority {priority}: SCHED_FIFO refused ({exc}); "
                                      "normal scheduling: a loaded machine can delay readings into stale trips")
            return "normal scheduling (SCHED_FIFO refused)"
        return f"SCHED_FIFO priority {priority}"

    # stream thread: read the serialized message, call the core, publish at once on a trip
    def on_motor_command(self, data: bytes) -> None:
        speed, sequence, sec, nsec = MOTOR_COMMAND.read(data)
        with self._lock:
            trip = self.core.on_motor_command(speed, sequence, time.monotonic(), sec * 1_000_000_000 + nsec)
        self._tripped_now(trip)

    def on_pressure(self, data: bytes) -> None:
        dp, valid, sec, nsec = PRESSURE.read(data)
        with self._lock:
            trip = self.core.on_pressure(dp, time.monotonic(), sec * 1_000_000_000 + nsec, valid)
        self._tripped_now(trip)

    def on_lvdt(self, data: bytes) -> None:
        roll, left, right, valid, sec, nsec = LVDT.read(data)
        with self._lock:
            trip = self.core.on_lvdt(roll, left, right, time.monotonic(), sec * 1_000_000_000 + nsec, valid)
        self._tripped_now(trip)

    def on_watchdog(self) -> None:
        now = time.monotonic()
        if now < self._next_watchdog_s:
            return
        self._next_watchdog_s = now + self.core.config.watchdog_period_s
        with self._lock:
            trip = self.core.check_watchdogs(now, self.get_clock().now().nanoseconds)
        self._tripped_now(trip)

    # executor callbacks
    def on_controller(self, msg) -> None:
        with self._lock:
            self.core.on_controller(bool(msg.armed))

    def on_progress(self, msg) -> None:
        if msg.state not in RUNNING_STATES or not msg.run_name:
            return
        with self._lock:
            new_run = msg.run_name != self.core.run_name
            if new_run:
                self.core.start_run(msg.run_name)
        if new_run:
            self.get_logger().info(f"run {msg.run_name!r} started: peaks and displacement estimate zeroed")

    def on_reset(self, request, response):
        with self._lock:
            answer = self.core.reset(time.monotonic())
        response.success, response.message = answer.success, answer.message
        if answer.success:   # rclpy forbids two severities at one call site
            self.get_logger().info(answer.message)
        else:
            self.get_logger().warning(answer.message)
        self.publish_status()
        return response

    def _tripped_now(self, trip: Trip | None) -> None:
        if trip is None:
            return
        self.publish_status()
        self.get_logger().error(f"TRIP: {trip.reason}")
        self.publish_diagnostics()

    # outputs
    def publish_status(self) -> None:
        with self._lock:
            snap = self.core.snapshot()
        msg = self.status_msg_class()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.level = snap.level
        msg.tripped = snap.tripped
        if snap.trip is not None:
            msg.trip_reason = snap.trip.reason
            msg.trip_stamp = stamp_from_ns(snap.trip.stamp_ns)
        msg.names = snap.names
        msg.units = snap.units
        msg.values = [float(v) if math.isfinite(v) else float("nan") for v in snap.values]
        msg.peaks = [float(v) for v in snap.peaks]
        msg.warn_levels = [float(v) for v in snap.warn_levels]
        msg.trip_levels = [float(v) for v in snap.trip_levels]
        msg.limits = [float(v) for v in snap.limits]
        self.status_pub.publish(msg)

    def publish_diagnostics(self) -> None:
        with self._lock:
            snap = self.core.snapshot(time.monotonic())
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        for e in diagnostic_entries(snap, self.get_name()):
            arr.status.append(DiagnosticStatus(
                level=bytes([e.level]), name=e.name, message=e.message, hardware_id=e.hardware_id,
                values=[KeyValue(key=k, value=v) for k, v in e.values]))
        self.diag_pub.publish(arr)


EXECUTOR_ENV = "AHIS_MONITOR_EXECUTOR"
"""``events`` (default) or ``single``: the executor of the monitor's own process. The streams and
the stale watchdog run on their own thread either way; the executor serves the controller status,
the run progress, the reset service, parameters and the status timers. The SingleThreadedExecutor
took 7.9–8.2 % of a core for that, the EventsExecutor 2.3–2.8 % (armed real-time loop,
``ahis bench loop`` beside ``benchmarks/graph_cpu.py --threads``, 2 runs each, 2026-12-25)."""


def main(args=None) -> int:
    # the process that judges the streams: a reader joining must not stall its receiving
    # (with shared memory: ~333 ms silences and stale trips, benchmarks/reader_join.py)
    return run_node(lambda: SafetyMonitorNode(own_process=True), args, executor_env=EXECUTOR_ENV, loopback_udp=True)


if __name__ == "__main__":
    raise SystemExit(main())
