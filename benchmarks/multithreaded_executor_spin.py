#!/usr/bin/env python3
"""rclpy's MultiThreadedExecutor vs ahis_common.ros.PooledExecutor on an idle node: CPU and dispatches.

    bin/env.sh python benchmarks/multithreaded_executor_spin.py [--seconds 8] [--repeats 3] [--hogs 0]

One process publishes a std_msgs/String at 20 Hz. Another holds one node with a 10 Hz timer
and a subscription to that topic, in one reentrant callback group (as the sweep manager's), and
spins it on each executor in turn, alternating, ``--repeats`` times. Each run prints the spinning
process's CPU as a share of one core, the callbacks it ran per second (30 expected), and how
often the executor handed out a callback's task per second (``dispatches``: PooledExecutor
hands a task out about twice, the second time met by a wait for the pool thread to start it).
``--hogs N`` runs N busy-loop processes beside it, as a loaded machine. On a leased isolated
domain (ahis_bringup.domain), so that nothing else on the machine is seen.

Goal: the node costs a few % of a core and runs every callback; no test asserts it.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import threading
import time

import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import String

from ahis_bringup.domain import lease_domain
from ahis_common.ros import PooledExecutor

TOPIC = "executor_spin_probe"
EXECUTORS = {"MultiThreadedExecutor": MultiThreadedExecutor, "PooledExecutor": PooledExecutor}


def publisher_main() -> int:
    rclpy.init()
    node = Node("executor_spin_publisher")
    pub = node.create_publisher(String, TOPIC, 10)
    node.create_timer(0.05, lambda: pub.publish(String(data="probe")))
    try:
        rclpy.spin(node)
    except BaseException:   # noqa: BLE001 - ended by its parent
        pass
    return 0


def measure(kind: str, seconds: float) -> dict:
    """One run in this (fresh) process: spin the probe node on ``kind`` for ``seconds`` after 2 s."""
    rclpy.init()
    node = Node("executor_spin_probe")
    group = ReentrantCallbackGroup()
    calls = [0]

    def callback(*_args) -> None:
        calls[0] += 1
    node.create_subscription(String, TOPIC, callback, 10, callback_group=group)
    node.create_timer(0.1, callback, callback_group=group)
    executor = EXECUTORS[kind](num_threads=6)
    executor.add_node(node)
    dispatches = [0]
    handed_out = executor.wait_for_ready_callbacks

    def counted(*args, **kwargs):
        got = handed_out(*args, **kwargs)
        dispatches[0] += 1
        return got
    executor.wait_for_ready_callbacks = counted
    threading.Thread(target=executor.spin, daemon=True).start()
    time.sleep(2.0)   # discovery, the first messages
    c0, d0, r0 = calls[0], dispatches[0], resource.getrusage(resource.RUSAGE_SELF)
    time.sleep(seconds)
    r1 = resource.getrusage(resource.RUSAGE_SELF)
    cpu = (r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime) / seconds
    return {"executor": kind, "cpu_percent": 100 * cpu, "callbacks_per_s": (calls[0] - c0) / seconds,
            "dispatches_per_s": (dispatches[0] - d0) / seconds}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--hogs", type=int, default=0, help="busy-loop processes beside it")
    ap.add_argument("--role", choices=("publisher", "probe"), help=argparse.SUPPRESS)
    ap.add_argument("--executor", choices=tuple(EXECUTORS), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.role == "publisher":
        return publisher_main()
    if args.role == "probe":
        result = measure(args.executor, args.seconds)
        print(json.dumps(result), flush=True)
        os._exit(0)   # the executor's pool threads would hold the exit up

    lease = lease_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(lease.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    me = [sys.executable, os.path.abspath(__file__)]
    helpers = [subprocess.Popen(me + ["--role", "publisher"], env=env)]
    helpers += [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.hogs)]
    results: dict[str, list[dict]] = {k: [] for k in EXECUTORS}
    try:
        for _ in range(args.repeats):
            for kind in EXECUTORS:
                out = subprocess.run(me + ["--role", "probe", "--executor", kind, "--seconds", str(args.seconds)],
                                     env=env, capture_output=True, text=True, timeout=args.seconds + 60)
                result = json.loads(out.stdout.strip().splitlines()[-1])
                results[kind].append(result)
                print(f"{kind:22s} CPU {result['cpu_percent']:5.1f} % of a core, "
                      f"callbacks {result['callbacks_per_s']:5.1f}/s, dispatches {result['dispatches_per_s']:7.1f}/s",
                      flush=True)
    finally:
        for p in helpers:
            p.terminate()
            p.wait(timeout=10)
        lease.release()
    print(f"medians over {args.repeats} runs of {args.seconds:g} s ({args.hogs} hogs, load average "
          f"{os.getloadavg()[0]:.2f}):")
    for kind, runs in results.items():
        print(f"  {kind:22s} CPU {statistics.median(r['cpu_percent'] for r in runs):5.1f} % "
              f"[{min(r['cpu_percent'] for r in runs):.1f}, {max(r['cpu_percent'] for r in runs):.1f}], "
              f"callbacks {statistics.median(r['callbacks_per_s'] for r in runs):.1f}/s of 30, "
              f"dispatches {statistics.median(r['dispatches_per_s'] for r in runs):.0f}/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
