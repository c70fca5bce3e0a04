"""Rig bridge at 1 kHz: frames/s sustained and the latency the bridge adds.

Goal: sustain the device's 1000 frames/s with zero rejected frames and zero
sequence gaps; a command answering frame k reaches the device before its tick
k+1 (what the emulated plant's lockstep contract gives) as often as possible.

Three processes: the fake device (plays the microcontroller on a pty, records
the wall time of every frame it writes and every command it decodes), the
``rig_bridge`` node, and this process, which plays the compensator: it answers
every AdcFrame k at once with a MotorSpeedCommand of sequence k. Printed, side
by side with the goal:

- decoder throughput alone (pure core; its margin over 1 kHz);
- AdcFrames/s received vs frames/s the device sent; sequence gaps at the subscriber;
- uplink: device write of frame k → AdcFrame k in this process's callback
  (the bridge's read + decode + publish, plus one DDS hop the plant has too);
- round trip: device write of frame k → command k decoded by the device.
  The device reads commands at its ticks, so this is quantised to 1 ms; the
  fraction under 1 ms is the share of commands that make the next tick.

Run:  bash -c '. bin/env.sh && AHIS_DOMAIN_ID=16 python benchmarks/bench_bridge.py --seconds 10'
(the machine's load matters: print ``uptime`` next to the figures).
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def percentile(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))] if len(xs) else float("nan")


def decoder_throughput(n: int = 20000) -> float:
    from ahis_rig_bridge.core import framing as fr
    stream = b"".join(fr.encode_adc_frame(fr.AdcFrameData(k, k * 1000, (k % 4096, 2048, 1000, 3000)))
                      for k in range(n))
    dec = fr.StreamDecoder()
    t0 = time.perf_counter()
    for i in range(0, len(stream), 240):          # 10 frames per read
        dec.feed(stream[i:i + 240])
    dt = time.perf_counter() - t0
    assert dec.stats.frames == n
    return n / dt


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=5.0, help="measurement time [5]")
    args = ap.parse_args()

    import numpy as np
    import rclpy

    from ahis_bringup.graph import graph
    from ahis_bringup.graphcheck import wait_for_publishers
    from ahis_bringup.procs import executable_path
    from ahis_common.ros import publisher, subscription
    from ahis_common.topics import topic
    from ahis_msgs.msg import MotorSpeedCommand
    from harness import Launcher

    dps = decoder_throughput()
    print(f"load average: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"decoder alone: {dps:,.0f} frames/s  (goal >= 1,000; margin x{dps / 1000:.0f})")

    tmp = Path(tempfile.mkdtemp(prefix="ahis_bench_bridge_"))
    link, timing = tmp / "rig_tty", tmp / "timing.npz"
    launcher = Launcher(tmp / "logs", dict(os.environ))
    rclpy.init(args=[])
    node = rclpy.create_node("bench_bridge")
    recv: list[tuple[int, int]] = []
    pub = publisher(node, "motor_command")
    try:
        dev = launcher.start("fake_device", [str(executable_path("ahis_rig_bridge", "fake_device")),
                                             "--link", str(link), "--timing", str(timing)])
        deadline = time.monotonic() + 60
        while not link.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        spec = next(s for s in graph("real") if s.name == "rig_bridge")
        launcher.node(spec, device=str(link))
        measuring = {"on": False}

        def on_adc(msg):
            out = MotorSpeedCommand()
            out.header.stamp = msg.header.stamp
            out.sequence = msg.sequence
            pub.publish(out)
            if measuring["on"]:
                recv.append((msg.sequence, time.time_ns()))

        subscription(node, "adc", on_adc)
        if not wait_for_publishers(node, topic("adc").name, timeout_s=60):
            print("rig_bridge did not come up:\n" + launcher.logs())
            return 1
        t_end = time.monotonic() + 3.0                  # warm-up
        while time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.01)
        measuring["on"] = True
        t0 = time.monotonic()
        while time.monotonic() - t0 < args.seconds:
            rclpy.spin_once(node, timeout_sec=0.01)
        measuring["on"] = False
        dt = time.monotonic() - t0
        dev.stop(grace_s=5.0)
    finally:
        launcher.stop_all()
        node.destroy_node()
        rclpy.try_shutdown()
    data = np.load(timing)
    sent = dict(map(tuple, data["sent"]))
    cmds: dict[int, int] = {}
    for s, t in data["commands"]:
        cmds.setdefault(int(s), int(t))
    seqs = [s for s, _ in recv]
    gaps = sum(1 for a, b in zip(seqs, seqs[1:]) if b != a + 1)
    n_sent = sum(1 for s in sent if seqs and seqs[0] <= s <= seqs[-1])
    up = [(t - sent[s]) / 1e6 for s, t in recv if s in sent]
    rt = [(cmds[s] - sent[s]) / 1e6 for s, _ in recv if s in cmds and s in sent]
    print(f"run {dt:.1f} s: device sent {n_sent / dt:,.0f} frames/s, this subscriber got {len(recv) / dt:,.0f} "
          f"AdcFrames/s (goal 1,000), sequence gaps {gaps} (goal 0)")
    print(f"uplink device write -> AdcFrame callback: median {statistics.median(up):.2f} ms, "
          f"p90 {percentile(up, 0.9):.2f}, p99 {percentile(up, 0.99):.2f}, max {max(up):.2f} ms "
          f"(goal: median well under the 1 ms tick)")
    if rt:
        print(f"round trip frame k -> command k at the device: median {statistics.median(rt):.2f} ms, "
              f"p90 {percentile(rt, 0.9):.2f}, p99 {percentile(rt, 0.99):.2f} ms; "
              f"{sum(1 for r in rt if r <= 1.0) / len(rt):.0%} made the next tick (goal 100 %); "
              f"{len(rt)}/{len(recv)} answered commands reached the device")
    return 0


if __name__ == "__main__":
    sys.exit(main())
