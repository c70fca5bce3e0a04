"""``ahis demo``: the research workflow end to end on the emulated rig (issue 7).

1. open-loop stepped-sine sweep of the motor-speed command → roll (compensator passive,
   excitation added by the sweep manager), identified with 4 poles and 1 zero
   (command_unit → mrad, RIG.md §10);
2. LQG compensators designed from that model at the moderate and aggressive settings
   (RIG.md §7; the model is realised in the eq 8.2 form so the preset weights mean what they did);
3. open-loop disturbance → roll sweep, then closed-loop sweeps with each compensator;
4. predicted (identified models + compensator, ahis_lqg.core.predict) vs measured closed loop,
   resonant-peak attenuation;
5. drop tests open and closed loop vs the predicted release response, with the pressures;
6. report folder: bags, FRF tables, models, compensator files, PNGs, report.md, report.html.

The graph runs as real processes (as ``ahis up`` starts them) with the plant in lockstep and is
stopped at the end, on any error and on Ctrl-C. Progress (stage, frequency, ETA) goes to stderr.
This module runs the experiments; each bag goes through its stage in ``ahis_bringup.workflow``
and the report is rendered by ``ahis_bringup.report.demo_report``.
"""
from __future__ import annotations

import contextlib
import functools
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np

from ahis_bringup import workflow as wf
from ahis_bringup.report import analysis, demo_report
from ahis_bringup.report.document import in_folder
from ahis_bringup.report.plan import (DEFAULT_DISTURBANCE_GRID_HZ, DEFAULT_GRID_HZ, MULTISINE_GRID_HZ, DemoPlan, Timing,
                                      fmt_duration, full_grid, grid_text, parse_grid)
from ahis_bringup.workflow import DemoError
from ahis_plant_sim.core.lti import siso_response


def register(sub) -> None:
    p = sub.add_parser("demo", help="the research workflow end to end on the emulated rig",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--plant", choices=("identified", "physical"), default="identified",
                   help="emulated plant: the identified twin (RIG.md §8, default) or the first-principles model")
    p.add_argument("--layout", choices=("composed", "separate"), default="composed",
                   help="composed: the loop's nodes in one rig_loop process (default); separate: a process per node")
    p.add_argument("--out", default=None, help="report folder (default runs/demo-<timestamp>)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--full", action="store_true", help="the research's 0.1 Hz grid, 0.1–10 Hz (long)")
    g.add_argument("--grid", default=None, metavar="F1,F2,...", help="frequencies [Hz]")
    p.add_argument("--multisine", action="store_true", help="one multisine per identification instead of stepped sines")
    p.add_argument("--settle-time", type=float, default=None, help="minimum settle time per step [s] (4)")
    p.add_argument("--settle-cycles", type=int, default=None, help="minimum settle periods per step (2)")
    p.add_argument("--periods", type=int, default=None, help="periods recorded per step (3)")
    p.add_argument("--command-amplitude", type=float, default=15.0, help="motor-speed excitation [rad/s] (15)")
    p.add_argument("--disturbance-amplitude", type=float, default=15.0, help="roll-moment excitation [N·m] (15)")
    p.add_argument("--hold-moment", type=float, default=150.0, help="drop-test hold moment [N·m] (150)")
    p.add_argument("--seed", type=int, default=0, help="sensor-noise seed of the plant (0)")
    p.add_argument("--timeout", type=float, default=120.0, help="seconds to wait for the graph to come up (120)")
    p.add_argument("--orders", choices=("fixed", "auto"), default="fixed",
                   help="fixed (default): command → roll 4 poles / 1 zero, roll moment → roll 2 / 1; auto: both chosen "
                        "by `ahis identify --orders auto` (χ² test against the points' std; candidate table in "
                        "identification/<channel>/orders.md)")
    p.set_defaults(func=cmd_demo)


# ------------------------------------------------------------------ progress

