"""Does an outside reader that joins while the rig is armed disturb the loop?

    bin/env.sh python benchmarks/reader_join.py [--tries 5] [--hold 6] [--profile FILE]

The composed real-time loop runs with LQG moderate armed and no disturbance, beside the safety
monitor. Each try starts a new process that subscribes to every 1 kHz stream with the topics'
own QoS (what `ahis monitor`, the live view or a stock ``ros2 topic echo`` does), keeps it for
``--hold`` seconds, and stops it. For each try the script reports the compensator's missed
readings (ControllerStatus.missed_samples) from just before the join until the reader has gone,
and any safety trip; after a trip it resets the monitor and arms again for the next try.

A reader joining must cost the loop nothing: the goal is 0 missed readings and no trip in every
try. ``ROS_STATIC_PEERS=127.0.0.1`` in the environment gives the container and the safety monitor
rmw_fastrtps's own LOCALHOST transports (shared memory + UDPv4) instead of their loopback-UDP
profile (``ahis_common.ros.use_loopback_udp``), for a side-by-side run.

Measured 2026-12-24 (slowed shared machine, nothing else running), runs of ``--tries 8 --hold 3``
unless said:

- as shipped before: both the container and the safety monitor on shared memory (``--tries 6
  --hold 6``, 3 runs): 7 of 18 joins disturbed, 4 trips, up to 238 missed readings (a ~333 ms
  stall of the tick thread less the plant's 100-tick catch-up);
- container on loopback UDP, its DDS threads at normal priority: 9 trips in 24 joins, the
  container 87 ticks late by over 30 ms; with its DDS threads real-time: 7 trips, 23 late ticks.
  These trips were the monitor's: ~340 ms silences of its streams with no reading missed;
- and the monitor on loopback UDP as well: 0 of 24 joins disturbed, 0 trips (with the monitor on
  shared memory in alternate runs: 2 trips in 24);
- the profile's send buffer back at the default (at 4 MB it stalled each writer ~20 ms per
  join), ``--tries 10``, three runs one after another: 0 of 10 disturbed, 0 trips; with
  ``ROS_STATIC_PEERS=127.0.0.1`` (both on shared memory): 3 trips, 0 missed readings; again
  the profile: 0 of 10, 0 trips;
- final code (the container's writes asynchronous, ``ahis_common.ros.use_asynchronous_writes``),
  4 runs of ``--tries 10``: 1 join of 40 cost 100 readings, 0 trips.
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

from harness import Launcher, arm_compensator, isolated_env  # noqa: E402

LOOP = ("plant", "lvdt_sensor", "pressure_sensor", "roll_actuator", "compensator", "safety_monitor")
READER = REPO / "tests" / "helpers" / "stream_reader.py"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tries", type=int, default=5, help="joins, one after the other [5]")
    ap.add_argument("--hold", type=float, default=6.0, help="seconds each reader stays [6]")
    ap.add_argument("--profile", type=Path, default=None, help="Fast DDS profile for every process")
    args = ap.parse_args(argv)

    env, lease = isolated_env(args.profile)
    import rclpy
    from ahis_common.ros import call_service, subscription
    from ahis_common.topics import service

    rclpy.init()
    node = rclpy.create_node("bench_reader_join")
    status: list = [None]
    trips: list[str] = []
    was_tripped = [False]

    def on_status(msg) -> None:
        status[0] = msg

    def on_safety(msg) -> None:
        if msg.tripped and not was_tripped[0]:
            trips.append(msg.trip_reason)
        was_tripped[0] = msg.tripped

    subscription(node, "controller_status", on_status)
    subscription(node, "safety_status", on_safety)
    launcher = Launcher(Path(tempfile.mkdtemp(prefix="ahis_bench_")), env, probe=lambda: node)

    def spin(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.01)

    def arm() -> None:
        r = call_service(node, "set_mode", service("set_mode")[1].Request(mode="lqg", preset="moderate"), timeout_s=60)
        assert r.success, f"set_mode: {r.message}"
        r = arm_compensator(node)
        assert r.success, f"arm: {r.message}"

    results = []
    try:
        launcher.graph(LOOP, "composed", overrides={"plant": {"clock_mode": "realtime"}})
        launcher.wait_ready(list(LOOP))
        spin(2.0)
        arm()
        for i in range(args.tries):
            spin(3.0)                      # settled, armed, no reader
            before, n_trips = status[0], len(trips)
            reader = launcher.start(f"reader_{i + 1}", [sys.executable, str(READER)], nodes=["stream_reader"])
            spin(args.hold)
            reader.stop()                  # the leave is part of the try: SIGINT, as an operator's Ctrl-C
            spin(2.0)
            after = status[0]
            tripped = trips[n_trips:]
            results.append((int(after.missed_samples - before.missed_samples), after.armed, tripped))
            print(f"  join {i + 1}: missed +{results[-1][0]}, armed {after.armed}"
                  + (f", trip: {tripped[0]}" if tripped else ""), flush=True)
            if tripped or not after.armed:
                r = call_service(node, "safety_reset", service("safety_reset")[1].Request(), timeout_s=60)
                assert r.success, f"safety_reset: {r.message}"
                spin(1.0)
                arm()
    finally:
        launcher.stop_all()
        node.destroy_node()
        rclpy.try_shutdown()
        lease.release()
    disturbed = sum(1 for missed, armed, tripped in results if missed or tripped or not armed)
    print(f"reader joins while armed (composed real-time loop, LQG moderate, no disturbance), "
          f"{args.tries} tries of {args.hold:g} s; profile {env['FASTDDS_DEFAULT_PROFILES_FILE']}; "
          f"load average {os.getloadavg()[0]:.1f}")
    print(f"  disturbed: {disturbed} of {len(results)} (goal 0); missed per join "
          f"{[m for m, _a, _t in results]}; trips {sum(1 for _m, _a, t in results if t)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
