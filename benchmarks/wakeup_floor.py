#!/usr/bin/env python3
"""What this machine gives a sleeping 1 kHz thread, no ROS: the floor under the loop's period error.

    bin/env.sh python benchmarks/wakeup_floor.py [--seconds 10] [--repeats 3]
        [--priority 50] [--switch 5e-3 --switch 2e-4 --switch 5e-5 ...]

A thread sleeps to absolute 1 ms deadlines, as the plant's tick thread does with
``realtime_spin_s`` 0 (``time.sleep`` to the deadline, no spin), at SCHED_FIFO ``--priority``
when this process may set it (0: normal scheduling), and records each wake-up's lateness and
period error (|start − previous start − 1 ms|, the plant's ``period_error_us``). Variants, in
alternation so that the machine's background load spreads over all of them:

- ``alone``: nothing else in the process: the kernel's and the hypervisor's wake-up latency;
- ``gil S`` (each ``--switch``): a second Python thread at normal scheduling runs Python code
  without pause, with ``sys.setswitchinterval(S)``: a woken tick thread waits for the GIL until the
  holder drops it, at most S later. In the rig-loop container the executor thread holds the GIL
  only while a callback runs, so this is the worst case of that wait, not its usual cost.

Prints per variant the median over the repeats of p50 / p99 / max [µs], with the repeats' range
for the p99. Goal of the loop it bounds: period error p99 ≤ 100 µs (issue 14).
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import threading
import time

import numpy as np

PERIOD_NS = 1_000_000


def tick_thread(seconds: float, priority: int, out: dict) -> None:
    if priority:
        try:
            os.sched_setscheduler(threading.get_native_id(), os.SCHED_FIFO, os.sched_param(priority))
        except PermissionError:
            out["warning"] = "SCHED_FIFO refused (needs CAP_SYS_NICE): normal scheduling"
    n = int(seconds * 1000)
    starts = np.zeros(n, dtype=np.int64)
    mono, sleep = time.monotonic_ns, time.sleep
    first = deadline = mono() + PERIOD_NS
    for i in range(n):
        remaining = deadline - mono()
        if remaining > 0:
            sleep(remaining * 1e-9)
        starts[i] = mono()
        deadline += PERIOD_NS
    out["starts"] = starts
    out["deadlines"] = first + PERIOD_NS * np.arange(n)


def gil_holder(stop: threading.Event) -> None:
    x = 0
    while not stop.is_set():
        for _ in range(1000):
            x += 1


def run(seconds: float, priority: int, switch: float | None) -> dict:
    saved = sys.getswitchinterval()
    stop = threading.Event()
    holder = None
    if switch is not None:
        sys.setswitchinterval(switch)
        holder = threading.Thread(target=gil_holder, args=(stop,), daemon=True)
        holder.start()
    out: dict = {}
    try:
        t = threading.Thread(target=tick_thread, args=(seconds, priority, out))
        t.start()
        t.join()
    finally:
        stop.set()
        if holder is not None:
            holder.join()
        sys.setswitchinterval(saved)
    starts = out["starts"]
    err = np.abs(np.diff(starts) - PERIOD_NS) / 1e3
    late = (starts - out["deadlines"]) / 1e3
    return {"period_error_us": [float(np.percentile(err, q)) for q in (50, 99)] + [float(err.max())],
            "lateness_us": [float(np.percentile(late, q)) for q in (50, 99)] + [float(late.max())],
            "warning": out.get("warning")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="per run [s]")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--priority", type=int, default=50, help="the tick thread's SCHED_FIFO priority; 0 = normal")
    ap.add_argument("--switch", type=float, action="append",
                    help="a GIL switch interval [s] for a 'gil' variant (repeatable; default 5e-3, 2e-4, 5e-5)")
    args = ap.parse_args()
    if args.seconds <= 0 or args.repeats < 1 or not 0 <= args.priority <= 99:
        ap.error("--seconds must be > 0, --repeats ≥ 1, --priority in 0..99")
    switches = args.switch or [5e-3, 2e-4, 5e-5]
    if any(s <= 0 for s in switches):
        ap.error("--switch must be > 0")
    variants = [("alone", None)] + [(f"gil {s:g} s", s) for s in switches]
    load = os.getloadavg()[0]
    print(f"{args.repeats} × {args.seconds:g} s per variant, tick thread priority {args.priority}, "
          f"load average {load:.2f} at start", flush=True)
    results: dict[str, list[dict]] = {name: [] for name, _ in variants}
    for r in range(args.repeats):
        for name, switch in variants:
            res = run(args.seconds, args.priority, switch)
            if res["warning"] and r == 0 and name == "alone":
                print(f"warning: {res['warning']}", flush=True)
            results[name].append(res)
            pe = res["period_error_us"]
            print(f"  run {r + 1} {name:>14}: period error p50 {pe[0]:7.1f} p99 {pe[1]:8.1f} max {pe[2]:9.0f} µs",
                  flush=True)
    print(f"median of {args.repeats} runs [µs] (p99 range in brackets); goal of the loop: period error p99 ≤ 100 µs")
    for name, _ in variants:
        runs = results[name]
        for key in ("period_error_us", "lateness_us"):
            med = [statistics.median(r[key][i] for r in runs) for i in range(3)]
            p99s = [r[key][1] for r in runs]
            print(f"  {name:>14} {key[:-3].replace('_', ' '):>12}: p50 {med[0]:7.1f}  p99 {med[1]:8.1f} "
                  f"[{min(p99s):.1f}, {max(p99s):.1f}]  max {med[2]:9.0f}")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
