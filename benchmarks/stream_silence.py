"""Silences in the 1 kHz streams as an observer in another process sees them (the safety monitor's
view), and whose they are: the publisher's, the delivery's, or the observer's own.

    bin/env.sh python benchmarks/stream_silence.py [--seconds 30] [--profile FILE] [--gap-ms 50]

The composed real-time loop runs with LQG moderate armed and a resonant roll-moment sine, plus
the safety monitor. This process subscribes to /rig/motor_speed_command, /sensors/pressure and
/sensors/lvdt the way the monitor does (drained subscriptions, one executor thread) and keeps a
100 Hz timer, the monitor's watchdog rate. For every arrival gap longer than ``--gap-ms`` it says
what the gap was:

- ``publisher``: the DDS source timestamps have the same gap: nothing was written (the loop
  stalled; header stamps cannot tell, a late tick publishes its backlog with the sample times);
- ``observer``: this process's own timer was late by as much: it was not scheduled, so it did not look;
- ``delivery``: written on time, but this process's DDS received them late: held in transport,
  or a RELIABLE stream holding every later sample behind one lost on a full queue until the
  writer's next heartbeat repairs it (Fast DDS default: every 3 s); or DDS's own receive thread
  here was not scheduled;
- ``executor``: received on time, taken late although this process's timer ran.

``--profile`` runs every process with that Fast DDS profile instead of the tests'
(tests/fastdds_profile.xml), to compare side by side; run it with the CPU hog as well
(``python -c 'while True: pass' &``), where the safety monitor tripped in CI.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from harness import Launcher, isolated_env  # noqa: E402

LOOP = ("plant", "lvdt_sensor", "pressure_sensor", "roll_actuator", "compensator", "safety_monitor")
STREAMS = ("motor_command", "pressure", "lvdt")
KINDS = ("publisher", "delivery", "executor", "observer")
WATCH_PERIOD_S = 0.01


def classify(arrivals: list[tuple[float, int, int]], timer_gaps: list[tuple[float, float]],
             gap_s: float) -> list[tuple]:
    """(start, arrival gap, source-stamp gap, reception-stamp gap, own timer's longest wait, kind)
    for each arrival gap over ``gap_s``.

    ``arrivals``: (monotonic time in the callback, DDS source timestamp, DDS reception timestamp) [ns].
    """
    out = []
    for (t0, w0, r0), (t1, w1, r1) in zip(arrivals, arrivals[1:]):
        gap = t1 - t0
        if gap <= gap_s:
            continue
        written, received = (w1 - w0) * 1e-9, (r1 - r0) * 1e-9
        own = max((late for start, late in timer_gaps if start < t1 and start + late > t0), default=0.0)
        kind = ("publisher" if written > 0.5 * gap else "observer" if own > 0.5 * gap
                else "delivery" if received > 0.5 * gap else "executor")
        out.append((t0, gap, written, received, own, kind))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="armed time observed [30]")
    ap.add_argument("--profile", type=Path, default=None, help="Fast DDS profile for every process")
    ap.add_argument("--gap-ms", type=float, default=50.0, help="report arrival gaps longer than this [50]")
    ap.add_argument("--priority", type=int, default=0,
                    help="SCHED_FIFO priority of this observer process, e.g. the safety monitor's 40 [0: normal]")
    ap.add_argument("--monitor-priority", type=int, default=None,
                    help="the safety monitor's scheduling_priority [its config file's]")
    args = ap.parse_args(argv)

    env, lease = isolated_env(args.profile)
    import rclpy
    from ahis_common.ros import call_service, subscription
    from ahis_common.scheduling import fifo_process
    from ahis_common.topics import service

    rclpy.init()
    node = rclpy.create_node("bench_stream_silence")
    arrivals: dict[str, list[tuple[float, int, int]]] = {k: [] for k in STREAMS}
    timer_gaps: list[tuple[float, float]] = []
    last_tick = [None]
    trips: list[str] = []
    recording = [False]
    t_start = [0.0]

    def on(key):
        def cb(_msg, info) -> None:
            if recording[0]:
                arrivals[key].append((time.monotonic(), info["source_timestamp"], info["received_timestamp"]))
        return cb

    def on_timer() -> None:
        now = time.monotonic()
        if recording[0] and last_tick[0] is not None and now - last_tick[0] > 2 * WATCH_PERIOD_S:
            timer_gaps.append((last_tick[0], now - last_tick[0]))
        last_tick[0] = now

    def on_safety(msg) -> None:
        if msg.tripped and (not trips or trips[-1] != msg.trip_reason):
            trips.append(msg.trip_reason)

    for key in STREAMS:
        subscription(node, key, on(key), drain=1000)
    subscription(node, "safety_status", on_safety)
    node.create_timer(WATCH_PERIOD_S, on_timer)
    log_dir = Path(tempfile.mkdtemp(prefix="ahis_bench_"))
    launcher = Launcher(log_dir, env, probe=lambda: node)
    spin = lambda s: [rclpy.spin_once(node, timeout_sec=0.01) for _ in range(int(s / 0.01))]  # noqa: E731
    try:
        over = {"plant": {"clock_mode": "realtime"}}
        if args.monitor_priority is not None:
            over["safety_monitor"] = {"scheduling_priority": args.monitor_priority}
        launcher.graph(LOOP, "composed", overrides=over)
        launcher.wait_ready(list(LOOP))
        if args.priority:
            fifo_process(args.priority)   # after the graph started: its processes would inherit it
        spin(2.0)
        for name, req in (("set_mode", service("set_mode")[1].Request(mode="lqg", preset="moderate")),
                          ("arm", service("arm")[1].Request(data=True)),
                          ("set_disturbance", service("set_disturbance")[1].Request(
                              profile="sine", amplitude=30.0, frequency_hz=2.1, ramp_s=1.0))):
            r = call_service(node, name, req, timeout_s=60)
            assert r.success, f"{name}: {r.message}"
        recording[0] = True
        t_start[0] = time.monotonic()
        end = time.monotonic() + args.seconds
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.01)
        recording[0] = False
    finally:
        launcher.stop_all()
        node.destroy_node()
        rclpy.try_shutdown()
        lease.release()
    load = os.getloadavg()
    print(f"stream silences over {args.gap_ms:g} ms, composed real-time loop armed (LQG moderate, 2.1 Hz sine), "
          f"{args.seconds:g} s; profile {env['FASTDDS_DEFAULT_PROFILES_FILE']}; observer priority {args.priority}, "
          f"monitor priority {'default' if args.monitor_priority is None else args.monitor_priority}; "
          f"load average {load[0]:.1f}")
    print(f"  this process's 10 ms timer: {len(timer_gaps)} wake-ups over 20 ms late, longest "
          f"{1e3 * max((g for _s, g in timer_gaps), default=0.0):.0f} ms")
    for key in STREAMS:
        gaps = classify(arrivals[key], timer_gaps, args.gap_ms * 1e-3)
        kinds = {k: sum(g[5] == k for g in gaps) for k in KINDS}
        longest = max(gaps, key=lambda g: g[1], default=None)
        print(f"  {key:<14} {len(arrivals[key]):6d} messages, {len(gaps)} silences "
              f"({', '.join(f'{k} {n}' for k, n in kinds.items())})"
              + (f"; longest {1e3 * longest[1]:.0f} ms ({longest[5]})"
                 if longest else ""))
        for t0, gap, written, received, own, kind in gaps:
            if kind != "observer":
                print(f"      {kind} silence at +{t0 - t_start[0]:.2f} s: {1e3 * gap:.0f} ms (written "
                      f"{1e3 * written:.0f} ms apart, received {1e3 * received:.0f} ms apart, own timer "
                      f"waited {1e3 * own:.0f} ms)")
    print(f"  safety monitor trips: {trips if trips else 'none'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
