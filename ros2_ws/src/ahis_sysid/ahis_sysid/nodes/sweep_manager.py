"""Node ``sweep_manager``: runs forced-vibration experiments in experiment time.

docs/ARCHITECTURE.md "Experiments": start the recorder, set the controller
mode, set the excitation profile (roll actuator, N·m, or compensator
excitation, rad/s), wait in experiment time (AdcFrame sequence and stamps,
never a wall timer), publish a StepMarker per recorded window, stop the
recorder. Plans come from ahis_sysid.core.sweep_plan (whole periods in whole
samples).

Actions: /experiment/sweep (Sweep.action) and /experiment/drop (DropTest.action), with the
run's SweepProgress as feedback and cancel (the run ends as a stop request ends it, its bag
closed with what was recorded). Services for the command line, running the same code:
/experiment/start (StartSweep), /experiment/stop, /experiment/status, /experiment/drop_test.
Progress on /experiment/progress.

A run ends early — excitation set to zero (profile ``none``), recorder stopped
so the bag is finalised, status ``aborted`` with the reason — on a stop
request, a safety trip (SafetyStatus.tripped), AdcFrames stopping for
``adc_timeout_s`` of wall time, or a service the run needs disappearing.

Each run executes in its own thread that blocks on experiment-time
conditions fed by the AdcFrame callback; services, actions and clients use a
reentrant callback group on a multi-threaded executor (ahis_common.ros.PooledExecutor)
so that the thread and the service handlers can call other nodes' services synchronously.
"""
from __future__ import annotations

import math
import threading
from collections import deque
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.duration import Duration
from rclpy.node import Node

from ahis_common.cdr import HEADER_STAMP, ScalarReader
from ahis_common.limits import MAX_CONTROLLER_MOTOR_SPEED_RAD_S, MAX_ROLL_MOMENT_NM
from ahis_common.paths import config_dir
from ahis_common.paramfile import Field
from ahis_common.ros_parameters import load_node_configuration
from ahis_common.ros import (PolledStreams, PooledExecutor, publisher, run_node, service_client, service_server,
                             stamp_from_ns, subscription, use_fast_heartbeats)
from ahis_common.topics import TICK_RATE_HZ, action, relative, service, topic
from ahis_sysid.core.sweep_plan import (
    ChannelLimits, DropTestRequest, PlanRules, SweepRequest, SweepRequestError, plan_drop_test, plan_sweep,
    request_from,
)
from ahis_sysid.experiment_client import NOT_READY

SCHEMA = {
    "disturbance_max_nm": Field("float", check="positive",
                                doc="roll-moment amplitude limit of the disturbance actuator [N·m]"),
    "disturbance_default_nm": Field("float", check="positive", doc="roll-moment amplitude when a request gives 0 [N·m]"),
    "motor_speed_max_rad_s": Field("float", required=False, default=MAX_CONTROLLER_MOTOR_SPEED_RAD_S, check="positive", doc="motor-speed excitation amplitude limit [rad/s]"),
    "motor_speed_default_rad_s": Field("float", check="positive", doc="motor-speed excitation amplitude when a request gives 0 [rad/s]"),
    "min_samples_per_period": Field("int", check="positive", doc="highest frequency = 1 kHz / this"),
    "max_snap_error": Field("float", check="positive", doc="how far a frequency may move to fit whole periods in whole samples (fraction)"),
    "ramp_time_s": Field("float", check="nonnegative", doc="cosine fade-in of each step, at most half the settle time [s]"),
    "start_lead_s": Field("float", check="positive",
                          doc="a profile starts this long (experiment time) after it is requested"),
    "post_roll_s": Field("float", check="nonnegative", doc="recorded after the excitation ends [s]"),
    "adc_timeout_s": Field("float", check="positive", doc="wall time without AdcFrames -> run aborted [s]"),
    "record_stop_wait_s": Field("float", bounds=(0.0, 60.0),
                                doc="after a completed run, the longest the recorder keeps recording until "
                                    "every stream of the bag reaches the run's last tick [s]"),
    "service_timeout_s": Field("float", check="positive", doc="wait for another node's service answer [s]"),
    "progress_rate_hz": Field("float", check="positive", doc="SweepProgress and action feedback rate [Hz]"),
}


