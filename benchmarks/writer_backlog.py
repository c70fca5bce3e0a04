"""What does a lagging outside reader cost the loop's writers?

    bin/env.sh python benchmarks/writer_backlog.py [--stop 4] [--depths 5000,1000] [--repeats 2]

A writer process publishes four of the rig's 1 kHz streams (/rig/adc, /rig/truth, /sensors/lvdt,
/sensors/pressure, their own message types) every millisecond with the rig-loop container's DDS
set-up (asynchronous writes, the loopback-UDP profile: ``ahis_common.ros.use_asynchronous_writes``,
``use_loopback_udp``), and times each tick's four ``publish`` calls. A reader process subscribes
to the four with the topics' QoS (reliable) or best effort, and is stopped (SIGSTOP) for
``--stop`` seconds in the middle of the run — a reader descheduled on a loaded machine, or one
behind its backlog. Reported per phase (before the stop, while stopped, the seconds after it
continues): median and p99 of the tick's publish time [µs], for each writer history depth and
reader reliability, alternating (the machine is shared).

The issue-14 loop's writers carry the topics' depth (``STREAM_QOS``, 5000 samples). A reliable
reader that does not acknowledge leaves its samples unacknowledged in each writer's history; a
best-effort reader leaves nothing there. Nothing here asserts timing.

Measured 2026-12-24 19:35, slowed machine (``bench_lqg_tick.py`` median 22 µs against the
README's quiet 12 µs), nothing else running, ``--repeats 1``, one tick's four writes [µs]
median / p99, before the stop → while the reader is stopped 4 s → the 4 s after:

- depth 5000, reliable reader: 124 / 1249 → **162** / 439 → 110 / 3837
- depth 5000, best-effort reader: 110 / 3049 → 108 / 169 → 115 / 3044
- depth 1000, reliable reader: 123 / 377 → **170** / 306 → 122 / 3458
- depth 1000, best-effort reader: 115 / 3600 → 106 / 156 → 105 / 1095

So a stopped reliable reader makes every write ~50 % dearer while it lags (earlier hand runs of
the same set-up: up to 2.5×), at either depth; a best-effort one costs nothing. The multi-ms
p99s come and go in every phase and with either reader: they are not the stop's.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

STREAMS = ("adc", "truth", "lvdt", "pressure")


def writer(seconds: float, depth: int) -> None:
    from ahis_common.ros import use_asynchronous_writes, use_loopback_udp
    use_asynchronous_writes()
    use_loopback_udp()
    import numpy as np
    import rclpy

    from ahis_common.ros import qos_profile
    from ahis_common.topics import topic
    rclpy.init()
    node = rclpy.create_node("backlog_writer")
    pubs, msgs = [], []
    for key in STREAMS:
        t = topic(key)
        q = qos_profile(t.qos)
        q.depth = depth
        pubs.append(node.create_publisher(t.msg_class, t.ros_name, q))
        msgs.append(t.msg_class())
    while any(p.get_subscription_count() < 1 for p in pubs):
        rclpy.spin_once(node, timeout_sec=0.05)
    print("matched", flush=True)
    time.sleep(0.5)
    n = int(seconds * 1000)
    cost = np.empty(n)
    start = time.monotonic()
    for k in range(n):
        delay = start + k * 1e-3 - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        t0 = time.perf_counter_ns()
        for pub, msg in zip(pubs, msgs):
            msg.sequence = k
            pub.publish(msg)
        cost[k] = (time.perf_counter_ns() - t0) / 1e3
    np.save(sys.stdout.buffer, cost)
    node.destroy_node()
    rclpy.try_shutdown()


def reader(best_effort: bool) -> None:
    from ahis_common.ros import use_loopback_udp
    use_loopback_udp()
    import rclpy
    from rclpy.qos import ReliabilityPolicy

    from ahis_common.ros import qos_profile
    from ahis_common.topics import topic
    rclpy.init()
    node = rclpy.create_node("backlog_reader")
    for key in STREAMS:
        t = topic(key)
        q = qos_profile(t.qos)
        if best_effort:
            q.reliability = ReliabilityPolicy.BEST_EFFORT
        node.create_subscription(t.msg_class, t.ros_name, lambda _m: None, q, raw=True)
    try:
        rclpy.spin(node)
    except BaseException:  # noqa: BLE001 - SIGTERM from the driver ends it
        pass


def phase_stats(cost, lo: int, hi: int) -> dict[str, float]:
    import numpy as np
    seg = cost[lo:hi]
    return {"median_us": round(float(np.median(seg)), 1), "p99_us": round(float(np.percentile(seg, 99)), 1)}


def one_run(env: dict, depth: int, best_effort: bool, stop_s: float, lead_s: float, after_s: float) -> dict:
    import io

    import numpy as np
    me = [sys.executable, __file__]
    rd = subprocess.Popen(me + ["--role", "reader"] + (["--best-effort"] if best_effort else []), env=env)
    wr = subprocess.Popen(me + ["--role", "writer", "--seconds", str(lead_s + stop_s + after_s),
                                "--depth", str(depth)], env=env, stdout=subprocess.PIPE)
    try:
        assert wr.stdout.readline().strip() == b"matched", "the writer did not match the reader"
        time.sleep(0.5 + lead_s)
        rd.send_signal(signal.SIGSTOP)
        time.sleep(stop_s)
        rd.send_signal(signal.SIGCONT)
        cost = np.load(io.BytesIO(wr.stdout.read()))
    finally:
        for p in (wr, rd):
            if p.poll() is None:
                p.send_signal(signal.SIGCONT)
                p.terminate()
                p.wait(10)
    a, b = int(lead_s * 1000), int((lead_s + stop_s) * 1000)
    return {"depth": depth, "reader": "best_effort" if best_effort else "reliable",
            "before": phase_stats(cost, 0, a), "stopped": phase_stats(cost, a, b),
            "after": phase_stats(cost, b, cost.size)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--role", choices=("driver", "writer", "reader"), default="driver", help=argparse.SUPPRESS)
    ap.add_argument("--seconds", type=float, default=0.0, help=argparse.SUPPRESS)
    ap.add_argument("--depth", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--best-effort", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--stop", type=float, default=4.0, help="seconds the reader is stopped [4]")
    ap.add_argument("--depths", default="5000,1000", help="writer history depths to compare [5000,1000]")
    ap.add_argument("--repeats", type=int, default=2, help="alternating rounds [2]")
    args = ap.parse_args(argv)
    if args.role == "writer":
        writer(args.seconds, args.depth)
        return 0
    if args.role == "reader":
        reader(args.best_effort)
        return 0

    from harness import isolated_env
    env, lease = isolated_env()
    runs = []
    try:
        for _ in range(args.repeats):
            for depth in (int(d) for d in args.depths.split(",")):
                for best_effort in (False, True):
                    r = one_run(env, depth, best_effort, args.stop, lead_s=2.0, after_s=4.0)
                    print(json.dumps(r), flush=True)
                    runs.append(r)
    finally:
        lease.release()
    print("medians over the runs (publish time of one tick's four writes [µs], median / p99):")
    for key in sorted({(r["depth"], r["reader"]) for r in runs}, key=lambda k: (-k[0], k[1])):
        sel = [r for r in runs if (r["depth"], r["reader"]) == key]
        cells = "  ".join(f"{ph} {statistics.median(r[ph]['median_us'] for r in sel):.0f} / "
                          f"{statistics.median(r[ph]['p99_us'] for r in sel):.0f}"
                          for ph in ("before", "stopped", "after"))
        print(f"  depth {key[0]:5d}, {key[1]:11s} reader: {cells}")
    print(f"load average {os.getloadavg()}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
