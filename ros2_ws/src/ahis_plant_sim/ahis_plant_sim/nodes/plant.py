"""plant: the emulated rig (docs/ARCHITECTURE.md, "The tick and the clock").

Publishes AdcFrame k (and PlantTruth k, and /clock in lockstep) every tick; consumes
MotorSpeedCommand and DisturbanceCommand. The physics is ahis_plant_sim.core.rig.

- realtime: a dedicated thread ticks at 1 kHz on the steady clock (time.monotonic_ns)
  with absolute deadlines: sleep until ``realtime_spin_s`` before the deadline, then spin
  on the clock (a real-time tick thread only; at normal scheduling it only sleeps). Frame
  k is the state at t_k, stamped with t_k's wall time; commands are latest-value-held and
  apply from the next step. A late tick publishes every frame it
  owes, back to back (a real rig's board samples on its own clock and the host reads
  the backlog: a late host delays commands, it does not lose samples); only a stall of
  more than ``MAX_CATCH_UP_TICKS`` skips frames (the missed ticks). No logging and no
  message construction in the loop.
- lockstep: frame k is published, then the plant waits for the commands with
  sequence == k of every stream in ``lockstep_wait_for`` or ``lockstep_timeout_s``
  (a missed deadline, last value held), steps, and publishes k+1; stamp = k·Ts.

Safety: a tripped SafetyStatus forces zero motor speed; so does the command watchdog
(no MotorSpeedCommand for ``command_watchdog_s`` after the first one). The reason is
in PlantTruth.stop_reason. NaN/inf commands are ignored and counted; commands past
the limits are saturated and flagged (PlantTruth.limit_flags).
"""
from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from ahis_common.paramfile import Field
from ahis_common.ros import (count_subscribers, publisher, request_shutdown, run_loop_node, run_node,
                              set_loop_process_priority, set_loop_thread_priority, subscription, use_fast_heartbeats,
                              wait_for_observers)
from ahis_common.ros_parameters import params_files
from ahis_common.scheduling import PRIORITY_BOUNDS, quick_gil_handover
from ahis_common.topics import MAX_CATCH_UP_TICKS, TICK_PERIOD_S, topic
from ahis_plant_sim.core.parameters import load_rig_parameters
from ahis_plant_sim.core.rig import PLANT_MODELS, RigEmulator
from ahis_plant_sim.core.sensors import load_sensor_config
from ahis_plant_sim.nodes._params import data_file, load_node_config

WAITABLE = ("motor_command", "disturbance_command")


def _check_wait_for(value) -> str | None:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        return f"must be a list of topic keys from {', '.join(WAITABLE)}"
    bad = [v for v in value if v not in WAITABLE]
    return f"unknown stream(s) {', '.join(bad)}; known: {', '.join(WAITABLE)}" if bad else None


