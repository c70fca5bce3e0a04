"""A 1 kHz loop standing in for the plant's tick: publishes the three streams the safety monitor reads.

Prints one JSON line with its own tick-period statistics (what the monitor's
overhead could disturb: CPU and the DDS writers it subscribes to).
"""
from __future__ import annotations

import json
import sys
import time

import rclpy

from ahis_common.ros import publisher
from ahis_common.topics import topic


def main() -> int:
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 5.0
    rclpy.init(args=[])
    node = rclpy.create_node("rig_loop_standin")
    pubs = {k: publisher(node, k) for k in ("motor_command", "pressure", "lvdt")}
    classes = {k: topic(k).msg_class for k in pubs}
    time.sleep(1.0)   # discovery
    periods = []
    t_next = last = time.perf_counter()
    seq = 0
    end = last + seconds
    while last < end:
        t_next += 1e-3
        while (now := time.perf_counter()) < t_next:
            if t_next - now > 3e-4:
                time.sleep(2e-4)
        periods.append(now - last)
        last = now
        seq += 1
        for k, p in pubs.items():
            p.publish(classes[k](sequence=seq))
    periods.sort()
    n = len(periods)
    print(json.dumps({"ticks": n, "p50_ms": periods[n // 2] * 1e3, "p99_ms": periods[int(0.99 * (n - 1))] * 1e3,
                      "max_ms": periods[-1] * 1e3}))
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
