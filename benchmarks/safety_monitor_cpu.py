"""The safety monitor's own CPU, per thread, beside a stand-in for the 1 kHz loop's three streams.

    bin/env.sh python benchmarks/safety_monitor_cpu.py [--seconds 8] [--repeats 3]
        [--period 0.001 --period 0.005 ...] [--executor events --executor single]
        [--command LABEL=CMD ...]

The stand-in (benchmarks/_rig_loop_standin.py) publishes /rig/motor_speed_command,
/sensors/pressure and /sensors/lvdt at 1 kHz; the monitor, installed configuration, runs in its
own process at its own scheduling. For each variant (each ``--period``: the monitor's
``stream_period_s``; each ``--executor``: its process's executor, ``AHIS_MONITOR_EXECUTOR``;
each ``--command``: another monitor's command line, e.g. an older commit's), runs alternate so that the machine's background load spreads over all of them.
First, the cost of taking one reading as a message object and raw with its fields read
(``ahis_common.cdr``), in this process. Then, per run, the process's share of one core and that of its busiest threads (main: the
executor's; python: the other Python threads, the stream thread among them; dds: DDS's), from
/proc; then each variant's median and range. Absolute shares scale with the machine's speed:
compare variants of one run, not figures of different days.

Seen with it (2026-12-24 evening, slowed machine, 3 runs each, alternating): the monitor of
``adb5d98`` (streams on its executor, 1 ms pacing, message objects) 31.4 % [31.1, 34.0]; with
its streams and watchdog on a thread of their own, read raw, 17.6 % [16.6, 20.1].
"""
from __future__ import annotations

import argparse
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from graph_cpu import HZ, process_ticks, threads  # noqa: E402

WARM_UP_S = 3.0
"""Node start-up and discovery before the stand-in starts; then as long again before measuring."""


def installed_monitor() -> list[str]:
    from ahis_bringup.graph import graph
    return next(s for s in graph("emulated") if s.name == "safety_monitor").argv()


def measure(cmd: list[str], seconds: float, env: dict, log: Path) -> dict:
    with open(log, "w") as out:
        mon = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env)
        standin = None
        try:
            time.sleep(WARM_UP_S)
            if mon.poll() is not None:
                raise RuntimeError(f"the monitor exited at start ({mon.returncode}): see {log}")
            standin = subprocess.Popen([sys.executable, str(HERE / "_rig_loop_standin.py"),
                                        str(seconds + 2 * WARM_UP_S)], env=env, stdout=subprocess.DEVNULL)
            time.sleep(WARM_UP_S)
            t0, ticks0, th0 = time.monotonic(), process_ticks(mon.pid), threads(mon.pid)
            time.sleep(seconds)
            elapsed, ticks1, th1 = time.monotonic() - t0, process_ticks(mon.pid), threads(mon.pid)
        finally:
            if standin is not None:
                standin.wait(timeout=seconds + 60)
            mon.send_signal(2)
            try:
                mon.wait(timeout=30)
            except subprocess.TimeoutExpired:
                mon.kill()
    if ticks0 is None or ticks1 is None:
        raise RuntimeError(f"the monitor exited while measured: see {log}")
    per_thread: dict[str, float] = {}
    for tid, (comm, _sched, run, _wait) in th1.items():
        if tid in th0:
            # Python does not name its threads for the OS: the stream thread is among "python"
            label = "main" if tid == mon.pid else ("dds" if comm.startswith("dds.") else "python")
            per_thread[label] = per_thread.get(label, 0.0) + (run - th0[tid][2]) / 1e9 / elapsed * 100
    text = log.read_text(errors="replace")
    return {"process": (ticks1 - ticks0) / HZ / elapsed * 100, "threads": per_thread,
            "tripped": "TRIP" in text}