SCHEMA = {
    "plant_model": Field("str", choices=PLANT_MODELS, doc="identified (the RIG.md §8 digital twin) | physical (RIG.md §3-5)"),
    "clock_mode": Field("str", choices=("realtime", "lockstep"), doc="realtime (1 kHz on the steady wall clock) | lockstep (emulated time, publishes /clock)"),
    "seed": Field("int", check="nonnegative", doc="sensor-noise seed; the same seed gives the same streams"),
    "duration_s": Field("float", check="nonnegative", doc="emulated seconds, 0 = forever"),
    "rig_parameters_file": Field("str", doc="rig parameters (RIG.md §2), a relative name: in the package's config/ folder"),
    "sensors_file": Field("str", doc="sensor chain (RIG.md §9), a relative name: in the package's config/ folder"),
    "disturbance_servo_bandwidth_hz": Field("float", check="positive", doc="roll-disturbance actuator bandwidth, first order [Hz]"),
    "command_watchdog_s": Field("float", check="positive", doc="no motor command for this long (after the first) -> zero motor speed [s]"),
    "lockstep_wait_for": Field("any", check=_check_wait_for, doc="lockstep: topic keys awaited with sequence == k before tick k+1"),
    "lockstep_timeout_s": Field("float", check="positive", doc="lockstep: wall time to wait for them; expiry = missed deadline, last value held [s]"),
    "lockstep_start_delay_s": Field("float", check="nonnegative", doc="lockstep: settle time after the awaited publishers appear, before tick 0 [s]"),
    "lockstep_min_subscribers": Field("int", check="nonnegative", doc="lockstep: also wait for this many /rig/adc subscribers before tick 0"),
    "realtime_spin_s": Field("float", check="nonnegative", doc="realtime, tick thread at SCHED_FIFO (composed layout): sleep until the deadline minus this, then spin on the clock [s]; at normal scheduling the tick only sleeps"),
    "tick_priority": Field("int", bounds=PRIORITY_BOUNDS,
                           doc="realtime, composed layout: SCHED_FIFO priority of the tick thread, 0 = normal"),
    "timing_report_file": Field("str", doc="write timing statistics (JSON) here at exit"),
}
START_WAIT_LIMIT_S = 10.0
"""Lockstep: start anyway (with a warning) when the awaited publishers are missing this long."""
FINISH_LINGER_S = 0.5
"""After the last tick of a ``duration_s`` run: let reliable transport deliver, then exit."""
FINISH_ACK_TIMEOUT_S = 30.0
"""...and wait at most this long per publisher for readers' acknowledgements."""
SHUTDOWN_STOP_REASON = "shutdown: the plant node stopped"
"""PlantTruth.stop_reason of the last sample a stopped plant publishes (motor-speed command 0)."""
BACKPRESSURE_TICKS = 2000
"""Lockstep: every this many ticks, wait until every outside reader acknowledged the streams
(``ahis_common.ros.wait_for_observers``, ~10 ms with ``use_fast_heartbeats``): well under
``topics.STREAM_QOS``'s 5000-sample history, so a writer never overwrites a sample a reader
has not acknowledged; rarely enough that the waits cost a few per cent of the tick rate."""
BACKPRESSURE_TIMEOUT_S = 1.0
"""...at most this long in all (a SIGKILLed reader lingers in discovery for seconds; the sweep
manager declares the plant lost after 3 s without frames)."""
LOCKSTEP_SLICE_S = 0.005
"""Composed lockstep: ticks whose commands arrive in-process run back to back in one executor
callback for at most this long, then the executor serves services, parameters and the safety
status before the loop continues."""