class Progress:
    """Stage i/n lines with the frequency and ETAs on stderr; measures the lockstep speed."""

    def __init__(self, plan: DemoPlan, n_stages: int) -> None:
        self.remaining = [t for _n, t in plan.stages()]
        self.n = n_stages
        self.i = 0
        self.t0 = time.monotonic()
        self.emulated_done = 0.0
        self.wall_in_runs = 0.0
        self.tty = sys.stderr.isatty()
        self._last = 0.0

    live_speed = 1.0

    def speed(self) -> float:
        return self.emulated_done / self.wall_in_runs if self.wall_in_runs > 5 else self.live_speed

    def stage(self, name: str) -> None:
        self.i += 1
        self.name = name
        self.say(f"[stage {self.i}/{self.n}] {name}  (elapsed {fmt_duration(time.monotonic() - self.t0)})", newline=True)

    def say(self, text: str, newline: bool = False) -> None:
        if self.tty and not newline:
            sys.stderr.write("\r" + text[:160].ljust(120))
        else:
            sys.stderr.write(("\n" if self.tty and newline else "") + text + "\n")
        sys.stderr.flush()

    def run_update(self, p, run_wall_s: float, exp_index: int) -> None:
        now = time.monotonic()
        if self.wall_in_runs + run_wall_s > 5:
            self.live_speed = (self.emulated_done + p.elapsed_s) / (self.wall_in_runs + run_wall_s)
        if not self.tty and now - self._last < 3.0 and p.state not in ("done", "aborted", "failed"):
            return
        self._last = now
        later = sum(self.remaining[exp_index + 1:])
        speed = max(self.live_speed, 0.02)
        total_eta = (p.eta_s + later) / speed
        what = f"{p.frequency_hz:6.3f} Hz" if p.frequency_hz else p.kind
        self.say(f"  [{self.i}/{self.n}] step {p.step_index + 1}/{max(1, p.step_count)} {what} {p.state:<9} "
                 f"{p.percent:5.1f}%  run ETA {fmt_duration(p.eta_s / speed)}  demo ETA ~{fmt_duration(total_eta)}"
                 f"  (lockstep {speed:.2f}× real time)")

    def run_done(self, emulated_s: float, wall_s: float) -> None:
        self.emulated_done += emulated_s
        self.wall_in_runs += wall_s
        if self.tty:
            sys.stderr.write("\n")


# ------------------------------------------------------------------ graph

