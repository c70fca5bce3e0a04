"""Where the graph's CPU goes, per process and thread, while it runs (reads /proc only).

    bin/env.sh python benchmarks/graph_cpu.py [--seconds 15] [--every 0.2] [--threads] [--jsonl FILE]

Run it beside a running graph (``bin/ahis up``, ``ahis bench loop``, the tests): it finds this
workspace's processes (command line under ros2_ws/ or an ``ahis`` command), and prints for each
the CPU it used over ``--seconds`` as a share of one core. ``--threads`` adds every thread
above 0.5 %, with its scheduling (SCHED_FIFO priority or normal) and how long it waited,
runnable, for a CPU (the run-queue wait from /proc/<pid>/task/<tid>/schedstat): a
normal-priority reader that waits as long as it runs is starved by the real-time threads.
``--jsonl`` also writes one line per ``--every`` interval with each busy thread's run and wait
[ms], to see how a collapse of the loop starts (the interval grows when this sampler itself is
starved; each line carries its own time).

Seen with it (2026-12-24, slowed machine, ``bin/ahis up``, composed, idle): rig_loop 68–87 %,
safety monitor 43–49 %, recorder 15–17 %, sweep manager 23 % (14 % once it took /rig/adc by its
own thread). In ``ahis bench loop`` runs that lost samples the tick thread went from 40–50 % to
85–100 % of a core, and the normal-priority readers waited several times their run time.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

HZ = os.sysconf("SC_CLK_TCK")


def _ours(cmdline: list[bytes]) -> str | None:
    """A short name for one of this workspace's processes, or None."""
    joined = b" ".join(cmdline)
    if b"ros2_ws" not in joined and b"ahis" not in joined:
        return None
    if b"rig_loop" in joined:
        return "rig_loop"
    if len(cmdline) > 2 and cmdline[1] == b"-m":
        return cmdline[2].decode(errors="replace")
    return os.path.basename(cmdline[1].decode(errors="replace")) if len(cmdline) > 1 else "?"


def processes() -> dict[int, str]:
    found = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit() and int(entry) != os.getpid():
            try:
                with open(f"/proc/{entry}/cmdline", "rb") as fh:
                    name = _ours(fh.read().split(b"\0"))
            except OSError:
                continue
            if name:
                found[int(entry)] = name
    return found


def process_ticks(pid: int) -> int | None:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return int(fields[11]) + int(fields[12])   # utime + stime


def threads(pid: int) -> dict[int, tuple[str, str, int, int]]:
    """tid -> (name, scheduling, run ns, run-queue wait ns)."""
    out = {}
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return out
    for tid in tids:
        base = f"/proc/{pid}/task/{tid}"
        try:
            with open(f"{base}/schedstat") as fh:
                run, wait, _ = (int(v) for v in fh.read().split())
            with open(f"{base}/comm") as fh:
                comm = fh.read().strip()
            with open(f"{base}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except (OSError, ValueError):
            continue
        policy, rt_priority = int(fields[38]), int(fields[37])
        sched = f"FIFO {rt_priority}" if policy == 1 else ("RR " + str(rt_priority) if policy == 2 else "normal")
        out[int(tid)] = (comm, sched, run, wait)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=15.0, help="how long to measure [15]")
    ap.add_argument("--every", type=float, default=0.2, help="sampling interval for --jsonl [0.2 s]")
    ap.add_argument("--threads", action="store_true", help="also each thread above 0.5 %% of a core")
    ap.add_argument("--jsonl", default=None, help="write per-interval thread samples here")
    args = ap.parse_args(argv)

    procs = processes()
    if not procs:
        print("no process of this workspace is running (start a graph first)", file=sys.stderr)
        return 1
    start_ticks = {pid: process_ticks(pid) for pid in procs}
    start_threads = {pid: threads(pid) for pid in procs}
    t0 = time.monotonic()
    last = {pid: dict(start_threads[pid]) for pid in procs}
    out = open(args.jsonl, "w") if args.jsonl else None
    try:
        while time.monotonic() - t0 < args.seconds:
            time.sleep(min(args.every, max(0.0, args.seconds - (time.monotonic() - t0))))
            if out is None:
                continue
            rows = []
            for pid, name in procs.items():
                now = threads(pid)
                for tid, (comm, sched, run, wait) in now.items():
                    before = last[pid].get(tid)
                    if before is not None and (run - before[2] > 2e6 or wait - before[3] > 2e6):
                        rows.append({"process": name, "tid": tid, "thread": comm, "sched": sched,
                                     "run_ms": round((run - before[2]) / 1e6, 1),
                                     "wait_ms": round((wait - before[3]) / 1e6, 1)})
                last[pid] = now
            out.write(json.dumps({"t_s": round(time.monotonic() - t0, 3), "threads": rows}) + "\n")
    finally:
        if out is not None:
            out.close()
    elapsed = time.monotonic() - t0
    total = 0.0
    print(f"CPU over {elapsed:.1f} s, % of one core ({os.cpu_count()} cores; load average "
          f"{', '.join(f'{v:.2f}' for v in os.getloadavg())}):")
    for pid, name in sorted(procs.items(), key=lambda kv: kv[1]):
        end = process_ticks(pid)
        if end is None or start_ticks[pid] is None:
            print(f"  {name:24s} (exited)")
            continue
        share = (end - start_ticks[pid]) / HZ / elapsed * 100
        total += share
        print(f"  {name:24s} {share:6.1f} %")
        if args.threads:
            for tid, (comm, sched, run, wait) in sorted(threads(pid).items()):
                before = start_threads[pid].get(tid)
                if before is None:
                    continue
                run_share = (run - before[2]) / 1e9 / elapsed * 100
                if run_share > 0.5:
                    wait_share = (wait - before[3]) / 1e9 / elapsed * 100
                    print(f"      {comm:18s} {sched:8s} run {run_share:5.1f} %  waited for a CPU {wait_share:5.1f} %")
    print(f"  {'total':24s} {total:6.1f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
