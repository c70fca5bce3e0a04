"""The loop benchmarks of issue 14 (``ahis bench loop`` / ``ahis bench lockstep``), as functions.

Both start a real graph (:func:`ahis_bringup.graph.processes`, either layout) on a leased
isolated ROS domain, measure, stop everything and return one flat dict with exactly the
issue's fields; the CLI (``ahis_bringup/cli/bench.py``) and the scripts under
``benchmarks/`` print it. Nothing here asserts timing.

- :func:`loop`: real time, compensator armed in LQG moderate, safety monitor and recorder
  running (and recording the window). Latency = the compensator's own stamp → publish
  figure (ControllerStatus, sampled at its status rate); ``command_latency_us`` = the same
  span for every recorded command (its DDS publish time in the bag minus the stamp of the
  reading it answers; ``commands_recorded`` of them); missed fraction = the gaps in the
  compensator's reading sequence over the window; also ``backlog_fraction`` (readings
  the compensator took into its estimator without answering: it was behind and answered
  the newest). Emulated graph: period error = |Δ tick start − 1 ms| of the plant's tick
  thread, over the whole run (its timing report), ``late_fraction`` = frames published
  after their next tick was due (caught up in a burst), ``missed_fraction_plant`` =
  frames skipped by a stall longer than the plant's catch-up limit. Real graph: period
  error over the recorded AdcFrame stamps. ``bag_gaps``: /rig/adc sequence numbers
  missing from the bag between its first and last frame.
- :func:`lockstep`: the whole demo graph (plant waiting for both commands, LQG moderate
  armed, recorder recording, sweep manager running a closed-loop stepped sine): emulated s
  per wall s of the sweep, the plant's missed deadlines, and the samples of the six 1 kHz
  streams in the bag against the sequence span each covers.
"""
from __future__ import annotations

import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ahis_common.topics import TICK_PERIOD_S

STREAMS = ("/rig/adc", "/rig/truth", "/sensors/lvdt", "/sensors/pressure", "/rig/motor_speed_command",
           "/rig/disturbance_command")
"""The 1 kHz streams (one message per tick each) whose completeness a bag shows."""


class BenchError(RuntimeError):
    """The graph could not be brought to the state a figure needs (up, armed, recording); the text says why."""


@dataclass(frozen=True)
class SampleCounts:
    """What a bag holds of the loop's streams (:func:`bag_sample_counts`)."""

    streams: dict[str, tuple[int, int]]
    """Per stream: (samples recorded, samples expected = the span of sequence numbers recorded)."""
    missed_deadlines: int
    """The largest PlantTruth.missed_deadlines in the bag."""
    skipped_ticks: int
    """The largest PlantTruth.skipped_ticks: frames never published, so missing samples beyond
    them were lost on the way."""

    @property
    def recorded(self) -> int:
        return sum(r for r, _ in self.streams.values())

    @property
    def expected(self) -> int:
        return sum(e for _, e in self.streams.values())


def bag_sample_counts(bag_dir: str | Path, streams: tuple[str, ...] = STREAMS) -> SampleCounts:
    """Count each stream's samples in a bag against the span of its sequence numbers.

    Parameters
    ----------
    bag_dir : str or Path
        The bag's folder.
    streams : tuple of str
        Topics to count (default: the loop's 1 kHz streams).

    Returns
    -------
    SampleCounts
    """
    from ahis_sysid.bag import BagReader
    seqs: dict[str, list[int]] = {s: [] for s in streams}
    missed = skipped = 0
    for ch, _t, msg in BagReader(bag_dir, streams).messages(decode=True):
        name = ch.topic
        seqs[name].append(int(msg.sequence))
        if name == "/rig/truth":
            missed, skipped = max(missed, int(msg.missed_deadlines)), max(skipped, int(msg.skipped_ticks))
    counts = {}
    for name, values in seqs.items():
        u = np.unique(np.asarray(values, dtype=np.int64))
        counts[name] = (int(u.size), int(u[-1] - u[0] + 1) if u.size else 0)
    return SampleCounts(counts, missed, skipped)


def _stats(values: np.ndarray) -> dict[str, float]:
    if values.size == 0:
        return {"p50": float("nan"), "p99": float("nan"), "max": float("nan")}
    return {"p50": float(np.percentile(values, 50)), "p99": float(np.percentile(values, 99)),
            "max": float(values.max())}


