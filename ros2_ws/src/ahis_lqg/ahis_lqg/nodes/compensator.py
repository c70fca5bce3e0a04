"""Node ``compensator``: the 1 kHz roll compensator (RIG.md §7) as a thin shell.

On every LvdtReading k: core tick (estimator update → law → limits) → one
MotorSpeedCommand with ``sequence`` = k. All arithmetic is in
:mod:`ahis_lqg.core.compensator`; this file converts messages and owns the
services, the watchdog and the status topic.

Excitation (``/compensator/set_excitation``, rad/s, additive): applied when armed
(closed-loop identification) or in passive mode (open-loop identification: the law
outputs zero and the excitation alone reaches the plant). A tripped safety status
stops everything, and so does a safety monitor gone silent: with no /safety/status for
``safety_timeout_s`` the compensator refuses to arm or excite, and an armed or exciting one
trips itself (zero command) — the monitor runs in a process of its own, and nothing else would
notice it had died.
"""
from __future__ import annotations

import functools
import math
import threading
import time

from ahis_common.paths import config_dir
from ahis_common.paramfile import ParameterFileError
from ahis_common.ros_parameters import load_node_configuration
from ahis_common.ros import publisher, service_server, stamp_from_ns, stamp_to_ns, subscription, run_loop_node, take_next
from ahis_common.topics import MAX_CATCH_UP_TICKS, TICK_PERIOD_S
from ahis_lqg.core import compensator as core
from ahis_plant_sim.core.profiles import ProfileError, ProfileSpec, make_profile, start_tick
from ahis_msgs.msg import ControllerStatus, MotorSpeedCommand
from rclpy.node import Node

WALL_STAMP_MIN_NS = 10**18
"""Stamps past this (2001-09-09) are wall clock (real time); lockstep stamps are emulated time from 0."""
DDS_LAG_MARGIN_NS = 150_000_000
"""What the separate layout's DDS path adds to a reading's age on a loaded machine (tens of ms measured)."""
MAX_READING_AGE_NS = int(MAX_CATCH_UP_TICKS * TICK_PERIOD_S * 1e9) + DDS_LAG_MARGIN_NS
"""Real time: a reading older than this (wall clock against its stamp) is not answered. A late plant
publishes frames up to MAX_CATCH_UP_TICKS periods late, and DDS adds its lag; a reading older than
both means this process is far behind, and the plant's command watchdog is what stops the motor then."""
MAX_PREDICTED_GAP_TICKS = 100
"""Longest gap in the reading sequence the estimator is stepped through: 100 ms, the plant's
command watchdog (plant.yaml); it bounds the catch-up work of one reading to a few ms."""
STATUS_TIMER_SLACK = 1.5
"""The status timer publishes once the stream's handler has not for this many status periods: a
stream status late by jitter is not doubled, and a silent stream's statuses resume within 2.5."""
MAX_QUEUED_SAFETY_STATUSES = 10
"""Statuses taken at most before judging the monitor's silence (the topic keeps only the newest)."""

SCHEMA = core.CONFIG_SCHEMA
"""The node's parameters (one definition, in the core: the offline studies build from the same file)."""
WRITABLE = ("watchdog_s",)
"""Keys ``ros2 param set`` may change while running (the others are read-only)."""


def _under_lock(method):
    """``method`` run holding the node's lock (why there is one: ``CompensatorNode.__init__``)."""
    @functools.wraps(method)
    def locked(self, *args):
        with self._lock:
            return method(self, *args)
    return locked