class Graph:
    """The emulated rig graph as real processes; always stopped by :meth:`stop`."""

    def __init__(self, out: Path, plant_model: str, seed: int, layout: str = "composed") -> None:
        self.out = out
        self.layout = layout
        self.plant_model = plant_model
        self.seed = seed
        self.procs = []
        self.node = None
        self.safety = None
        self._clients: dict = {}

    def start(self, timeout_s: float) -> None:
        import rclpy

        from ahis_bringup.graph import available, graph, processes
        from ahis_bringup.graphcheck import wait_for_nodes
        from ahis_bringup.procs import start_process
        from ahis_common.ros import subscription

        specs = graph("emulated")
        ready = available(specs)
        missing = [s.name for s in specs if s not in ready]
        if missing:
            raise DemoError(f"not installed: {', '.join(missing)} (run bin/setup)")
        over = {"plant": {"clock_mode": "lockstep", "plant_model": self.plant_model, "seed": self.seed,
                          "lockstep_wait_for": "[motor_command, disturbance_command]"},
                "recorder": {"bag_root": str(self.out / "bags"), "use_sim_time": True},   # stamped in emulated time
                "safety_monitor": self.LOCKSTEP_SAFETY}
        log_dir = self.out / "logs"
        for ps in processes(ready, self.layout, over):
            self.procs.append(start_process(ps.name, ps.argv, log_dir))
        rclpy.init(args=[])
        self.node = rclpy.create_node("ahis_demo")
        subscription(self.node, "safety_status", self._on_safety)
        self.counts = {"lvdt": 0, "pressure": 0}
        self._count_subs = [subscription(self.node, key, lambda _m, k=key: self.counts.__setitem__(k, self.counts[k] + 1))
                            for key in self.counts]
        missing = wait_for_nodes(self.node, [s.name for s in ready], timeout_s=timeout_s,
                                 give_up=lambda: any(not p.alive() for p in self.procs))
        dead = [p.name for p in self.procs if not p.alive()]
        if missing or dead:
            raise DemoError(f"graph did not come up: missing {missing}, exited {dead}; logs in {log_dir}")

    LOCKSTEP_SAFETY = {"stale_timeout_s": 5.0, "stream_period_s": 0.002, "scheduling_priority": 0}
    """The safety monitor's parameters for lockstep emulation (limits and trip levels unchanged):

    - stale-stream timeout 5 s: the watchdog runs on the wall clock, and in lockstep on a 2-core
      machine the sensor nodes (not paced by the plant) stall for more than the 100 ms default
      now and then; the graph fault tests do the same;
    - stream period 2 ms (about one lockstep tick), twice safety.yaml's 1 ms: larger batches
      free more CPU for the rest of the graph, and no real-time loop needs the monitor's answer;
    - normal scheduling: a lockstep loop runs at normal scheduling too, and a real-time monitor
      would take the CPU from the loop it watches whenever a batch arrives.
    """

    def _on_safety(self, msg) -> None:
        self.safety = msg

    def call(self, key: str, request, timeout_s: float = 30.0):
        """A service call on a client kept for the whole demo: it polls sweep_status every 0.3 s, and
        every new client is a DDS reader and writer that all nine processes must discover and forget
        (the demo's servers live as long as the demo)."""
        from ahis_common.ros import call_service, service_client
        client = self._clients.get(key)
        if client is None:
            client = self._clients[key] = service_client(self.node, key)
        return call_service(self.node, key, request, timeout_s=timeout_s, client=client)

    def wait_emulated(self, seconds: float, timeout_s: float = 300.0) -> None:
        """Let ``seconds`` of experiment time pass (the sweep manager's latest AdcFrame stamp)."""
        from ahis_common.ros import stamp_to_ns
        from ahis_common.topics import service
        req = service("sweep_status")[1].Request()
        t0 = stamp_to_ns(self.call("sweep_status", req).progress.header.stamp)
        deadline = time.monotonic() + timeout_s
        while stamp_to_ns(self.call("sweep_status", req).progress.header.stamp) - t0 < seconds * 1e9:
            if time.monotonic() > deadline:
                raise DemoError(f"experiment time did not advance {seconds:g} s within {timeout_s:g} s (plant stalled?)")
            self.spin(0.2)

    def spin(self, seconds: float) -> None:
        import rclpy
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            rclpy.spin_once(self.node, timeout_sec=min(0.05, max(0.0, deadline - time.monotonic())))

    def arm(self, timeout_s: float = 90.0) -> None:
        """Arm the compensator (passive mode passes the excitation through; lqg closes the loop)."""
        from std_srvs.srv import SetBool, Trigger
        deadline = time.monotonic() + timeout_s
        while min(self.counts.values()) < 200 and time.monotonic() < deadline:
            self.spin(0.2)          # both sensor streams flowing (the monitor's stale watchdog needs them)
        if min(self.counts.values()) < 200:
            raise DemoError(f"sensor streams did not start: {self.counts} messages received")
        for sub in self._count_subs:      # 2 kHz of messages this process no longer needs (~10 % of a core)
            self.node.destroy_subscription(sub)
        self._count_subs = []
        if self.safety is not None and self.safety.tripped:
            # a start-up trip (a sensor node later than the plant's first ticks) is reset once, said aloud
            print(f"  safety monitor tripped during start-up ({self.safety.trip_reason}); resetting it",
                  file=sys.stderr)
            r = self.call("safety_reset", Trigger.Request())
            if not r.success:
                raise DemoError(f"safety reset refused: {r.message}")
            self.spin(0.5)
        msg = ""
        while time.monotonic() < deadline:
            r = self.call("arm", SetBool.Request(data=True))
            if r.success:
                return
            msg = r.message
            self.spin(0.5)
        raise DemoError(f"compensator refused to arm: {msg}")

    CENTRE_TOLERANCE_RAD = 2e-3
    CENTRE_MAX_S = 30.0
    FIRST_READING_S = 15.0
    """Wall time for a new roll subscription's first reading: it must first be discovered and
    matched by the publisher's process, which takes seconds on a loaded machine."""

    def centre(self) -> float:
        """Bring the body back to level before an experiment; returns the roll found [rad].

        The stepped sines of the command sweep end each step at whatever phase the next one
        starts, so the actuator (an integrator of the motor speed) can end displaced by several
        mm, a static roll of tens of mrad, and an LQG armed on such an offset drives its command
        into the clamp from the first tick and oscillates. The research's integral baseline (compensator mode ``integral``, stable on the
        twin) levels the body slowly and without saturating; then the compensator goes back to
        passive. Emulated time, at most CENTRE_MAX_S.
        """
        from ahis_common.ros import subscription
        from ahis_common.topics import service
        roll: list[float] = []
        sub = subscription(self.node, "lvdt", lambda m: roll.append(float(m.roll_angle_rad)) if m.valid else None)
        try:
            deadline = time.monotonic() + self.FIRST_READING_S
            while not roll and time.monotonic() < deadline:
                self.spin(0.1)
            if not roll:
                raise DemoError(f"no roll reading to level the body on within {self.FIRST_READING_S:g} s "
                                f"({sub.get_publisher_count()} /sensors/lvdt publishers matched)")
            found = roll[-1]
            if abs(found) <= self.CENTRE_TOLERANCE_RAD:
                return found
            request = service("set_mode")[1].Request
            r = self.call("set_mode", request(mode="integral", preset=""))
            if not r.success:
                raise DemoError(f"levelling refused: {r.message}")
            waited = 0.0
            try:
                while waited < self.CENTRE_MAX_S and not (abs(roll[-1]) <= self.CENTRE_TOLERANCE_RAD / 2):
                    self.wait_emulated(0.5)
                    waited += 0.5
            finally:
                r = self.call("set_mode", request(mode="passive", preset=""))
                if not r.success:
                    raise DemoError(f"passive mode refused after levelling: {r.message}")
            print(f"  levelled the body: roll {found * 1e3:.1f} mrad -> {roll[-1] * 1e3:.1f} mrad in {waited:g} s "
                  "(integral baseline)", file=sys.stderr)
            return found
        finally:
            self.node.destroy_subscription(sub)

    def stop(self) -> None:
        from ahis_bringup.procs import stop_all
        if self.node is not None:
            import rclpy
            with contextlib.suppress(Exception):
                self.node.destroy_node()
            rclpy.try_shutdown()
            self.node = None
        stop_all(self.procs, grace_s=8.0)