class _Graph:
    """A layout of a graph as processes on a leased domain, plus one probe node; always stopped."""

    def __init__(self, graph_name: str, layout: str, overrides: dict[str, dict[str, object]],
                 log_dir: Path, pre: list[tuple[str, list[str]]] = ()) -> None:
        from ahis_bringup.domain import lease_domain
        self.lease = lease_domain()
        os.environ["ROS_DOMAIN_ID"] = str(self.lease.domain_id)
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.graph_name, self.layout, self.overrides, self.log_dir = graph_name, layout, overrides, log_dir
        self.pre = list(pre)
        self.procs: list = []
        self.node = None

    def __enter__(self) -> "_Graph":
        import rclpy
        from ahis_bringup.graph import graph, processes
        from ahis_bringup.graphcheck import wait_for_nodes
        from ahis_bringup.procs import start_process
        specs = graph(self.graph_name)
        try:
            for name, argv in self.pre:
                self.procs.append(start_process(name, argv, self.log_dir))
            for ps in processes(specs, self.layout, self.overrides):
                self.procs.append(start_process(ps.name, ps.argv, self.log_dir))
            rclpy.init(args=[])
            self.node = rclpy.create_node("ahis_bench")
            missing = wait_for_nodes(self.node, [s.name for s in specs], timeout_s=120.0,
                                     give_up=lambda: any(not p.alive() for p in self.procs))
            dead = [p.name for p in self.procs if not p.alive()]
            if missing or dead:
                raise BenchError(f"graph did not come up: missing {missing}, exited {dead}; logs in {self.log_dir}")
        except BaseException:
            self.__exit__()
            raise
        return self

    def call(self, key: str, request, timeout_s: float = 30.0):
        from ahis_common.ros import call_service
        return call_service(self.node, key, request, timeout_s=timeout_s)

    def spin(self, seconds: float) -> None:
        import rclpy
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(self.node, timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    def __exit__(self, *_exc) -> None:
        import rclpy
        from ahis_bringup.procs import stop_all
        if self.node is not None:
            self.node.destroy_node()
            self.node = None
            rclpy.try_shutdown()
        stop_all(self.procs)
        self.lease.release()


def _arm_lqg(g: _Graph, status: list, timeout_s: float = 90.0) -> None:
    from ahis_common.topics import service
    deadline = time.monotonic() + timeout_s
    while not status or status[-1].last_sequence < 500:
        g.spin(0.1)
        if time.monotonic() > deadline:
            raise BenchError("no readings reached the compensator")
    r = g.call("set_mode", service("set_mode")[1].Request(mode="lqg", preset="moderate"))
    if not r.success:
        raise BenchError(f"set_mode refused: {r.message}")
    while True:
        r = g.call("arm", service("arm")[1].Request(data=True))
        if r.success:
            return
        if time.monotonic() > deadline:
            raise BenchError(f"the compensator did not arm within {timeout_s:g} s: {r.message}")
        g.spin(0.5)


def _device_delays(timing_file: Path, adc_sequence: np.ndarray, adc_published_ns: np.ndarray) -> dict[str, Any]:
    """Where a real-graph frame's time goes before the compensator, from the fake device's own
    record (``fake_device --timing``: sequence and wall time of every frame it wrote):
    ``device_slip_us``, how far behind its 1 kHz schedule the device wrote each frame of the
    recorded window (relative to its least-late frame; the device process is starved or not),
    and ``device_to_bridge_us``, the device's write → the bridge's AdcFrame publish (the pty,
    the bridge's read and decode)."""
    sent = np.load(timing_file)["sent"]
    if not sent.size or not adc_sequence.size:
        return {}
    seq, wall = sent[:, 0], sent[:, 1]
    keep = (seq >= adc_sequence.min()) & (seq <= adc_sequence.max())
    seq, wall = seq[keep], wall[keep]
    slip = (wall - wall[0]) - (seq - seq[0]) * int(TICK_PERIOD_S * 1e9)
    by_seq = dict(zip(seq.tolist(), wall.tolist()))
    pairs = [(p, by_seq[q]) for q, p in zip(adc_sequence.tolist(), adc_published_ns.tolist()) if q in by_seq]
    delay = np.array([p - w for p, w in pairs], dtype=np.float64)
    return {"device_slip_us": _stats((slip - slip.min()) / 1e3),
            "device_to_bridge_us": _stats(delay / 1e3) if delay.size else None}


def loop(seconds: float, layout: str = "composed", graph_name: str = "emulated",
         tick_priority: int | None = None) -> dict[str, Any]:
    """Real-time loop figures (see the module docstring); ``graph_name`` real = rig bridge + fake device;
    ``tick_priority``: the plant's SCHED_FIFO tick priority (None: its params file's)."""
    from ahis_bringup.procs import executable_path
    from ahis_common.ros import subscription
    from ahis_common.topics import service
    work = Path(tempfile.mkdtemp(prefix="ahis_bench_loop_"))
    over: dict[str, dict[str, object]] = {"recorder": {"bag_root": str(work / "bags")}}
    pre = []
    if graph_name == "emulated":
        over["plant"] = {"clock_mode": "realtime", "timing_report_file": str(work / "plant_timing.json")}
        if tick_priority is not None:
            over["plant"]["tick_priority"] = tick_priority
    else:
        link = work / "rig_tty"
        pre = [("fake_device", [str(executable_path("ahis_rig_bridge", "fake_device")), "--link", str(link),
                                "--model", "identified", "--timing", str(work / "device_timing.npz")])]
        over["rig_bridge"] = {"device": str(link)}
    with _Graph(graph_name, layout, over, work / "logs", pre) as g:
        status: list = []
        subscription(g.node, "controller_status", status.append)
        _arm_lqg(g, status)
        name = f"bench_loop_{layout}"
        r = g.call("record_start", service("record_start")[1].Request(name=name))
        if not r.success:
            raise BenchError(f"recording refused: {r.message}")
        g.spin(0.5)
        first = status[-1]
        g.spin(seconds)
        last = status[-1]
        stop = g.call("record_stop", service("record_stop")[1].Request())
        window = [s for s in status if first.last_sequence < s.last_sequence <= last.last_sequence]
    ticks = int(last.last_sequence - first.last_sequence)
    missed = int(last.missed_samples - first.missed_samples)
    latency = np.array([s.latency_s for s in window]) * 1e6
    from ahis_sysid.bag import BagReader
    stamp_fields = ["header.stamp.sec", "header.stamp.nanosec", "sequence"]
    with BagReader(stop.bag_path or r.bag_path, ["/rig/adc", "/rig/motor_speed_command"]) as bag:
        adc = bag.series("/rig/adc", stamp_fields)
        adc_published = bag.publish_times("/rig/adc")
        cmd = bag.series("/rig/motor_speed_command", stamp_fields)
        # every recorded command: its DDS publish time against the stamp of the reading it answers
        cmd_latency = (bag.publish_times("/rig/motor_speed_command") - cmd.stamps_ns()) / 1e3
    st, sq = adc.stamps_ns(), adc.fields["sequence"].astype(np.int64)
    order = np.argsort(sq)
    st, sq = st[order], sq[order]
    consecutive = np.diff(sq) == 1
    out = {"layout": layout, "graph": graph_name, "seconds": float(seconds), "ticks": ticks,
           "missed_fraction": missed / ticks if ticks else float("nan"),
           "latency_us": _stats(latency),
           "command_latency_us": _stats(cmd_latency),
           "commands_recorded": int(cmd_latency.size),
           "period_error_us": _stats(np.abs(np.diff(st)[consecutive] - 1_000_000) / 1e3),
           "backlog_fraction": int(last.backlog_readings - first.backlog_readings) / ticks if ticks else float("nan"),
           "bag_gaps": int(sq[-1] - sq[0] + 1 - np.unique(sq).size) if sq.size else None}
    device = work / "device_timing.npz"
    if device.exists():
        out.update(_device_delays(device, adc.fields["sequence"].astype(np.int64), adc_published))
    report = work / "plant_timing.json"
    if report.exists():
        import json
        rep = json.loads(report.read_text())
        if "period_error_us" in rep:
            out["period_error_us"] = rep["period_error_us"]
            n = max(int(rep["frames"]), 1)
            out["late_fraction"] = rep.get("late_ticks", 0) / n
            out["missed_fraction_plant"] = rep.get("missed_ticks", 0) / n
    return out


def lockstep(seconds: float, layout: str = "composed") -> dict[str, Any]:
    """The whole demo graph in lockstep (see the module docstring)."""
    from ahis_bringup.cli import demo
    from ahis_bringup.report.plan import DemoPlan
    from ahis_lqg.core import compfile
    from ahis_lqg.core.presets import preset_design

    from ahis_bringup.domain import lease_domain
    lease = lease_domain()
    os.environ["ROS_DOMAIN_ID"] = str(lease.domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    out = Path(tempfile.mkdtemp(prefix="ahis_bench_lockstep_"))
    # one frequency off the resonance, repeated until the sweep is about `seconds` long
    t = DemoPlan(grid_hz=(3.0,)).timing
    per_step = max(t.settle_time_s, t.settle_cycles / 3.0) + t.periods / 3.0
    plan = DemoPlan(grid_hz=tuple(3.0 + 0.01 * i for i in range(max(1, round(seconds / per_step)))))
    g = demo.Graph(out, "identified", seed=0, layout=layout)
    try:
        g.start(timeout_s=120)
        g.arm()
        comp = compfile.write(preset_design("moderate", ts=1e-3), out / "moderate.yaml")
        goal = demo._sweep_goal(plan, "disturbance", plan.disturbance_amplitude_nm, "lqg", str(comp), "bench")
        bag, emulated_s, wall_s = demo.run_experiment(g, demo.Progress(plan, 1), 0, "sweep", goal)
        g.spin(0.5)
    finally:
        g.stop()
        lease.release()
    counts = bag_sample_counts(bag)   # lockstep never skips a tick
    return {"layout": layout, "realtime_factor": emulated_s / wall_s, "missed_deadlines": counts.missed_deadlines,
            "samples_recorded": counts.recorded, "samples_expected": counts.expected}