STAMP_MEMORY = 60_000
"""AdcFrame stamps kept by sequence (60 s at 1 kHz): windows are marked with their exact frames."""
ADC_POLL_PERIOD_S = 0.02
"""How often the AdcFrames received are taken (50 batches of ~20 a second)."""
ADC_CLOCK = ScalarReader(topic("adc").msg_class, ("sequence",) + HEADER_STAMP)
"""What the experiment clock needs of an AdcFrame, read from its serialized bytes: building the
message object was most of this node's CPU while idle (py-spy, 2026-12-25)."""
MARKER_ACK_TIMEOUT_S = 5.0
END_STATES = ("done", "aborted", "failed")


class RunAborted(Exception):
    """The running experiment must end now; the text is the reason."""


@dataclass
class Run:
    kind: str
    channel: str
    name: str
    amplitude: float
    controller_mode: str
    controller_preset: str
    step_count: int
    total_samples: int
    plan: object
    bag_path: str = ""
    state: str = "starting"
    step_index: int = 0
    frequency_hz: float = 0.0
    start_k: int | None = None
    start_ns: int | None = None
    stop_reason: str = ""
    message: str = ""
    markers: int = 0                             # step windows marked so far
    needed: list = field(default_factory=list)   # (key, client) that must stay available


class SweepManager(Node):
    def __init__(self):
        super().__init__("sweep_manager")
        conf = load_node_configuration(self, SCHEMA, config_dir("ahis_sysid") / "sweep_manager.yaml", "sweep_manager")
        cfg, path = conf.values, conf.source
        self.cfg = cfg
        dist_max = min(cfg["disturbance_max_nm"], MAX_ROLL_MOMENT_NM)
        if cfg["disturbance_default_nm"] > dist_max:
            raise ValueError(f"{path}: disturbance_default_nm {cfg['disturbance_default_nm']} is above the "
                             f"disturbance limit {dist_max} N·m")
        self.limits = ChannelLimits(dist_max, cfg["disturbance_default_nm"],
                                    min(cfg["motor_speed_max_rad_s"], MAX_CONTROLLER_MOTOR_SPEED_RAD_S),
                                    cfg["motor_speed_default_rad_s"])
        self.rules = PlanRules(TICK_RATE_HZ, cfg["min_samples_per_period"], cfg["max_snap_error"], cfg["ramp_time_s"])
        self.fs = TICK_RATE_HZ
        self.lock = threading.Condition()
        self.last_k: int | None = None
        self.last_ns: int | None = None
        self.last_adc_wall = 0.0
        self.stamps: dict[int, int] = {}
        self.stamp_order: deque[int] = deque()
        self.safety_tripped = ""
        self.run: Run | None = None
        self.last_run: Run | None = None
        self.thread: threading.Thread | None = None

        self.group = ReentrantCallbackGroup()
        # the experiment clock, taken in batches every 20 ms by a thread of its own (profiles start
        # start_lead_s ahead, 0.2 s ≫ 20 ms); in the executor it cost ~15 % of a core while idle
        self.adc_stream = PolledStreams(self, ADC_POLL_PERIOD_S)
        self.adc_stream.subscribe("adc", self.on_adc, raw=True)
        subscription(self, "safety_status", self.on_safety, callback_group=self.group)
        self.progress_pub = publisher(self, "sweep_progress")
        self.marker_pub = publisher(self, "step_marker")
        self.service_clients = {k: service_client(self, k, callback_group=self.group)
                         for k in ("record_start", "record_stop", "set_mode", "set_disturbance", "set_excitation")}
        service_server(self, "sweep_start", self.on_start, callback_group=self.group)
        service_server(self, "sweep_stop", self.on_stop, callback_group=self.group)
        service_server(self, "sweep_status", self.on_status, callback_group=self.group)
        service_server(self, "drop_test", self.on_drop_test, callback_group=self.group)
        self.action_servers = [
            ActionServer(self, action(key)[1], relative(action(key)[0]),
                         lambda goal, key=key, start=start, srv=srv: self._execute(goal, key, start, srv),
                         goal_callback=lambda _goal: GoalResponse.ACCEPT,
                         cancel_callback=lambda _goal: CancelResponse.ACCEPT, callback_group=self.group)
            for key, start, srv in (("sweep", self._start_sweep, "sweep_start"),
                                    ("drop_test", self._start_drop_test, "drop_test"))]
        self.create_timer(1.0 / cfg["progress_rate_hz"], self.publish_progress, callback_group=self.group)
        self.adc_stream.start()
        self.get_logger().info("sweep manager ready")

    # ------------------------------------------------------------ inputs
    def on_adc(self, data: bytes) -> None:
        k, sec, nsec = ADC_CLOCK.read(data)
        with self.lock:
            self.last_k = k
            self.last_ns = sec * 1_000_000_000 + nsec
            self.stamps[self.last_k] = self.last_ns
            self.stamp_order.append(self.last_k)
            while len(self.stamp_order) > STAMP_MEMORY:
                self.stamps.pop(self.stamp_order.popleft(), None)
            self.last_adc_wall = time.monotonic()
            self.lock.notify_all()

    def on_safety(self, msg) -> None:
        with self.lock:
            self.safety_tripped = (msg.trip_reason or "tripped") if msg.tripped else ""
            self.lock.notify_all()

    # ---------------------------------------------------------- services
    def on_start(self, request, response):
        self._start_sweep(request, response)
        return response

    def on_drop_test(self, request, response):
        self._start_drop_test(request, response)
        return response

    def _start_sweep(self, request, response) -> Run | None:
        """Plan and start a sweep from StartSweep's request fields (a Sweep goal has the same); fills
        ``response`` (StartSweep's) and returns the running Run, or None when refused."""
        req = request_from(SweepRequest, request)

        def planned() -> Run:
            plan = plan_sweep(req, self.limits, self.rules)
            return Run(plan.kind, plan.channel, "", plan.amplitude, plan.controller_mode, plan.controller_preset,
                       len(plan.steps), plan.total_samples + len(plan.steps) * self._lead_samples()
                       + self._post_samples(), plan)
        run = self._plan_and_begin(planned, request.run_name, response)
        if run is not None:
            response.step_count = run.step_count
            response.message = (f"{run.kind} on {run.channel}: {run.step_count} steps, "
                                f"{response.expected_duration_s:.1f} s experiment time, recording into {run.bag_path}")
        return run

    def _start_drop_test(self, request, response) -> Run | None:
        """As :meth:`_start_sweep`, for a drop test (RunDropTest's request fields, a DropTest goal's)."""
        req = request_from(DropTestRequest, request)

        def planned() -> Run:
            plan = plan_drop_test(req, self.limits, self.rules)
            return Run("drop_test", "disturbance", "", plan.hold_moment_nm, plan.controller_mode,
                       plan.controller_preset, 1, plan.total_samples + self._lead_samples() + self._post_samples(),
                       plan)
        run = self._plan_and_begin(planned, request.run_name, response)
        if run is not None:
            response.message = f"drop test: hold {run.amplitude:g} N·m, recording into {run.bag_path}"
        return run

    def _plan_and_begin(self, planned, requested_name: str, response) -> Run | None:
        """Plan a run (``planned()``, SweepRequestError when the request is refused) and :meth:`_begin` it;
        fill the start response's common fields with the refusal or the run."""
        response.accepted = False
        try:
            run = planned()
        except SweepRequestError as exc:
            response.message = f"refused: {exc}"
            return None
        err = self._begin(run, requested_name)
        if err:
            response.message = f"refused: {err}"
            return None
        response.accepted = True
        response.run_name = run.name
        response.bag_path = run.bag_path
        response.expected_duration_s = run.total_samples / self.fs
        return run

    def _execute(self, goal_handle, key: str, start, service_key: str):
        """An experiment action: start it as the service does (the goal has the request's fields), send
        its progress as feedback until it has ended and its bag is closed; a cancel request ends it
        as /experiment/stop does."""
        action_type = action(key)[1]
        result = action_type.Result()
        response = service(service_key)[1].Response()   # the service's answer, filled by the same start
        run = start(goal_handle.request, response)
        if run is None:
            result.state, result.message = "refused", response.message
            goal_handle.abort()
            return result
        period = 1.0 / self.cfg["progress_rate_hz"]
        cancelled = False
        while True:
            with self.lock:
                ended = run.state in END_STATES and self.run is not run
                if not ended and goal_handle.is_cancel_requested and not run.stop_reason:
                    run.stop_reason = "cancelled: the action's client asked to cancel"
                    cancelled = True
                    self.lock.notify_all()
            progress = self._progress_msg(run)
            goal_handle.publish_feedback(action_type.Feedback(progress=progress))   # the last one: the end state
            if ended:
                break
            time.sleep(period)
        result.run_name, result.bag_path = run.name, run.bag_path
        result.steps_recorded, result.step_count, result.elapsed_s = run.markers, run.step_count, progress.elapsed_s
        result.state, result.message = ("cancelled" if cancelled and run.state == "aborted" else run.state), run.message
        if result.state == "cancelled":
            result.message = (f"cancelled after {run.markers} of {run.step_count} steps; the bag holds what was "
                              f"recorded until then ({run.message})")
        {"done": goal_handle.succeed, "cancelled": goal_handle.canceled}.get(result.state, goal_handle.abort)()
        return result


    def on_stop(self, request, response):
        with self.lock:
            run = self.run
            if run is None:
                response.success = False
                response.message = "no experiment is running"
                return response
            run.stop_reason = f"stopped: {request.reason or 'stop requested'}"
            self.lock.notify_all()
        if self.thread is not None:
            self.thread.join(timeout=self.cfg["service_timeout_s"] * 3)
        response.success = True
        response.message = f"run {run.name} {run.state}: {run.message}"
        return response

    def on_status(self, request, response):
        response.progress = self._progress_msg()
        return response

    # ---------------------------------------------------------- run life
    def _lead_samples(self) -> int:
        return int(math.ceil(self.cfg["start_lead_s"] * self.fs))

    def _post_samples(self) -> int:
        return int(math.ceil(self.cfg["post_roll_s"] * self.fs))

    def _begin(self, run: Run, requested_name: str) -> str:
        """Checks, recorder start, then the run thread. Returns an error text or ''."""
        with self.lock:
            if self.run is not None:
                return f"an experiment is already running ({self.run.name}, {self.run.state}); stop it first"
            if self.last_k is None or time.monotonic() - self.last_adc_wall > self.cfg["adc_timeout_s"]:
                return f"{NOT_READY}no AdcFrames on {topic('adc').name} (the clock source): is the plant running?"
            if self.safety_tripped:
                return f"safety is tripped ({self.safety_tripped}); reset it first"
            self.run = run    # reserve
        exc_key = "set_disturbance" if run.channel == "disturbance" else "set_excitation"
        needed = ["record_start", "record_stop", exc_key] + (["set_mode"] if run.controller_mode else [])
        for key in needed:
            if not self.service_clients[key].wait_for_service(timeout_sec=self.cfg["service_timeout_s"]):
                self.run = None
                return f"service {self._service_name(key)} is not available (node missing)"
        run.needed = [(k, self.service_clients[k]) for k in needed]
        run.name = requested_name or datetime.now(timezone.utc).strftime(f"{run.kind}_{run.channel}_%Y%m%d_%H%M%S")
        record_asked = False
        try:
            req = service("record_start")[1].Request(name=run.name)
            record_asked = True
            resp = self._call("record_start", req, resend=True)   # the recorder answers a repeat as the first
            record_asked = False   # answered: bag_path says whether a recording exists
            if not resp.success:
                raise RunAborted(f"recorder refused: {resp.message}")
            run.bag_path = resp.bag_path
            if run.controller_mode:
                r = self._call("set_mode", service("set_mode")[1].Request(mode=run.controller_mode,
                                                                          preset=run.controller_preset),
                               resend=True)                       # the same mode twice is that mode
                if not r.success:
                    raise RunAborted(f"controller refused mode {run.controller_mode!r}: {r.message}")
        except (RunAborted, TimeoutError) as exc:
            if run.bag_path or record_asked:
                self._stop_recording_of_refused_start(unanswered=record_asked)
            self.run = None
            return str(exc)
        self.thread = threading.Thread(target=self._run_thread, args=(run,), daemon=True, name=f"run-{run.name}")
        self.thread.start()
        return ""

    def _stop_recording_of_refused_start(self, unanswered: bool) -> None:
        """A refused start leaves nothing running. A start the recorder did not answer in time may
        still begin after the timeout (the request or its answer delayed on a loaded machine): when
        the stop finds nothing recording yet, or is not answered either, wait one more service
        timeout and stop again."""
        request = service("record_stop")[1].Request()
        stopped = self._try_call("record_stop", request)
        if unanswered and (stopped is None or not stopped.success):
            time.sleep(self.cfg["service_timeout_s"])
            stopped = self._try_call("record_stop", request)
        if unanswered and stopped is not None and stopped.success:
            self.get_logger().warning(f"stopped the recording {stopped.bag_path} of a start that timed out")

    def _service_name(self, key: str) -> str:
        """The full name of the service this manager calls as ``key`` (in messages)."""
        return self.resolve_service_name(self.service_clients[key].srv_name)

    def _call(self, key: str, request, timeout_s: float | None = None, resend: bool = False):
        """Call another node's service and wait for its answer. ``resend``: for a request whose
        repetition is harmless, send it once more when the first is not answered in time.

        Under load a request can be answered seconds late without any node being stuck: a
        request sample that a full transport queue drops is resent only at the writer's next
        heartbeat (Fast DDS: every 3 s; benchmarks/recorder_service_latency.py measured a
        record_stop answered after 3.1 s), so two losses in a row pass a 5 s timeout; and a
        server that has not yet discovered the client's reply reader drops the reply (it logs
        "failed to send response (timeout)"). A fresh request usually gets through at once."""
        client = self.service_clients[key]
        timeout_s = timeout_s or self.cfg["service_timeout_s"]
        name = self._service_name(key)
        if not client.service_is_ready() and not client.wait_for_service(timeout_sec=timeout_s):
            raise TimeoutError(f"service {name} is not available (node lost)")
        for attempt in range(2 if resend else 1):
            response = client.call(request, timeout_sec=timeout_s)   # rclpy drops the pending request on timeout
            if response is not None:
                return response
            if resend and attempt == 0:
                self.get_logger().warning(f"service {name} did not answer within {timeout_s} s; sending the request again")
        raise TimeoutError(f"service {name} did not answer within {timeout_s} s"
                           + (" (sent twice)" if resend else ""))

    def _try_call(self, key: str, request, resend: bool = False, timeout_s: float | None = None):
        try:
            return self._call(key, request, timeout_s=timeout_s, resend=resend)
        except Exception as exc:  # noqa: BLE001 - best effort during clean-up
            self.get_logger().error(f"{key}: {exc}")
            return None

    def _check(self, run: Run) -> None:
        """Raise RunAborted when the run must end (called with the lock held)."""
        if run.stop_reason:
            raise RunAborted(run.stop_reason)
        if self.safety_tripped:
            raise RunAborted(f"safety trip: {self.safety_tripped}")
        if time.monotonic() - self.last_adc_wall > self.cfg["adc_timeout_s"]:
            raise RunAborted(f"lost node: no AdcFrames for {self.cfg['adc_timeout_s']} s (plant gone?)")
        for key, client in run.needed:
            if not client.service_is_ready():
                raise RunAborted(f"lost node: service {self._service_name(key)} disappeared")

    def _wait_tick(self, run: Run, k_target: int) -> tuple[int, int]:
        """Block until AdcFrame ``k_target`` has arrived; (k_target, its stamp in ns).

        The stamp is the frame's own; a frame that never arrived (a gap in the
        sequence) gets the stamp extrapolated from the latest one at the tick period.
        """
        with self.lock:
            while True:
                self._check(run)
                if self.last_k is not None and self.last_k >= k_target:
                    ns = self.stamps.get(k_target)
                    if ns is None:
                        ns = self.last_ns - (self.last_k - k_target) * int(round(1e9 / self.fs))
                    return k_target, ns
                self.lock.wait(timeout=0.1)

    def _now(self) -> tuple[int, int]:
        with self.lock:
            return self.last_k, self.last_ns

    def _set_profile(self, run: Run, **fields) -> int:
        """Ask for a profile starting ``start_lead_s`` from now; returns its start tick."""
        key = "set_disturbance" if run.channel == "disturbance" else "set_excitation"
        lead = self._lead_samples()
        for _attempt in range(4):
            k_now, _ns_now = self._now()
            k0 = k_now + lead
            start_s = k0 / self.fs   # experiment time is k·Ts in both clock modes (the roll actuator's reading)
            req = service(key)[1].Request(start_time_s=start_s, **fields)
            resp = self._call(key, req)
            if resp.success:
                return int(resp.start_sequence) if resp.start_sequence else k0
            if "past" not in resp.message:   # lockstep faster than the request: try a longer lead
                break
            lead *= 4
        raise RunAborted(f"excitation refused by {self._service_name(key)}: {resp.message}")

    def _marker(self, run: Run, index: int, f_hz: float, periods: int, freqs, ws, we, n) -> None:
        m = topic("step_marker").msg_class()
        m.header.stamp = stamp_from_ns(we[1])
        m.run_name, m.kind, m.channel = run.name, run.kind, run.channel
        m.step_index, m.frequency_hz, m.amplitude, m.periods = index, float(f_hz), float(run.amplitude), int(periods)
        m.window_start, m.window_end = stamp_from_ns(ws[1]), stamp_from_ns(we[1])
        m.first_sequence, m.sample_count = int(ws[0]), int(n)
        m.controller_mode = run.controller_mode
        m.frequencies_hz = [float(f) for f in freqs]
        self.marker_pub.publish(m)
        run.markers += 1

    def _run_thread(self, run: Run) -> None:
        last_tick = 0   # the run's last recorded tick once it completed; the bag must reach it
        try:
            k, ns = self._now()
            run.start_k, run.start_ns = k, ns
            if run.kind == "drop_test":
                self._drop(run)
            else:
                self._sweep(run)
            run.state, run.message = "finishing", "excitation done"
            self._try_call("set_disturbance" if run.channel == "disturbance" else "set_excitation",
                           service("set_disturbance")[1].Request(profile="none"))
            k, _ = self._now()
            last_tick, _ = self._wait_tick(run, k + self._post_samples())
            final_state, message = "done", f"completed {run.step_count} steps"
        except (RunAborted, TimeoutError) as exc:
            final_state, message = "aborted", str(exc)
            self.get_logger().warn(f"run {run.name} aborted: {exc}")
            self._try_call("set_disturbance" if run.channel == "disturbance" else "set_excitation",
                           service("set_disturbance")[1].Request(profile="none"))
        except Exception as exc:  # noqa: BLE001 - never leave excitation on
            final_state, message = "failed", f"{type(exc).__name__}: {exc}"
            self.get_logger().error(f"run {run.name} failed: {message}")
            self._try_call("set_disturbance" if run.channel == "disturbance" else "set_excitation",
                           service("set_disturbance")[1].Request(profile="none"))
        # the markers make the windows analysable, so every reliable reader (the recorder) must
        # hold them before the bag closes. Waited for once per run, not per step: an
        # acknowledgement comes with the writer's next heartbeat (use_fast_heartbeats).
        if not self.marker_pub.wait_for_all_acked(Duration(seconds=MARKER_ACK_TIMEOUT_S)):
            self.get_logger().warn(f"run {run.name}: step markers not acknowledged by every reader within "
                                   f"{MARKER_ACK_TIMEOUT_S:g} s; the bag may lack some")
        # sent again when unanswered; a repeat that finds nothing recording names the bag it closed.
        # An aborted run's streams may have stopped: its bag closes at once.
        wait_s = self.cfg["record_stop_wait_s"] if last_tick else 0.0
        stop = self._try_call("record_stop", service("record_stop")[1].Request(until_sequence=last_tick, wait_s=wait_s),
                              resend=True, timeout_s=self.cfg["service_timeout_s"] + wait_s)
        if stop is None or not (stop.success or stop.bag_path == run.bag_path):
            message += f"; recorder did not close the bag ({'no answer' if stop is None else stop.message}): " \
                       f"run 'bin/ahis bag repair {run.bag_path}'"
        elif stop.short_topics:
            message += f"; the bag ends before the run's last tick on {', '.join(stop.short_topics)}"
        with self.lock:
            run.state, run.message = final_state, message
            self.last_run, self.run = run, None
        try:
            self.publish_progress(run)
        except Exception:  # noqa: BLE001 - context gone at shutdown
            pass
        self.get_logger().info(f"run {run.name} {final_state}: {message}")

    def _sweep(self, run: Run) -> None:
        plan = run.plan
        for step in plan.steps:
            run.step_index, run.frequency_hz, run.state = step.index, step.frequency_hz, "settling"
            if plan.kind == "multisine":
                k0 = self._set_profile(run, profile="multisine", amplitude=plan.amplitude,
                                       frequencies_hz=list(step.frequencies_hz),
                                       start_hz=min(step.frequencies_hz), stop_hz=max(step.frequencies_hz),
                                       duration_s=step.record_samples / step.periods / self.fs, ramp_s=step.ramp_s)
            else:
                k0 = self._set_profile(run, profile="sine", amplitude=plan.amplitude,
                                       frequency_hz=step.frequency_hz, ramp_s=step.ramp_s)
            ws = self._wait_tick(run, k0 + step.settle_samples)
            run.state = "recording"
            we = self._wait_tick(run, k0 + step.settle_samples + step.record_samples)
            self._marker(run, step.index, step.frequency_hz, step.periods, step.frequencies_hz, ws, we,
                         step.record_samples)

    def _drop(self, run: Run) -> None:
        plan = run.plan
        run.state = "settling"
        ramp = min(self.cfg["ramp_time_s"], plan.hold_samples / self.fs / 2)
        k0 = self._set_profile(run, profile="drop", amplitude=plan.hold_moment_nm,
                               duration_s=plan.hold_samples / self.fs, ramp_s=ramp)
        ws = self._wait_tick(run, k0 + plan.hold_samples)
        run.state = "recording"
        we = self._wait_tick(run, k0 + plan.hold_samples + plan.record_samples)
        # frequencies_hz = [frequency_hz] as the message says for non-multisine kinds (also avoids an
        # empty trailing float64[], whose Fast CDR padding rosbags 0.11.9 refuses to deserialise)
        self._marker(run, 0, 0.0, 0, [0.0], ws, we, plan.record_samples)

    # ---------------------------------------------------------- progress
    def _progress_msg(self, run: Run | None = None):
        msg = topic("sweep_progress").msg_class()
        with self.lock:
            run = run or self.run or self.last_run
            k, ns = self.last_k, self.last_ns
        if ns is not None:
            msg.header.stamp = stamp_from_ns(ns)
        if run is None:
            msg.state = "idle"
            msg.message = "no experiment has run"
            return msg
        msg.run_name, msg.kind, msg.state, msg.channel = run.name, run.kind, run.state, run.channel
        msg.step_index, msg.step_count = run.step_index, run.step_count
        msg.frequency_hz, msg.amplitude = float(run.frequency_hz), float(run.amplitude)
        msg.bag_path, msg.message = run.bag_path, run.message
        if run.start_k is not None and k is not None:
            done = max(0, k - run.start_k)
            msg.elapsed_s = done / self.fs
            if run.state == "done":
                msg.percent, msg.eta_s = 100.0, 0.0
            else:
                msg.percent = min(100.0, 100.0 * done / max(1, run.total_samples))
                msg.eta_s = max(0.0, (run.total_samples - done) / self.fs)
        return msg

    def publish_progress(self, run: Run | None = None) -> None:
        if run is None and self.run is None:
            return
        self.progress_pub.publish(self._progress_msg(run))

    def wind_down(self):
        """SIGINT/SIGTERM (``ahis_common.ros.run_node``, the executor still spinning): end a
        running experiment as a stop request would (excitation zeroed, markers sent, bag
        closed by the recorder); returns what says when that is done."""
        with self.lock:
            run = self.run
            if run is None:
                return None
            run.stop_reason = "stopped: sweep manager shut down"
            self.lock.notify_all()
        thread = self.thread
        return lambda: thread is None or not thread.is_alive()

    def close(self) -> None:
        """The executor has stopped: a run still active here (its wind-down took too long)
        cannot call services any more; it is told to stop and given a moment."""
        with self.lock:
            run = self.run
            if run is not None:
                run.stop_reason = "stopped: sweep manager shut down"
                self.lock.notify_all()
        if run is not None and self.thread is not None:
            self.thread.join(timeout=2.0)
        self.adc_stream.close()


def main(args=None) -> int:
    use_fast_heartbeats()   # a dropped marker or service request is resent within ~10 ms
    # a running action's execute callback holds one thread for the run; the run's service calls
    # and the other handlers need the rest
    return run_node(SweepManager, args, executor_factory=lambda: PooledExecutor(num_threads=6),
                    loopback_udp=True)   # a reader of the 1 kHz /rig/adc


if __name__ == "__main__":
    raise SystemExit(main())
