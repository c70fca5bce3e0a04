"""Measurement → command latency with the real plant in real time (goal p50 ≤ 300 µs,
p99 ≤ 1 ms, missed samples < 0.1 %).

plant (clock_mode realtime, stamps = wall time) → lvdt_sensor → compensator (lqg moderate,
armed) → plant, as separate processes in a leased ROS domain. Figures from the
compensator's ControllerStatus (stamp → publish latency sampled at 50 Hz, missed samples
= gaps in the reading sequence).
Usage: bin/env.sh python benchmarks/bench_lqg_latency_rig.py [seconds]   (the issue's figure: 60)
"""
from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def main(seconds: float = 10.0) -> None:
    from ahis_bringup.domain import lease_domain
    lease = lease_domain()
    os.environ["ROS_DOMAIN_ID"] = str(lease.domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    import rclpy
    from ahis_bringup.graph import graph
    from ahis_bringup.graphcheck import wait_for_nodes
    from ahis_bringup.procs import start_process, stop_all
    from ahis_common.ros import call_service, subscription
    from ahis_common.topics import service
    specs = {s.name: s for s in graph("emulated")}
    logs = Path(tempfile.mkdtemp(prefix="bench_lqg_rig_"))
    procs = [start_process(n, specs[n].argv(), logs, env=dict(os.environ)) for n in ("compensator", "lvdt_sensor")]
    rclpy.init()
    node = rclpy.create_node("bench_probe")
    try:
        assert not wait_for_nodes(node, ["compensator", "lvdt_sensor"], timeout_s=90)
        _n, mode = service("set_mode")
        _n, arm = service("arm")
        assert call_service(node, "set_mode", mode.Request(mode="lqg", preset="moderate"), timeout_s=30).success
        status = []
        sub = subscription(node, "controller_status", status.append)
        procs.append(start_process("plant", specs["plant"].argv({"clock_mode": "realtime",
                                                                  "duration_s": seconds + 2}), logs, env=dict(os.environ)))
        t_end = time.monotonic() + 60
        while not status or status[-1].last_sequence < 200:
            rclpy.spin_once(node, timeout_sec=0.05)
            assert time.monotonic() < t_end, "no readings reached the compensator"
        assert call_service(node, "arm", arm.Request(data=True), timeout_s=30).success
        first = status[-1]
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.05)
        node.destroy_subscription(sub)
        sel = [s for s in status if s.last_sequence > first.last_sequence]
        lat = np.array([s.latency_s for s in sel]) * 1e6
        comp = np.array([s.compute_time_s for s in sel]) * 1e6
        n_ticks = sel[-1].last_sequence - first.last_sequence
        missed = sel[-1].missed_samples - first.missed_samples
        print(f"{seconds:g} s real time, {n_ticks} ticks: latency stamp→publish p50 {np.median(lat):.0f} µs (goal ≤ 300), "
              f"p99 {np.percentile(lat, 99):.0f} µs (goal ≤ 1000); missed samples {missed} "
              f"({100 * missed / max(n_ticks, 1):.3f} %, goal < 0.1 %); tick compute p50 {np.median(comp):.0f} µs")
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        stop_all(procs)
        lease.release()


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 10.0)