def run_experiment(g: Graph, prog: Progress, exp_index: int, key: str, goal) -> tuple[str, float, float]:
    """Run a sweep / drop test as its action (``key``: ``sweep`` or ``drop_test``), following its
    feedback to its end; (bag path, emulated s, wall s)."""
    from ahis_sysid.experiment_client import ExperimentError, run_experiment as run_action
    t0 = time.monotonic()
    try:
        result = run_action(g.node, key, goal, on_feedback=lambda p: prog.run_update(p, time.monotonic() - t0, exp_index),
                            ready_timeout_s=120.0)
    except ExperimentError as exc:
        raise DemoError(str(exc)) from None
    wall = time.monotonic() - t0
    prog.run_done(result.elapsed_s, wall)
    if result.state != "done":
        raise DemoError(f"run {result.run_name or key} {result.state}: {result.message}")
    return result.bag_path, float(result.elapsed_s), wall


# ------------------------------------------------------------------ the command

def build_plan(args) -> DemoPlan:
    from ahis_common.errors import UsageError
    try:
        grid = (full_grid() if args.full else parse_grid(args.grid) if args.grid
                else MULTISINE_GRID_HZ if args.multisine else DEFAULT_GRID_HZ)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    d = Timing()
    timing = Timing(settle_time_s=d.settle_time_s if args.settle_time is None else args.settle_time,
                    settle_cycles=d.settle_cycles if args.settle_cycles is None else args.settle_cycles,
                    periods=d.periods if args.periods is None else args.periods)
    if timing.periods < 1 or timing.settle_cycles < 0 or timing.settle_time_s < 0:
        raise UsageError("--periods must be >= 1, --settle-* >= 0")
    default = not (args.full or args.grid or args.multisine)
    return DemoPlan(grid_hz=tuple(grid), timing=timing, multisine=args.multisine,
                    disturbance_grid_hz=DEFAULT_DISTURBANCE_GRID_HZ if default else None,
                    command_amplitude_rad_s=args.command_amplitude,
                    disturbance_amplitude_nm=args.disturbance_amplitude, drop_hold_moment_nm=args.hold_moment)


