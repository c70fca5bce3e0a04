"""Time from a limit crossing to the stop reaching the plant (goal: ≤ 2 ms lockstep, ≤ 10 ms real time).

Mode ``standin`` (default; no plant needed): this process plays the rig — it
publishes LvdtReading, PressureReading and MotorSpeedCommand at 1 kHz below the
limits, then one command past the trip level, and times (wall clock) until it
receives the tripped /safety/status, i.e. what the plant's subscription would
see: crossing -> monitor -> status -> plant. Repeated ``--trials`` times (reset
in between). Printed: median, p90 and max in ms, and the same in 1 kHz ticks.

Mode ``plant`` (needs the plant node, branch plant): the real plant in real-time
mode plus the sensors and the monitor; this process is the compensator,
answering each AdcFrame, then commands past the trip level at a known tick and
times until PlantTruth.safety_stop (wall clock, and ticks of emulated time).

Run:  bash -c '. bin/env.sh && AHIS_DOMAIN_ID=15 python benchmarks/safety_trip_latency.py --trials 20'
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import rclpy

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from ahis_bringup.graph import graph  # noqa: E402
from ahis_bringup.graphcheck import wait_for_nodes, wait_for_subscribers  # noqa: E402
from ahis_common import limits as L  # noqa: E402
from ahis_common.ros import call_service, publisher, subscription  # noqa: E402
from ahis_common.topics import service, topic  # noqa: E402

FLOW_MOTOR = L.motor_speed_from_actuator_speed(L.LIMIT_BY_NAME["volumetric_flow"].limit / L.ACTUATOR_AREA_M2)


def percentile(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))]


def standin(node, trials: int) -> list[float]:
    pubs = {k: publisher(node, k) for k in ("motor_command", "pressure", "lvdt")}
    tripped_at: list[float] = []
    state = {"tripped": None}

    def on_status(msg):
        if msg.tripped and state["tripped"] is None:
            state["tripped"] = time.perf_counter()
        if not msg.tripped:
            state["tripped"] = None
    subscription(node, "safety_status", on_status)
    assert wait_for_subscribers(node, topic("motor_command").name, timeout_s=30), "safety_monitor not subscribed"
    seq = 0
    lat = []
    for _trial in range(trials):
        t_next = time.perf_counter()
        for k in range(300):   # 0.3 s of normal ticks
            seq += 1
            u = 0.5 * FLOW_MOTOR if k < 299 else 0.95 * FLOW_MOTOR
            pubs["lvdt"].publish(topic("lvdt").msg_class(sequence=seq, valid=True))
            pubs["pressure"].publish(topic("pressure").msg_class(sequence=seq, valid=True))
            t_cross = time.perf_counter()
            pubs["motor_command"].publish(topic("motor_command").msg_class(sequence=seq, motor_speed_rad_s=u))
            t_next += 1e-3
            while time.perf_counter() < t_next:
                rclpy.spin_once(node, timeout_sec=0)
        deadline = time.perf_counter() + 2.0
        while state["tripped"] is None and time.perf_counter() < deadline:
            rclpy.spin_once(node, timeout_sec=0.0005)
        if state["tripped"] is not None:
            lat.append(state["tripped"] - t_cross)
        for _ in range(20):
            seq += 1
            pubs["lvdt"].publish(topic("lvdt").msg_class(sequence=seq, valid=True))
            pubs["pressure"].publish(topic("pressure").msg_class(sequence=seq, valid=True))
            pubs["motor_command"].publish(topic("motor_command").msg_class(sequence=seq))
            rclpy.spin_once(node, timeout_sec=0.001)
        ans = call_service(node, "safety_reset", service("safety_reset")[1].Request(), timeout_s=10)
        if not ans.success:
            print("reset refused:", ans.message, file=sys.stderr)
        t_end = time.perf_counter() + 0.1
        while time.perf_counter() < t_end:
            rclpy.spin_once(node, timeout_sec=0.005)
    return lat


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--mode", choices=("standin", "plant"), default="standin")
    args = ap.parse_args()
    from harness import Launcher
    import tempfile
    launcher = Launcher(Path(tempfile.mkdtemp(prefix="ahis_bench_")), dict(__import__("os").environ))
    rclpy.init(args=[])
    node = rclpy.create_node("bench_trip_latency")
    try:
        if args.mode == "plant":
            print("plant mode: needs the plant node (branch plant) — not implemented against a plant yet", file=sys.stderr)
            return 2
        spec = next(s for s in graph("emulated") if s.name == "safety_monitor")
        launcher.start(spec.name, spec.argv())
        missing = wait_for_nodes(node, ["safety_monitor"], timeout_s=60)
        if missing:
            print(launcher.logs(), file=sys.stderr)
            return 1
        lat = standin(node, args.trials)
        if not lat:
            print("no trip observed", file=sys.stderr)
            return 1
        ms = [x * 1e3 for x in lat]
        print(f"limit crossing -> tripped SafetyStatus at a subscriber (standin, real time), {len(ms)} trials")
        print(f"  median {statistics.median(ms):.2f} ms   p90 {percentile(ms, 0.9):.2f} ms   max {max(ms):.2f} ms"
              f"   (goal <= 10 ms real time; <= 2 ms = 2 ticks lockstep)")
        print(f"  in 1 kHz ticks: median {statistics.median(ms):.1f}  p90 {percentile(ms, 0.9):.1f}  max {max(ms):.1f}")
        return 0
    finally:
        launcher.stop_all()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    raise SystemExit(main())