class PlantNode(Node):
    def __init__(self, **node_options) -> None:
        """``node_options``: rclpy Node keywords (a container passes ``cli_args``, ``use_global_arguments``)."""
        super().__init__("plant", **node_options)
        cfg = load_node_config(self, "plant.yaml", "plant", SCHEMA)
        self.cfg = cfg
        rig = load_rig_parameters(data_file(cfg["rig_parameters_file"]))
        sensors = load_sensor_config(data_file(cfg["sensors_file"]))
        self.emu = RigEmulator(cfg["plant_model"], rig, sensors, seed=cfg["seed"],
                               servo_bandwidth_hz=cfg["disturbance_servo_bandwidth_hz"])
        self.lockstep = cfg["clock_mode"] == "lockstep"
        self.wait_for = tuple(dict.fromkeys(cfg["lockstep_wait_for"])) if self.lockstep else ()
        self._await_motor = "motor_command" in self.wait_for
        self._await_moment = "disturbance_command" in self.wait_for
        self.n_ticks = round(cfg["duration_s"] / TICK_PERIOD_S) if cfg["duration_s"] > 0 else None
        self.k = 0
        self.missed_deadlines = 0
        self.missed_ticks = 0
        self.late_ticks = 0
        self.finished = False
        self._have_motor = self._have_moment = False
        self._waiting = False
        self._publishing = False
        self._continue_timer = None
        self.backpressure_timeouts = 0
        self._commanded = False
        self._last_motor_k = 0
        self._last_motor_ns = 0
        self._watchdog_ticks = max(1, round(cfg["command_watchdog_s"] / TICK_PERIOD_S))
        self._watchdog_ns = int(cfg["command_watchdog_s"] * 1e9)
        self._watchdog_reason = f"command watchdog: no motor command for {cfg['command_watchdog_s']:g} s"
        self._safety_reason = ""
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)

        from ahis_msgs.msg import AdcFrame, PlantTruth
        from rosgraph_msgs.msg import Clock as ClockMsg
        self._frame, self._truth, self._clock_msg = AdcFrame(), PlantTruth(), ClockMsg()
        self._pub_adc = publisher(self, "adc")
        self._pub_truth = publisher(self, "truth")
        self._pub_clock = publisher(self, "clock") if self.lockstep else None
        self._subs = [subscription(self, "motor_command", self._on_motor_command),
                      subscription(self, "disturbance_command", self._on_disturbance_command),
                      subscription(self, "safety_status", self._on_safety_status)]

        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        cap = min(self.n_ticks or 600_000, 600_000) + 1
        self._tick_start_ns = np.zeros(cap, dtype=np.int64)
        self._tick_late_ns = np.zeros(cap, dtype=np.int64)
        self._n_recorded = 0
        self.spin_s = 0.0            # the spin the tick thread uses (realtime_spin_s, or none: _realtime_loop)
        self._timeout_timer = None
        self._free_run_timer = None
        self._start_poll_timer = None
        self._finish_timer = None
        self._start_wait_began = time.monotonic()
        self._ready_since: float | None = None
        self._lockstep_t0 = self._lockstep_t1 = 0.0
        self.get_logger().info(
            f"plant model {cfg['plant_model']}, clock {cfg['clock_mode']}, seed {cfg['seed']}, "
            f"duration {cfg['duration_s']:g} s" + (f", waiting for {list(self.wait_for)}" if self.lockstep else ""))
        if self.lockstep:
            self._start_poll_timer = self.create_timer(0.02, self._poll_start, clock=self._steady)
        else:
            quick_gil_handover()
            set_loop_process_priority(self, cfg["tick_priority"])   # this (the executor's) thread and DDS's
            self._thread = threading.Thread(target=self._realtime_loop, name="plant_tick", daemon=True)
            self._thread.start()
            self._finish_poll = self.create_timer(0.1, self._poll_finished, clock=self._steady)

    # -- commands ---------------------------------------------------------------
    def _on_motor_command(self, msg) -> None:
        if self._stop.is_set():
            return        # closed: the motor-speed command stays at zero
        if self._await_motor:
            if not self._waiting or msg.sequence != self.k or self._have_motor:
                return    # stale or duplicate: only the command for this tick counts
            self._have_motor = True
        self.emu.set_motor_speed_command(msg.motor_speed_rad_s)
        self._commanded = True
        self._last_motor_k = self.k
        self._last_motor_ns = time.monotonic_ns()
        if self._waiting and not self._publishing:   # in-process: _publish_and_wait goes on
            self._maybe_advance()

    def _on_disturbance_command(self, msg) -> None:
        if self._stop.is_set():
            return
        if self._await_moment:
            if not self._waiting or msg.sequence != self.k or self._have_moment:
                return
            self._have_moment = True
        self.emu.set_roll_moment_command(msg.roll_moment_nm)
        if self._waiting and not self._publishing:
            self._maybe_advance()

    def _on_safety_status(self, msg) -> None:
        self._safety_reason = f"safety: {msg.trip_reason or 'tripped'}" if msg.tripped else ""

    # -- the tick ---------------------------------------------------------------
    def _update_stop(self) -> None:
        if self._safety_reason:
            self.emu.stop_reason = self._safety_reason
        elif self._commanded and (
                (self.k - self._last_motor_k) >= self._watchdog_ticks if self.lockstep
                else time.monotonic_ns() - self._last_motor_ns > self._watchdog_ns):
            self.emu.stop_reason = self._watchdog_reason
        else:
            self.emu.stop_reason = ""

    def publish_frame(self, stamp_ns: int) -> None:
        """Frame k (the state at t_k), its truth, and /clock in lockstep: the first half of a tick
        (the tick thread's, or whatever owns the loop's timing, e.g. a benchmark)."""
        emu, f, t = self.emu, self._frame, self._truth
        sec, nsec = divmod(stamp_ns, 1_000_000_000)
        v = emu.sample()
        f.header.stamp.sec = sec
        f.header.stamp.nanosec = nsec
        f.sequence = self.k
        f.lvdt_left_v, f.lvdt_right_v, f.pressure_left_v, f.pressure_right_v = v
        f.saturated_channels = emu.sensors.saturated_channels
        self._pub_adc.publish(f)
        self._publish_truth(sec, nsec)
        if self._pub_clock is not None:
            c = self._clock_msg
            c.clock.sec = sec
            c.clock.nanosec = nsec
            self._pub_clock.publish(c)

    def _publish_truth(self, sec: int, nsec: int) -> None:
        emu, t = self.emu, self._truth
        tr = emu.truth
        t.header.stamp.sec = sec
        t.header.stamp.nanosec = nsec
        t.sequence = self.k
        t.roll_angle_rad = tr.roll_angle_rad
        t.bounce_m = tr.bounce_m
        t.actuator_displacement_m = tr.actuator_displacement_m
        t.actuator_speed_m_s = tr.actuator_speed_m_s
        t.motor_speed_rad_s = tr.motor_speed_rad_s
        t.motor_speed_command_rad_s = emu.motor_speed_command_rad_s
        t.roll_moment_nm = tr.roll_moment_nm
        t.differential_pressure_pa = tr.differential_pressure_pa
        t.limit_flags = tr.limit_flags
        t.safety_stop = emu.stopped
        t.stop_reason = emu.stop_reason
        t.rejected_commands = emu.rejected_commands
        t.missed_deadlines = self.missed_deadlines
        t.skipped_ticks = self.missed_ticks
        self._pub_truth.publish(t)

    def advance(self) -> None:
        """The second half of a tick: the stop logic, then the emulator over [t_k, t_k+1)."""
        self._update_stop()
        self.emu.step()
        self.k += 1
        if self.n_ticks is not None and self.k >= self.n_ticks:
            self.finished = True

    # -- lockstep -----------------------------------------------------------------
    def _poll_start(self) -> None:
        missing = [key for key in self.wait_for if self.count_publishers(topic(key).ros_name) < 1]
        short = count_subscribers(self, "adc") < self.cfg["lockstep_min_subscribers"]
        now = time.monotonic()
        if missing or short:
            if now - self._start_wait_began < START_WAIT_LIMIT_S:
                return
            self.get_logger().warning(f"lockstep: starting without publishers of {missing} "
                                      f"(every tick will time out)" if missing else
                                      "lockstep: starting with fewer /rig/adc subscribers than asked")
        if self._ready_since is None:
            self._ready_since = now
        if now - self._ready_since < self.cfg["lockstep_start_delay_s"]:
            return
        self._start_poll_timer.cancel()
        self.get_logger().info("lockstep: tick 0")
        self._lockstep_t0 = time.monotonic()
        if self.wait_for:
            self._timeout_timer = self.create_timer(self.cfg["lockstep_timeout_s"], self._on_timeout,
                                                    clock=self._steady)
            self._continue_timer = self.create_timer(0.0, self._continue, clock=self._steady)
            self._continue_timer.cancel()
            self._publish_and_wait()
        else:
            self._free_run_timer = self.create_timer(0.0, self._free_run, clock=self._steady)

    def _publish_and_wait(self) -> None:
        """Publish frame k and wait for its commands; ticks whose commands came in-process
        (composed layout: they arrive inside the publish call) run on in this loop."""
        slice_end = time.monotonic() + LOCKSTEP_SLICE_S
        while True:
            self._have_motor = not self._await_motor
            self._have_moment = not self._await_moment
            self._waiting = True
            self._publishing = True
            try:
                self.publish_frame(self.k * 1_000_000)
            finally:
                self._publishing = False
            if not (self._have_motor and self._have_moment):
                self._timeout_timer.reset()    # the commands come from DDS (separate layout)
                return
            if not self._advance_lockstep():
                return
            if time.monotonic() >= slice_end:
                self._continue_timer.reset()
                return

    def _continue(self) -> None:
        self._continue_timer.cancel()
        self._publish_and_wait()

    def _maybe_advance(self) -> None:
        if self._have_motor and self._have_moment:
            self._step_lockstep()

    def _on_timeout(self) -> None:
        if self._waiting:
            self.missed_deadlines += 1
            self._step_lockstep()

    def _step_lockstep(self) -> None:
        if self._advance_lockstep():
            self._publish_and_wait()

    def _advance_lockstep(self) -> bool:
        """Step past tick k; False when the loop must return to the executor (finished, or a
        composed slice is used up: the continue timer resumes it)."""
        self._waiting = False
        return self._advance_emulated(self._timeout_timer)

    def _advance_emulated(self, timer) -> bool:
        """Step past tick k in emulated time, waiting for the readers every BACKPRESSURE_TICKS;
        at the end of the run ``timer`` (the one driving the steps) stops and the run finishes.
        False once finished."""
        self.advance()
        if self.k % BACKPRESSURE_TICKS == 0:
            self._backpressure()
        if self.finished:
            timer.cancel()
            self._finish()
            return False
        return True

    def _backpressure(self) -> None:
        if not wait_for_observers(self, BACKPRESSURE_TIMEOUT_S):
            self.backpressure_timeouts += 1
            self.get_logger().warning("lockstep: a reader did not acknowledge the streams within "
                                      f"{BACKPRESSURE_TIMEOUT_S:g} s; going on (it may lose samples)",
                                      throttle_duration_sec=10.0)

    def _free_run(self) -> None:
        self.publish_frame(self.k * 1_000_000)
        self._advance_emulated(self._free_run_timer)

    # -- realtime ---------------------------------------------------------------------
    def _realtime_loop(self) -> None:
        # the spin wants a thread the scheduler leaves alone; at normal priority it would take the
        # CPU of the separate layout's other loop processes and still be preempted
        if set_loop_thread_priority(self, self.cfg["tick_priority"]):
            self.spin_s = self.cfg["realtime_spin_s"]
        self.get_logger().info(f"tick thread: spin {self.spin_s * 1e6:g} µs before each deadline")
        period = 1_000_000
        spin = int(self.spin_s * 1e9)
        starts, lates, cap = self._tick_start_ns, self._tick_late_ns, self._tick_start_ns.size
        mono, sleep, wall = time.monotonic_ns, time.sleep, time.time_ns
        deadline = mono() + period
        wall_minus_mono = wall() - mono()   # frames are stamped with their sample instant's wall time
        n = 0
        while not self._stop.is_set():
            remaining = deadline - mono()
            if remaining > spin:
                sleep((remaining - spin) * 1e-9)
            while mono() < deadline:
                pass
            start = mono()
            late = start - deadline
            starts[n % cap] = start
            lates[n % cap] = late
            n += 1
            self._n_recorded = n
            owed = 1 + late // period      # this tick's frame and those of the periods it overran
            if owed > MAX_CATCH_UP_TICKS:  # keep the physics on the wall clock, skip the frames
                skip = owed - MAX_CATCH_UP_TICKS
                self.missed_ticks += skip
                for _ in range(skip):
                    self.advance()
                deadline += skip * period
                owed = MAX_CATCH_UP_TICKS
            if owed > 1:
                self.late_ticks += owed - 1
            for _ in range(owed):
                self.publish_frame(deadline + wall_minus_mono)
                self.advance()
                deadline += period
                if self.finished:
                    break
            if self.finished:
                break

    def _poll_finished(self) -> None:
        if self.finished and self._finish_timer is None:
            self._finish()

    def _finish(self) -> None:
        self._lockstep_t1 = time.monotonic()
        self._finish_timer = self.create_timer(FINISH_LINGER_S, self._shutdown, clock=self._steady)

    def _shutdown(self) -> None:
        self._finish_timer.cancel()
        # reliable streams: exit only once every matched reader acknowledged every sample
        # (a loaded reader can be seconds behind; leaving earlier loses the tail of the run)
        from rclpy.duration import Duration
        for pub in self.publishers:
            if not pub.wait_for_all_acked(Duration(seconds=FINISH_ACK_TIMEOUT_S)):
                self.get_logger().warning(f"{pub.topic_name}: not every reader acknowledged the last samples")
        stats = self.timing_statistics()
        extra = (f" in {stats['wall_s']:.2f} s wall ({stats['realtime_factor']:.2f}x real time)"
                 if self.lockstep and stats.get("realtime_factor") else "")
        self.get_logger().info(f"finished after {self.k} ticks ({self.k * TICK_PERIOD_S:g} s emulated){extra}, "
                               f"missed deadlines {self.missed_deadlines}, missed ticks {self.missed_ticks}, "
                               f"late ticks {self.late_ticks}")
        request_shutdown(self, "finished")

    # -- end ------------------------------------------------------------------------------
    def timing_statistics(self) -> dict:
        """Realtime: tick period error and lateness percentiles [µs], missed (skipped) and late (caught-up) ticks.
        Lockstep: emulated seconds per wall second from tick 0 to the last tick."""
        if self.lockstep:
            wall = (self._lockstep_t1 or time.monotonic()) - self._lockstep_t0 if self._lockstep_t0 else 0.0
            emulated = self.k * TICK_PERIOD_S
            return {"ticks": int(self.k), "emulated_s": emulated, "wall_s": wall,
                    "realtime_factor": emulated / wall if wall > 0 else None,
                    "missed_deadlines": int(self.missed_deadlines)}
        n = min(self._n_recorded, self._tick_start_ns.size)
        starts = self._tick_start_ns[:n]
        if n < 3:
            return {"ticks": n}
        err = np.abs(np.diff(starts) - 1_000_000) / 1e3
        late = self._tick_late_ns[:n] / 1e3
        # ticks: the tick thread's wake-ups (timed); frames: every tick of the emulation, the frames a
        # wake-up published late in a catch-up (late_ticks) and those a stall skipped (missed_ticks)
        return {"ticks": int(n), "frames": int(self.k), "missed_ticks": int(self.missed_ticks),
                "late_ticks": int(self.late_ticks), "spin_s": self.spin_s,
                "period_error_us": {"p50": float(np.percentile(err, 50)), "p99": float(np.percentile(err, 99)),
                                    "max": float(err.max())},
                "lateness_us": {"p50": float(np.percentile(late, 50)), "p99": float(np.percentile(late, 99)),
                                "max": float(late.max())}}

    def close(self) -> None:
        """Stop the tick, zero the motor-speed command and say so in a last PlantTruth (a run
        that ended by itself after ``duration_s`` published its last tick already)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if not self.finished:
            self.emu.set_motor_speed_command(0.0)
            self.emu.stop_reason = SHUTDOWN_STOP_REASON
            stamp_ns = self.k * 1_000_000 if self.lockstep else time.time_ns()
            self._publish_truth(*divmod(stamp_ns, 1_000_000_000))
        report = self.cfg.get("timing_report_file")
        if report:
            Path(report).write_text(json.dumps(self.timing_statistics(), indent=2))


def lockstep_requested(cli_args: list[str]) -> bool:
    """Whether these arguments run the plant in lockstep (``-p clock_mode:=lockstep``, or a
    params file's, or the installed plant.yaml's): known before rclpy starts, for
    :func:`ahis_common.ros.use_fast_heartbeats`. ``-p`` wins over files, a later file over an earlier."""
    modes = [a.split(":=", 1)[1] for a in cli_args if a.startswith("clock_mode:=")]
    if modes:
        return modes[-1] == "lockstep"     # the last -p wins, as in ROS
    from ahis_plant_sim.core.parameters import package_config_dir
    mode = None
    for path in [package_config_dir() / "plant.yaml", *params_files(cli_args)]:
        try:
            text = Path(path).read_text()
        except OSError:
            continue
        for line in text.splitlines():
            key, _, value = line.split("#")[0].partition(":")
            if key.strip() == "clock_mode":
                mode = value.strip()
    return mode == "lockstep"


def main(args: list[str] | None = None) -> int:
    if lockstep_requested(list(sys.argv if args is None else args)):
        use_fast_heartbeats()   # lockstep back-pressure (BACKPRESSURE_TICKS)
        return run_node(PlantNode, args)   # zero-period timers drive the ticks: the SingleThreadedExecutor
    return run_loop_node(PlantNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