class CompensatorNode(Node):
    def __init__(self, **node_options) -> None:
        """``node_options``: rclpy Node keywords (a container passes ``cli_args``, ``use_global_arguments``)."""
        super().__init__("compensator", **node_options)
        # watchdog_s is read at every status tick: a ROS parameter set takes effect at once
        self.cfg = load_node_configuration(self, SCHEMA, config_dir("ahis_lqg") / "compensator.yaml", "compensator",
                                           writable=dict.fromkeys(WRITABLE)).values   # read at each tick
        self.ts = TICK_PERIOD_S
        # composed layout: on_readings runs in the plant's tick thread (in-process delivery),
        # services and the status timer in the executor's; this lock keeps the law, the
        # excitation and the counters consistent between them (re-entrant: services call on_status)
        self._lock = threading.RLock()
        self.config_error = ""
        lqg, info = None, {"preset": ""}
        try:
            lqg, info = core.lqg_law_for(self.cfg["preset"], self.ts, self.cfg["q33"], self.cfg["noise"])
        except (ParameterFileError, ValueError) as exc:
            self.config_error = f"lqg law rejected: {exc}"
            self.get_logger().error(self.config_error + " — staying passive, arming refused")
        self.preset = info["preset"]
        self.comp = core.build(self.cfg, self.ts, lqg, info)
        mode = self.cfg["mode"]
        if mode != "passive" and not (mode == "lqg" and lqg is None):
            self.comp.set_mode(mode)
        self._out = MotorSpeedCommand()
        self.pub_cmd = publisher(self, "motor_command")
        self.pub_status = publisher(self, "controller_status")
        self.sub_lvdt = subscription(self, "lvdt", self.on_readings, drain=100, batched=True)
        self.last_safety_s: float | None = None   # monotonic time of the last /safety/status
        self.started_s = time.monotonic()
        self.monitor_lost = False
        self.sub_safety = subscription(self, "safety_status", self.on_safety)
        self.srv_mode = service_server(self, "set_mode", self.on_set_mode)
        self.srv_arm = service_server(self, "arm", self.on_arm)
        self.srv_exc = service_server(self, "set_excitation", self.on_set_excitation)
        # the stream's own handler publishes the status every _status_every readings, after the
        # command (composed layout: in the tick thread, so no executor callback builds it while the
        # tick waits for the GIL or this lock); the timer makes the checks a silent stream needs and
        # publishes when the stream has not for STATUS_TIMER_SLACK periods
        self._status_period_s = 1.0 / self.cfg["status_rate_hz"]
        self._status_every = max(1, round(self._status_period_s / self.ts))
        self._readings_since_status = 0
        self._stream_status_s = -math.inf
        self.timer = self.create_timer(self._status_period_s, self._on_status_timer)
        self.profile = None
        self.profile_start_s = 0.0
        self.profile_start_seq = None
        self.last_seq: int | None = None
        self.last_stamp_s = 0.0
        self.last_rx_wall = None
        self.missed = 0
        self.backlog_skipped = 0      # readings taken by the estimator only, not answered
        self.too_old = 0              # ... of which the newest of its batch, older than MAX_READING_AGE_NS
        self._too_old_reported = 0
        self.compute_s = 0.0
        self.compute_max_s = 0.0
        self.latency_s = 0.0
        self.last_result = None
        self.stale = False
        self.message = self.config_error
        self.get_logger().info(f"compensator ready: mode {self.comp.mode}, preset {self.preset or '-'}, "
                               f"command clamp ±{self.comp.max_motor_speed_rad_s:.1f} rad/s")

    # ------------------------------------------------------------- stream
    def on_readings(self, msgs) -> None:
        """The readings of one wake-up, oldest first: a backlog (queued while this process was
        descheduled) updates the estimator with every reading, and only the newest is answered
        with a command; the plant held the last command meanwhile, and a command computed for
        an old reading would arrive later still."""
        with self._lock:
            for msg in msgs[:-1]:
                if self._sequence_step(msg):
                    self.comp.observe_si(msg.roll_angle_rad if msg.valid else math.nan)
                    self.backlog_skipped += 1
            newest = msgs[-1]
            if self._sequence_step(newest):
                if self._too_old(newest):
                    self.comp.observe_si(newest.roll_angle_rad if newest.valid else math.nan)
                    self.backlog_skipped += 1
                    self.too_old += 1
                else:
                    self._on_reading(newest)

    def _too_old(self, msg) -> bool:
        """A wall-clock-stamped (real-time) reading older than MAX_READING_AGE_NS: a command for it
        would act on a state long gone. Not answered: the plant's command watchdog stops the motor."""
        stamp_ns = stamp_to_ns(msg.header.stamp)
        return stamp_ns > WALL_STAMP_MIN_NS and time.time_ns() - stamp_ns > MAX_READING_AGE_NS

    def _sequence_step(self, msg) -> bool:
        """Account for a gap before ``msg``; False for a reading older than the last one handled."""
        seq = int(msg.sequence)
        if self.last_seq is not None:
            if seq <= self.last_seq:
                return False
            if seq > self.last_seq + 1:
                gap = seq - self.last_seq - 1
                self.missed += gap
                # the estimator steps once per TICK, not per reading; a gap longer than the
                # watchdog is a stale stream anyway
                self.comp.predict_through(min(gap, MAX_PREDICTED_GAP_TICKS))
        self.last_seq = seq
        return True

    def _on_reading(self, msg) -> None:
        rx_wall_ns = time.time_ns()
        seq = int(msg.sequence)
        stamp_ns = stamp_to_ns(msg.header.stamp)
        t_s = stamp_ns * 1e-9
        exc = 0.0
        if self.profile is not None:
            if self.profile_start_seq is None:
                self.profile_start_seq, self.profile_start_s = seq, t_s
            exc = self.profile(t_s - self.profile_start_s)
        roll = msg.roll_angle_rad if msg.valid else math.nan
        t0 = time.perf_counter()
        res = self.comp.tick_si(roll, exc)
        self.compute_s = time.perf_counter() - t0
        self.compute_max_s = max(self.compute_max_s, self.compute_s)
        out = self._out      # one message reused: in-process readers must not keep it (ahis_common.ros)
        out.header.stamp = msg.header.stamp
        out.sequence = seq
        out.motor_speed_rad_s = res.motor_speed_rad_s
        out.excitation_rad_s = res.excitation_rad_s
        self.pub_cmd.publish(out)
        now_ns = time.time_ns()
        # realtime: stamp is wall time; lockstep: stamp is emulated time, so use receipt → publish
        self.latency_s = (now_ns - stamp_ns) * 1e-9 if abs(now_ns - stamp_ns) < 10e9 else (now_ns - rx_wall_ns) * 1e-9
        self.last_stamp_s, self.last_rx_wall = t_s, time.monotonic()
        self.last_result = res
        if self.stale:
            self.stale = False
        self._readings_since_status += 1
        if self._readings_since_status >= self._status_every:
            self._readings_since_status = 0
            self._stream_status_s = time.monotonic()
            self._publish_status()

    @_under_lock
    def on_safety(self, msg) -> None:
        self.last_safety_s = time.monotonic()
        if self.monitor_lost:
            self.monitor_lost = False
            self.get_logger().info("safety monitor status again" + (": trip cleared, arm to resume" if not msg.tripped else ""))
        was = self.comp.tripped
        self.comp.trip(bool(msg.tripped))
        if msg.tripped and not was:
            self.profile = None    # a reset must not bring the excitation back (passive mode plays it)
            self.message = f"safety tripped ({msg.trip_reason}): disarmed, excitation stopped"
            self.get_logger().warning(self.message)
            self.on_status()

    def _monitor_silence_s(self) -> float | None:
        """Seconds without a safety status (since the start when none came) if no status came
        within ``safety_timeout_s``; None when one did, or when none is required (0)."""
        timeout = self.cfg["safety_timeout_s"]
        if timeout <= 0 or (self.last_safety_s is not None and time.monotonic() - self.last_safety_s <= timeout):
            return None
        # statuses that arrived while this process was held up count: take them before judging
        for _ in range(MAX_QUEUED_SAFETY_STATUSES if self.sub_safety is not None else 0):
            taken = take_next(self.sub_safety)
            if taken is None:
                break
            self.on_safety(taken[0])
        now = time.monotonic()
        if self.last_safety_s is not None and now - self.last_safety_s <= timeout:
            return None
        return now - (self.started_s if self.last_safety_s is None else self.last_safety_s)

    def _monitor_refusal(self, what: str) -> str | None:
        silence = self._monitor_silence_s()
        if silence is None:
            return None
        heard = "no safety status yet" if self.last_safety_s is None else "no safety status"
        return (f"{what} refused: {heard} for {silence * 1e3:.0f} ms, more than safety_timeout_s "
                f"{self.cfg['safety_timeout_s'] * 1e3:g} ms (is the safety monitor running?)")

    # ----------------------------------------------------------- services
    def on_set_mode(self, request, response):
        # the design (Riccati solutions, a file read) runs outside the lock: the tick must not wait for it
        mode, preset = request.mode.strip(), request.preset.strip()
        designed: tuple | Exception | None = None
        if mode == "lqg" and preset and preset != self.preset:
            try:
                designed = core.lqg_law_for(preset, self.ts, self.cfg["q33"], self.cfg["noise"])
            except (ParameterFileError, ValueError) as exc:
                designed = exc
        with self._lock:
            return self._on_set_mode(mode, designed, response)

    def _on_set_mode(self, mode: str, designed, response):
        law = None
        try:
            if mode not in core.MODES:
                raise core.CompensatorError(f"unknown mode {mode!r}; known: {', '.join(core.MODES)}")
            if isinstance(designed, Exception):
                raise designed
            if designed is not None:
                law, info = designed
            elif mode == "lqg" and self.comp.laws["lqg"] is None:
                raise core.CompensatorError(f"no valid lqg law ({self.config_error or 'none loaded'}); "
                                            "give a preset or a parameter file")
            self.comp.set_mode(mode, law)
            if law is not None:
                # a compensator file may lower the clamp; a preset restores the node's own
                self.comp.set_command_limit(core.command_limit(self.cfg["max_motor_speed_rad_s"], info))
                self.preset = info["preset"]
                self.config_error = ""
            response.success = True
            response.message = f"mode {mode}" + (f", preset {self.preset}" if mode == "lqg" else "")
        except (ParameterFileError, ValueError) as exc:
            response.success = False
            response.message = str(exc)
            self.get_logger().error(f"set_mode refused: {exc}")
        response.mode, response.preset = self.comp.mode, self.preset
        return self._reported(response)

    @_under_lock
    def on_arm(self, request, response):
        try:
            if request.data and self.config_error and self.comp.mode in ("passive", "lqg") \
                    and self.comp.laws["lqg"] is None:
                raise core.CompensatorError(f"arming refused: {self.config_error}")
            if request.data and self.last_rx_wall is None and self.too_old:
                # readings arrive and none was answered, so the watchdog below has no time to go by
                raise core.CompensatorError(f"arming refused: no roll reading answered yet; {self.too_old} arrived "
                                            f"older than {MAX_READING_AGE_NS * 1e-6:g} ms (this process is behind "
                                            "the stream: stale)")
            if request.data and self.stale:
                age_ms = (time.monotonic() - self.last_rx_wall) * 1e3
                raise core.CompensatorError(f"arming refused: no roll measurement for {age_ms:.0f} ms, more than "
                                            f"the {self.cfg['watchdog_s'] * 1e3:g} ms watchdog (stale)")
            refusal = self._monitor_refusal("arming") if request.data else None
            if refusal:
                raise core.CompensatorError(refusal)
            self.comp.arm(bool(request.data))
            response.success, response.message = True, "armed" if request.data else "disarmed"
        except core.CompensatorError as exc:
            response.success, response.message = False, str(exc)
        return self._reported(response)

    def _reported(self, response):
        """``response``, its message kept as the status message and the status published at once."""
        self.message = response.message
        self.on_status()
        return response

    @_under_lock
    def on_set_excitation(self, request, response):
        try:
            refusal = self._monitor_refusal("excitation") if request.profile != "none" else None
            if refusal:
                raise ProfileError(refusal)
            spec = ProfileSpec(request.profile, request.amplitude, request.offset, request.frequency_hz,
                               request.start_hz, request.stop_hz, request.duration_s,
                               tuple(request.frequencies_hz), request.file_path, request.ramp_s,
                               request.start_time_s)
            prof = make_profile(spec, amplitude_limit=self.comp.max_motor_speed_rad_s, unit="rad/s").value
            if request.profile == "none":
                self.profile = None
                response.start_time_s, response.start_sequence = 0.0, 0
            else:
                next_seq = (self.last_seq + 1) if self.last_seq is not None else 0
                if request.start_time_s > 0:
                    # the shared bounds (finite, not beyond MAX_START_LEAD_S ahead); a past start plays now
                    start_tick(request.start_time_s, int(round(self.last_stamp_s / self.ts)) + 1, self.ts, past="clamp")
                    self.profile_start_s = request.start_time_s
                    self.profile_start_seq = next_seq + max(0, int(round((request.start_time_s - self.last_stamp_s) / self.ts)) - 1)
                else:
                    self.profile_start_s = self.last_stamp_s + self.ts if self.last_seq is not None else 0.0
                    self.profile_start_seq = next_seq if self.last_seq is not None else None
                self.profile = prof
                response.start_time_s = float(self.profile_start_s)
                response.start_sequence = int(self.profile_start_seq or 0)
            response.success, response.message = True, f"excitation {request.profile}"
        except ProfileError as exc:
            response.success, response.message = False, str(exc)
        return response

    # ------------------------------------------------------------- status
    @_under_lock
    def on_status(self) -> None:
        """The checks, then the status at once (a service's answer, a trip)."""
        self._check_silences()
        self._publish_status()

    @_under_lock
    def _on_status_timer(self) -> None:
        self._check_silences()
        if time.monotonic() - self._stream_status_s >= STATUS_TIMER_SLACK * self._status_period_s:
            self._publish_status()

    def _check_silences(self) -> None:
        """The monitor's silence (trip), the sensor stream's (one zero command), readings too old."""
        if (self.comp.armed or self.profile is not None) and not self.comp.tripped:
            silence = self._monitor_silence_s()
            if silence is not None:
                self.monitor_lost = True
                self.comp.trip(True)
                self.profile = None    # as on a monitor's trip (on_safety)
                self.message = (f"safety monitor silent for {silence * 1e3:.0f} ms (safety_timeout_s "
                                f"{self.cfg['safety_timeout_s'] * 1e3:g} ms): tripped, disarmed, excitation stopped")
                self.get_logger().error(self.message)
        if self.last_rx_wall is not None and time.monotonic() - self.last_rx_wall > self.cfg["watchdog_s"]:
            if not self.stale:
                self.stale = True
                zero = MotorSpeedCommand()
                zero.header.stamp = stamp_from_ns(time.time_ns())
                zero.sequence = self.last_seq or 0
                self.pub_cmd.publish(zero)  # lost sensor stream -> zero motor speed, reported
        if self.too_old != self._too_old_reported:
            self._too_old_reported = self.too_old
            self.get_logger().warning(f"{self.too_old} readings arrived older than "
                                      f"{MAX_READING_AGE_NS * 1e-6:g} ms and were not answered "
                                      "(this process cannot keep up with the stream)", throttle_duration_sec=5.0)

    def _publish_status(self) -> None:
        s = ControllerStatus()
        s.header.stamp = self.get_clock().now().to_msg()
        s.mode, s.preset, s.armed = self.comp.mode, self.preset, self.comp.armed
        s.state_estimate = [float(v) for v in self.comp.state_estimate]
        r = self.last_result
        s.motor_speed_command_rad_s = r.motor_speed_rad_s if r else 0.0
        s.unsaturated_command_rad_s = r.unsaturated_rad_s if r else 0.0
        s.saturated = bool(r.saturated) if r else False
        s.saturation_count = self.comp.saturation_count
        s.compute_time_s, s.compute_time_max_s = self.compute_s, self.compute_max_s
        self.compute_max_s = 0.0
        s.latency_s = self.latency_s
        s.missed_samples = self.missed
        s.backlog_readings = self.backlog_skipped
        s.nan_measurements = self.comp.nan_count
        s.stale_measurement = self.stale
        s.last_sequence = self.last_seq or 0
        s.safety_status_age_s = -1.0 if self.last_safety_s is None else time.monotonic() - self.last_safety_s
        s.message = self.message
        self.pub_status.publish(s)

    def close(self) -> None:
        zero = MotorSpeedCommand()
        zero.sequence = self.last_seq or 0
        self.pub_cmd.publish(zero)


def main(args=None) -> int:
    return run_loop_node(CompensatorNode, args)