def cmd_demo(args) -> int:
    plan = build_plan(args)
    out = Path(args.out) if args.out else Path(os.environ.get("AHIS_ROOT", ".")) / "runs" / time.strftime("demo-%Y%m%d-%H%M%S")
    if out.exists() and any(out.iterdir()):
        print(f"ahis demo: report folder {out} exists and is not empty; bags and reports are never "
              "overwritten — give another --out (or leave it out for runs/demo-<timestamp>)", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    print(f"ahis demo: report folder {out}; plant {args.plant}; {grid_text(plan)} "
          f"({'multisine' if plan.multisine else 'stepped sine'}); "
          f"{fmt_duration(plan.total_time_s())} of emulated experiments", file=sys.stderr)
    old_term = signal.signal(signal.SIGTERM, lambda *_a: (_ for _ in ()).throw(KeyboardInterrupt()))
    g = Graph(out, args.plant, args.seed, args.layout)
    t_start = time.monotonic()
    try:
        results = _workflow(g, plan, out, args, t_start)
    except DemoError as exc:
        print(f"\nahis demo: {exc}", file=sys.stderr)
        return 1
    finally:
        sys.stderr.write("\nstopping the graph\n")
        g.stop()
        signal.signal(signal.SIGTERM, old_term)
    print(f"ahis demo: done in {fmt_duration(results['wall_s'])}; report {out / 'report.html'}", file=sys.stderr)
    print(out / "report.md")
    return 0


def _sweep_goal(plan: DemoPlan, channel: str, amplitude: float, mode: str, preset: str, name: str):
    from ahis_common.topics import action
    t = plan.timing
    # stepped sines from the highest frequency down: the lightly damped roll mode (ζ ≈ 0.05, decay
    # time ≈ 1.5 s) rings after the resonant steps; going down, each step follows one with a smaller
    # response, so the ringing it inherits is small against its own (seen: +4.7 dB at 3.5 Hz going up)
    return action("sweep")[1].Goal(
        kind="multisine" if plan.multisine else "stepped_sine", channel=channel,
        frequencies_hz=sorted(plan.grid_hz if channel == "motor_speed" else plan.dist_grid_hz, reverse=True), amplitude=float(amplitude), settle_time_s=float(t.settle_time_s),
        settle_cycles=int(t.settle_cycles), record_periods=int(t.periods), controller_mode=mode,
        controller_preset=preset, run_name=name)


def _workflow(g: Graph, plan: DemoPlan, out: Path, args, t_start: float) -> dict:
    """Run the experiments on ``g`` and each bag through its stage (ahis_bringup.workflow); write
    the report. Returns results.json's content."""
    from ahis_common.topics import action
    from ahis_lqg.core import presets
    from ahis_lqg.core.design import from_tf
    from ahis_lqg.core.modelfile import channels_from, write_design_model
    from ahis_lqg.core.models import twin_channels
    from ahis_lqg.core.predict import input_response, predict
    from ahis_plant_sim.core.twin import command_to_roll_chain

    n_stages = 1 + len(plan.stages()) + 2  # graph up, experiments, design, report
    prog = Progress(plan, n_stages)
    res: dict = {"plant": args.plant, "grid_hz": list(plan.grid_hz), "disturbance_grid_hz": list(plan.dist_grid_hz),
                 "runs": {}, "files": {}}
    rel = functools.partial(in_folder, out)
    orders_auto = args.orders == "auto"

    def run(exp_index: int, key: str, goal, name: str) -> str:
        bag, emulated_s, wall_s = run_experiment(g, prog, exp_index, key, goal)
        res["runs"][name] = {"bag": rel(bag), "emulated_s": emulated_s, "wall_s": wall_s}
        return bag

    prog.stage("starting the emulated rig graph (lockstep)")
    g.start(args.timeout)
    g.arm()

    # 1. command → roll
    prog.stage("open-loop sweep: motor-speed command → roll (compensator passive)")
    bag = run(0, "sweep", _sweep_goal(plan, "motor_speed", plan.command_amplitude_rad_s, "passive", "",
                                      "command_roll_open"), "command_roll_open")
    command = wf.identify(bag, wf.MOTOR, wf.LVDT, out / "identification" / "command_roll", 4, 1,
                          "motor-speed command → roll (open loop)", auto=orders_auto)
    fit_c = command.fit
    if fit_c.n_poles != 4 or fit_c.n_zeros > 3:   # modelfile.eq_8_2_form: the design's realisation
        raise DemoError(f"--orders auto chose {fit_c.n_poles} poles / {fit_c.n_zeros} zeros for command → roll "
                        "(identification/command_roll/orders.md); the LQG design needs 4 poles and ≤ 3 zeros "
                        "(eq 8.2 form) — rerun with --orders fixed")
    f_band = command.table.freq_hz
    err_db = analysis.db(siso_response(fit_c.model, f_band)) - analysis.db(siso_response(command_to_roll_chain(), f_band))
    res["command_fit"] = {"num": list(map(float, fit_c.num)), "den": list(map(float, fit_c.den)),
                          "poles": fit_c.n_poles, "zeros": fit_c.n_zeros, "orders": args.orders,
                          "fit_percent": fit_c.statistics.fit_percent, "stable": bool(fit_c.stable),
                          "max_abs_error_vs_twin_db": float(np.max(np.abs(err_db))),
                          "band_hz": [float(f_band.min()), float(f_band.max())], "points": len(f_band)}

    # 2. design
    prog.stage("LQG design from the identified model (moderate, aggressive)")
    comp_dir = out / "compensators"
    comp_dir.mkdir(exist_ok=True)
    design_model = comp_dir / "design_model.yaml"
    write_design_model(design_model, fit_c.num, fit_c.den,
                       description=f"identified from {rel(bag)} ({fit_c.n_poles} poles, {fit_c.n_zeros} zeros)")
    designs = {}
    for s in plan.settings:
        outcome = wf.design(design_model, s, comp_dir / f"{s}.yaml")
        designs[s], pred = outcome.design, outcome.prediction
        # the research's own design (eq 8.2 controller model, RIG.md §7) on the same emulated plant
        ref = presets.preset_design(s, ts=wf.TS)
        res.setdefault("designs", {})[s] = {
            "file": rel(comp_dir / f"{s}.yaml"), "K": outcome.design.K.ravel().tolist(),
            "gain_margin_db": pred.gain_margin_db, "phase_margin_deg": pred.phase_margin_deg,
            "stable_on_design_model": pred.closed_loop_stable,
            "twin_peak_attenuation_db": (outcome.twin_prediction or pred).peak_attenuation_db,
            "eq_8_2_design_on_twin_peak_attenuation_db": float(
                predict(twin_channels(), ref.compensator_ss(), wf.TS, np.geomspace(0.2, 10, 400)).peak_attenuation_db)}
        prog.say(f"  {s}: K = {np.round(outcome.design.K.ravel(), 3).tolist()}  GM {pred.gain_margin_db:.1f} dB  "
                 f"PM {pred.phase_margin_deg:.0f}°", newline=True)

    # 3.–5. per setting (open loop, then each compensator): roll-moment sweep, then a drop test
    drops, closed = {}, {}
    for j, s in enumerate(("open loop",) + tuple(plan.settings)):
        mode, preset = ("passive", "") if s == "open loop" else ("lqg", str((comp_dir / f"{s}.yaml").resolve()))
        name = "disturbance_roll_open" if s == "open loop" else f"disturbance_roll_{s}"
        prog.stage(f"{'open' if s == 'open loop' else 'closed'}-loop sweep: roll moment → roll"
                   + ("" if s == "open loop" else f", LQG {s}"))
        g.centre()
        bag = run(1 + 2 * j, "sweep", _sweep_goal(plan, "disturbance", plan.disturbance_amplitude_nm, mode, preset,
                                                  name), name)
        if s == "open loop":
            disturbance = wf.identify(bag, wf.DIST, wf.LVDT, out / "identification" / name, 2, 1,
                                      "roll moment → roll (open loop)", auto=orders_auto)
            fit_d = disturbance.fit
            res["disturbance_fit"] = {"num": list(map(float, fit_d.num)),
                                      "den": list(map(float, fit_d.den)),
                                      "fit_percent": fit_d.statistics.fit_percent,
                                      "poles": fit_d.n_poles, "zeros": fit_d.n_zeros, "orders": args.orders}
            plant = channels_from(from_tf(fit_c.num, fit_c.den), from_tf(fit_d.num, fit_d.den))
        else:
            closed[s] = wf.identify(bag, wf.DIST, wf.LVDT, out / "identification" / name, None, 0,
                                    f"roll moment → roll (closed loop, {s})")

        prog.stage(f"drop test ({s})")
        g.wait_emulated(plan.drop_settle_s)
        name = "drop_" + s.replace(" ", "_")
        goal = action("drop_test")[1].Goal(hold_moment_nm=plan.drop_hold_moment_nm, hold_time_s=plan.drop_hold_s,
                                           record_time_s=plan.drop_record_s, controller_mode=mode,
                                           controller_preset=preset, run_name=name)
        rec = wf.drop_record(run(2 + 2 * j, "drop_test", goal, name))
        # predicted: the identified plant (with the compensator) driven by the moment actually
        # applied, from the roll measured before the hold (superposition; linear models)
        yp = rec.baseline_mrad + input_response(plant, None if s == "open loop" else designs[s].compensator_ss(),
                                                wf.TS, rec.moment_knm)
        drops[s] = wf.compare_drop(rec, yp, plan.drop_hold_s)
        res.setdefault("drops", {})[s] = drops[s].summary

    cl = wf.closed_loop(plan, plant, designs, disturbance, closed)
    res["attenuation"] = [a.__dict__ for a in cl.attenuation]

    g.spin(0.5)
    safety = g.safety
    res["safety"] = {"received": False} if safety is None else {
        "received": True, "tripped": bool(safety.tripped), "trip_reason": safety.trip_reason,
        "peaks": dict(zip(safety.names, map(float, safety.peaks)))}
    prog.stage("report")
    res["wall_s"] = time.monotonic() - t_start
    res["lockstep_speed"] = prog.speed()
    try:
        demo_report.write(out, wf.DemoOutcome(plan, res, command, command_to_roll_chain(), disturbance, closed, cl, drops, safety))
    except demo_report.ReportError as exc:
        raise DemoError(str(exc)) from None
    return res
