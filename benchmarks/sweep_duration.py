"""Sweep durations: stepped sine vs multisine over the same band, and lockstep wall time vs emulated time.

    bin/env.sh python benchmarks/sweep_duration.py                 # plan figures + a short lockstep sweep
    ... sweep_duration.py --full                                  # the default full sweep in lockstep (long)

1. Experiment (emulated) time of the default stepped-sine sweep (0.1-10 Hz in
   0.1 Hz steps, settle max(2 s, 3 cycles), 5 recorded periods) against one
   Schroeder multisine over the same lines (same settle rule, 5 periods of
   the 0.1 Hz fundamental): from the plans the sweep manager executes.
2. When the emulated plant's nodes are installed (ahis_plant_sim: plant,
   lvdt_sensor, pressure_sensor, roll_actuator): a disturbance-channel sweep
   in lockstep (plant waits only for the roll actuator's command, no
   compensator), with the real recorder and sweep manager; prints the wall
   time against the emulated duration (ratio < 1: faster than real time).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))


def plan_figures() -> None:
    from ahis_sysid.core.sweep_plan import ChannelLimits, SweepRequest, plan_sweep
    limits = ChannelLimits(500.0, 50.0)
    stepped = plan_sweep(SweepRequest(), limits)
    multi = plan_sweep(SweepRequest(kind="multisine"), limits)
    print(f"stepped sine, default band: {len(stepped.steps)} steps, {stepped.duration_s:8.1f} s experiment time")
    print(f"multisine, same band:       {len(multi.steps[0].frequencies_hz)} lines, {multi.duration_s:8.1f} s experiment time")
    print(f"multisine / stepped = {multi.duration_s / stepped.duration_s:.3f}  (goal: a fraction)")


def lockstep_run(full: bool) -> None:
    import rclpy
    from ahis_bringup.graph import available, graph
    from ahis_bringup.graphcheck import wait_for_nodes
    from ahis_common.ros import call_service
    from ahis_common.topics import service
    from harness import Launcher, isolated_env

    need = {"plant", "lvdt_sensor", "pressure_sensor", "roll_actuator", "recorder", "sweep_manager"}
    specs = {s.name: s for s in available(graph("emulated")) if s.name in need}
    if set(specs) != need:
        print(f"lockstep run skipped: not installed: {', '.join(sorted(need - set(specs)))}")
        return
    env, lease = isolated_env()
    rclpy.init(args=[])
    node = rclpy.create_node("bench_sweep")
    with tempfile.TemporaryDirectory() as tmp:
        launcher = Launcher(Path(tmp) / "logs", env)
        try:
            overrides = {"plant": {"clock_mode": "lockstep", "lockstep_wait_for": "[disturbance_command]"},
                         "recorder": {"bag_root": tmp}}
            for name, spec in specs.items():
                launcher.start(name, spec.argv(overrides.get(name, {})))
            missing = wait_for_nodes(node, need, timeout_s=120)
            assert not missing, f"nodes missing: {missing}\n{launcher.logs()}"
            fields = {} if full else {"start_hz": 1.0, "stop_hz": 5.0, "step_hz": 1.0}
            req = service("sweep_start")[1].Request(run_name="bench", **fields)
            resp = None
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline:   # the plant's first frames may take a moment
                resp = call_service(node, "sweep_start", req, timeout_s=30)
                if resp.accepted or "AdcFrames" not in resp.message:
                    break
                time.sleep(0.5)
            assert resp.accepted, resp.message
            t0 = time.monotonic()
            while True:
                p = call_service(node, "sweep_status", service("sweep_status")[1].Request(), timeout_s=30).progress
                if p.state in ("done", "aborted", "failed"):
                    break
                time.sleep(0.5)
            wall = time.monotonic() - t0
            print(f"lockstep sweep {'(default, full)' if full else '(1-5 Hz, 5 steps)'}: {p.state}; "
                  f"emulated {p.elapsed_s:.1f} s (planned {resp.expected_duration_s:.1f} s), wall {wall:.1f} s, "
                  f"wall/emulated = {wall / max(p.elapsed_s, 1e-9):.2f}")
        finally:
            launcher.stop_all()
            node.destroy_node()
            rclpy.try_shutdown()
            lease.release()


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--full", action="store_true", help="run the default full sweep in lockstep (long)")
    ap.add_argument("--plan-only", action="store_true")
    args = ap.parse_args()
    plan_figures()
    if not args.plan_only:
        lockstep_run(args.full)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
