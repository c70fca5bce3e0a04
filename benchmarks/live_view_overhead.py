#!/usr/bin/env python3
"""Live view cost: its CPU share at the default decimation, and the loop's tick period error with and without it.

The realtime plant (1 kHz on the steady clock) runs with the loop's other nodes
(LVDT and pressure sensors, roll actuator, compensator) for ``--seconds`` per
run, ``--repeats`` times without and with the live view, alternating (the
machine is shared: alternation spreads the background load over both). In the
"with" runs the live_view node serves a Foxglove-protocol client subscribed to
the scope page's channels at the default 100 Hz display rate (the page's own
load, without a browser's CPU on the same two cores). Printed per run: the
plant's tick period error p50/p99 (its timing report) and the live view's CPU
share (utime + stime from /proc over the plant's run, % of one core), then the
medians side by side, and the load average. Goal: live view ≤ 5 % of a core,
loop figure unchanged within the run-to-run spread.

Run:  bash -c '. bin/env.sh && python benchmarks/live_view_overhead.py --seconds 20 --repeats 3'
"""
from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
LOOP_NODES = ("lvdt_sensor", "pressure_sensor", "roll_actuator", "compensator")


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process [s] (/proc/<pid>/stat fields 14, 15)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


async def _client(url: str, topics: list[str], seconds: float, stop: dict) -> dict[str, int]:
    from websockets.asyncio.client import connect
    counts = {t: 0 for t in topics}
    async with connect(url, subprotocols=["foxglove.sdk.v1"], compression=None, max_size=None) as ws:
        subs: dict[int, str] = {}
        end = time.monotonic() + seconds
        while time.monotonic() < end and not stop["now"]:
            try:
                frame = await asyncio.wait_for(ws.recv(), 0.5)
            except asyncio.TimeoutError:
                continue
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg["op"] == "advertise":
                    want = [c for c in msg["channels"] if c["topic"] in topics]
                    for c in want:
                        subs[len(subs) + 1] = c["topic"]
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": i, "channelId": c["id"]} for i, c in zip(range(len(subs) - len(want) + 1, len(subs) + 1), want)]}))
            elif frame[0] == 1:
                counts[subs[int.from_bytes(frame[1:5], "little")]] += 1
    return counts


def client_main(url: str, seconds: float) -> None:
    from ahis_live.core.page import scope_config
    topics = list(scope_config(0.9, 100.0)["channels"].values())   # what the scope page subscribes to
    stop = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stop.__setitem__("now", True))
    print(json.dumps(asyncio.run(_client(url, topics, seconds, stop))), flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="plant run per condition [20]")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--client", metavar="URL", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.client:
        client_main(args.client, args.seconds)
        return 0

    from ahis_bringup.domain import lease_domain
    from ahis_bringup.graph import LIVE_VIEW, graph
    from ahis_bringup.procs import start_process, stop_all
    lease = lease_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(lease.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    specs = {s.name: s for s in graph("emulated")}
    log_dir = Path(tempfile.mkdtemp(prefix="ahis_bench_live_"))
    loop = [start_process(n, specs[n].argv(), log_dir, env=env) for n in LOOP_NODES]
    results: dict[str, list[dict]] = {"without live view": [], "with live view": []}
    load = []
    try:
        time.sleep(5.0)   # loop nodes' start-up (not timed)
        for rep in range(args.repeats):
            for label in results:
                extra = []
                live = None
                if label == "with live view":
                    url_file = log_dir / f"urls{rep}.json"
                    live = start_process(f"live_view{rep}", LIVE_VIEW.argv({"port": 0, "url_file": str(url_file)}),
                                         log_dir, env=env)
                    extra.append(live)
                    deadline = time.monotonic() + 60
                    while not url_file.exists():
                        if time.monotonic() > deadline or not live.alive():
                            raise RuntimeError(f"live view did not start:\n{live.output()}")
                        time.sleep(0.1)
                    url = json.loads(url_file.read_text())["websocket"]
                    extra.append(start_process(f"client{rep}", [sys.executable, __file__, "--client", url,
                                                                "--seconds", str(args.seconds + 30)], log_dir, env=env))
                    time.sleep(3.0)   # subscribed, ROS subscriptions matched
                report = log_dir / f"timing_{rep}_{len(extra)}.json"
                plant = start_process(f"plant{rep}{len(extra)}", specs["plant"].argv(
                    {"clock_mode": "realtime", "duration_s": args.seconds, "timing_report_file": str(report)}),
                    log_dir, env=env)
                time.sleep(2.0)       # plant start-up; the CPU window below is inside its run
                cpu0, t0 = (cpu_seconds(live.pid), time.monotonic()) if live else (0.0, 0.0)
                time.sleep(max(1.0, args.seconds - 4.0))
                share = (cpu_seconds(live.pid) - cpu0) / (time.monotonic() - t0) * 100 if live else None
                plant.popen.wait(timeout=args.seconds + 120)
                rep_json = json.loads(report.read_text())
                results[label].append({"p50": rep_json["period_error_us"]["p50"], "p99": rep_json["period_error_us"]["p99"],
                                       "missed": rep_json["missed_ticks"], "ticks": rep_json["ticks"], "cpu": share})
                load.append(os.getloadavg()[0])
                for proc in reversed(extra):      # the client first, so it reports before the server goes
                    stop_all([proc])
                if len(extra) > 1:
                    print(f"  (client received: {extra[1].output().strip().splitlines()[-1] if extra[1].output().strip() else '?'})")
    finally:
        stop_all(loop)
        lease.release()
    print(f"realtime plant + {', '.join(LOOP_NODES)}; {args.seconds:g} s per run, {args.repeats} runs each, "
          f"alternating; load average during the runs {min(load):.1f}-{max(load):.1f} (1 min), 2 cores")
    for label, runs in results.items():
        for r in runs:
            cpu = f"   live view CPU {r['cpu']:.1f} % of a core" if r["cpu"] is not None else ""
            print(f"  {label:18} tick period error p50 {r['p50']:8.1f} us  p99 {r['p99']:9.1f} us  "
                  f"ticks {r['ticks']:6d} missed {r['missed']:6d}{cpu}")
    med = {k: statistics.median(r["p99"] for r in v) for k, v in results.items()}
    rng = {k: (min(r["p99"] for r in v), max(r["p99"] for r in v)) for k, v in results.items()}
    cpus = [r["cpu"] for r in results["with live view"]]
    print("  median p99: " + "   ".join(f"{k} {med[k]:.1f} us (range {rng[k][0]:.1f}-{rng[k][1]:.1f})" for k in med))
    print(f"  live view CPU: median {statistics.median(cpus):.1f} % of a core (range {min(cpus):.1f}-{max(cpus):.1f}); goal <= 5 %")
    print("  (under load the plant misses ticks, so the streams the live view receives run below 1 kHz:"
          " its share at the rig's full rate is higher than shown; measure on a quiet machine)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