def take_cost(n: int = 2000, repeats: int = 5) -> dict[str, list[float]]:
    """µs per LvdtReading taken from a reader holding ``n`` queued: as a message object (what
    the executor's callbacks get) and raw + :class:`ahis_common.cdr.ScalarReader` (what the
    monitor's stream thread does), side by side in one process, ``repeats`` rounds."""
    import rclpy
    from ahis_common.cdr import ScalarReader
    from ahis_common.ros import qos_profile
    from ahis_common.topics import topic
    from rclpy.qos import HistoryPolicy
    t = topic("lvdt")
    qos = qos_profile(t.qos)
    qos.history, qos.depth = HistoryPolicy.KEEP_LAST, n
    reader = ScalarReader(t.msg_class, ("roll_angle_rad", "left_displacement_m", "right_displacement_m", "valid",
                                        "header.stamp.sec", "header.stamp.nanosec"))
    rclpy.init(args=[])
    node = rclpy.create_node("take_cost")
    try:
        pub = node.create_publisher(t.msg_class, "take_cost_lvdt", qos)
        subs = {"message": node.create_subscription(t.msg_class, "take_cost_lvdt", lambda _m: None, qos),
                "raw + read": node.create_subscription(t.msg_class, "take_cost_lvdt", lambda _m: None, qos, raw=True)}
        time.sleep(0.5)
        out: dict[str, list[float]] = {k: [] for k in subs}
        msg = t.msg_class()
        msg.header.frame_id = "base_link"
        for _ in range(repeats):
            for k in range(n):
                msg.sequence = k
                pub.publish(msg)
            time.sleep(0.3)
            for label, sub in subs.items():
                raw, taken, t0 = label != "message", 0, time.perf_counter()
                while True:
                    with sub.handle:
                        got = sub.handle.take_message(sub.msg_type, raw)
                    if got is None:
                        break
                    if raw:
                        reader.read(got[0])
                    else:
                        m = got[0]
                        (m.roll_angle_rad, m.left_displacement_m, m.right_displacement_m, m.valid,
                         m.header.stamp.sec, m.header.stamp.nanosec)
                    taken += 1
                out[label].append((time.perf_counter() - t0) / max(taken, 1) * 1e6)
        return out
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=8.0, help="measured time per run [8 s]")
    ap.add_argument("--repeats", type=int, default=3, help="runs per variant [3]")
    ap.add_argument("--period", type=float, action="append", default=[],
                    help="stream_period_s of a variant of the installed monitor [s] (repeatable)")
    ap.add_argument("--executor", action="append", default=[], choices=("events", "single"),
                    help="the installed monitor with this executor (AHIS_MONITOR_EXECUTOR; repeatable)")
    ap.add_argument("--command", action="append", default=[],
                    help="LABEL=CMD: another monitor's command line as a variant (repeatable)")
    args = ap.parse_args(argv)
    base = installed_monitor()
    variants = {f"installed, stream_period_s {p:g}": base + ["-p", f"stream_period_s:={p}"] for p in args.period}
    for name in args.executor:
        variants[f"installed, {name} executor"] = ["env", f"AHIS_MONITOR_EXECUTOR={name}", *base]
    for spec in args.command:
        label, _, cmd = spec.partition("=")
        if not cmd:
            ap.error(f"--command wants LABEL=CMD, got {spec!r}")
        variants[label] = shlex.split(cmd)
    if not variants:
        variants["installed"] = base
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(60 + os.getpid() % 40))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    costs = take_cost()
    print("one LvdtReading taken from a queue of 2000 [µs], median [min, max] of 5 rounds: " + "; ".join(
        f"{label} {statistics.median(v):.1f} [{min(v):.1f}, {max(v):.1f}]" for label, v in costs.items()), flush=True)
    logs = Path(tempfile.mkdtemp(prefix="ahis_monitor_cpu_"))
    results: dict[str, list[dict]] = {label: [] for label in variants}
    print(f"safety monitor beside three 1 kHz streams, {args.seconds:g} s per run, {args.repeats} runs "
          f"per variant, alternating; % of one core ({os.cpu_count()} cores); logs in {logs}", flush=True)
    for r in range(args.repeats):
        for i, (label, cmd) in enumerate(variants.items()):
            res = measure(cmd, args.seconds, env, logs / f"run{r}_{i}.log")
            results[label].append(res)
            busiest = ", ".join(f"{k} {v:.1f}" for k, v in sorted(res["threads"].items(), key=lambda kv: -kv[1])
                                if v >= 0.5)
            print(f"  {label:36s} {res['process']:5.1f} %  ({busiest}){'  TRIPPED' if res['tripped'] else ''}",
                  flush=True)
    print("median [min, max] of the process's share:")
    for label, runs in results.items():
        shares = [r["process"] for r in runs]
        print(f"  {label:36s} {statistics.median(shares):5.1f} %  [{min(shares):.1f}, {max(shares):.1f}]")
    return 1 if any(r["tripped"] for runs in results.values() for r in runs) else 0


if __name__ == "__main__":
    raise SystemExit(main())
