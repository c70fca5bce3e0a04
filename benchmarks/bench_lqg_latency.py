"""Measurement → command latency across processes, real time (goal p50 ≤ 300 µs, p99 ≤ 1 ms,
missed samples < 0.1 %).

Starts the compensator node (lqg moderate, armed) as its own process in a leased ROS
domain; this process plays the LVDT sensor at 1 kHz on the wall clock (stamp = wall
time) and receives the commands. Prints the round trip seen here (reading published →
command received: an upper bound of the node's latency) and the node's own
stamp → publish latency from ControllerStatus (sampled at 50 Hz).
Usage: bin/env.sh python benchmarks/bench_lqg_latency.py [seconds]   (the issue's figure: 60)
"""
from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def main(duration_s: float = 10.0) -> None:
    from ahis_bringup.domain import lease_domain
    lease = lease_domain()
    os.environ["ROS_DOMAIN_ID"] = str(lease.domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    import rclpy
    from ahis_bringup.graph import COMPENSATOR_WITHOUT_MONITOR, graph
    from ahis_bringup.graphcheck import wait_for_nodes, wait_for_subscribers
    from ahis_bringup.procs import start_process, stop_all
    from ahis_common.ros import call_service, publisher, stamp_from_ns, subscription
    from ahis_common.topics import service, topic
    from ahis_msgs.msg import LvdtReading

    spec = next(s for s in graph("emulated") if s.name == "compensator")
    logs = Path(tempfile.mkdtemp(prefix="bench_lqg_"))
    proc = start_process("compensator", spec.argv(COMPENSATOR_WITHOUT_MONITOR), logs, env=dict(os.environ))
    rclpy.init()
    node = rclpy.create_node("bench_probe")
    try:
        assert not wait_for_nodes(node, ["compensator"], timeout_s=60), proc.output()
        assert wait_for_subscribers(node, topic("lvdt").name, timeout_s=30)
        _n, mode = service("set_mode")
        _n, arm = service("arm")
        assert call_service(node, "set_mode", mode.Request(mode="lqg", preset="moderate")).success
        pub = publisher(node, "lvdt")
        sent: dict[int, int] = {}
        rtt: list[float] = []
        node_lat: list[float] = []
        status_missed = [0]

        def on_cmd(m):
            t = time.time_ns()
            if m.sequence in sent:
                rtt.append((t - sent.pop(m.sequence)) * 1e-9)

        def on_status(s):
            node_lat.append(s.latency_s)
            status_missed[0] = s.missed_samples

        subs = [subscription(node, "motor_command", on_cmd), subscription(node, "controller_status", on_status)]
        n = int(duration_s * 1000)
        armed = False
        t_next = time.perf_counter()
        for k in range(n):
            while time.perf_counter() < t_next:
                rclpy.spin_once(node, timeout_sec=0)
            now = time.time_ns()
            msg = LvdtReading(sequence=k, roll_angle_rad=1e-3 * np.sin(2 * np.pi * 2.1 * k * 1e-3), valid=True)
            msg.header.stamp = stamp_from_ns(now)
            sent[k] = now
            pub.publish(msg)
            t_next += 1e-3
            if k == 100 and not armed:
                armed = True
                cli = node.create_client(arm, service("arm")[0])
                cli.call_async(arm.Request(data=True))
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.01)
        r = np.array(rtt) * 1e6
        lost = len(sent)
        print(f"{n} readings at 1 kHz for {duration_s:g} s; commands received {len(rtt)}, "
              f"unanswered {lost} ({100 * lost / n:.3f} %, goal < 0.1 %); node-side missed samples {status_missed[0]}")
        print(f"round trip reading→command (this process): p50 {np.median(r):.0f} µs, p99 {np.percentile(r, 99):.0f} µs, "
              f"max {r.max():.0f} µs")
        if node_lat:
            nl = np.array(node_lat[5:]) * 1e6
            print(f"node stamp→publish latency (ControllerStatus, {nl.size} samples): p50 {np.median(nl):.0f} µs "
                  f"(goal ≤ 300), p99 {np.percentile(nl, 99):.0f} µs (goal ≤ 1000)")
        for s in subs:
            node.destroy_subscription(s)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        stop_all([proc])
        lease.release()


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 10.0)
