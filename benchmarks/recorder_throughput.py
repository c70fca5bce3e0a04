"""Recorder benchmarks: sustained throughput with zero drops, and the 60 s zero-drop run.

    bin/env.sh python benchmarks/recorder_throughput.py            # throughput ladder (short)
    ... recorder_throughput.py --zero-drop 60                       # 60 s at 1 kHz, 6 streams

The rig's message rate is 6 streams x 1 kHz = 6000 msg/s (+ a few status topics);
the goal is >= 10x that with zero drops. Each trial starts the real recorder
node and the tests/helpers/rig_streams.py publisher(s) in a leased ROS domain,
publishes TICKS per stream paced at a rate, stops the recording (the stop
drains the queues) and checks every stream's sequence numbers in the bag.
Printed: offered rate (msg/s, measured at the publishers), recorded count,
drops, and the ratio of the achieved rate to the rig's rate. Also the bag
writer core alone (no ROS) in msg/s.
"""
from __future__ import annotations

import argparse
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from harness import Launcher, isolated_env  # noqa: E402

RIG_RATE = 6000.0
STREAMS = ("adc", "motor_command", "disturbance_command", "truth", "lvdt", "pressure")


def writer_core_rate(n: int = 60000) -> float:
    from rclpy.serialization import serialize_message
    from ahis_common.topics import topic
    from ahis_sysid.bag import BagTopic, BagWriter
    data = serialize_message(topic("adc").msg_class())
    with tempfile.TemporaryDirectory() as d:
        w = BagWriter(d, "core", [BagTopic("/rig/adc", "ahis_msgs/msg/AdcFrame")])
        t0 = time.perf_counter()
        for i in range(n):
            w.write("/rig/adc", data, i * 1000)
        w.close()
        return n / (time.perf_counter() - t0)


def trial(node, launcher, root: Path, name: str, ticks: int, rate: float, publishers: int) -> dict:
    from ahis_common.ros import call_service
    from ahis_common.topics import service
    from rosbags.highlevel import AnyReader

    resp = call_service(node, "record_start", service("record_start")[1].Request(name=name), timeout_s=30)
    assert resp.success, resp.message
    groups = [STREAMS[i::publishers] for i in range(publishers)]
    procs = [launcher.python(f"pub{name}{i}", REPO / "tests" / "helpers" / "rig_streams.py",
                             str(ticks), str(rate), ",".join(g)) for i, g in enumerate(groups)]
    elapsed = []
    for p in procs:
        while p.popen.poll() is None:
            time.sleep(0.1)
        m = re.search(r"elapsed=([0-9.]+)", p.output())
        assert m, p.output()
        elapsed.append(float(m.group(1)))
    call_service(node, "record_stop", service("record_stop")[1].Request(), timeout_s=60)
    drops = 0
    count = 0
    with AnyReader([root / name]) as reader:
        seqs: dict[str, list[int]] = {}
        for conn, _ts, raw in reader.messages():
            if conn.topic.startswith(("/rig/", "/sensors/")):
                seqs.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype).sequence)
    gaps = {}
    for t, s in seqs.items():
        count += len(s)
        drops += ticks - len(set(s))
        missing = sorted(set(range(ticks)) - set(s))
        if missing:   # first few missing ranges, to tell start-up loss from sustained overload
            ranges, a = [], missing[0]
            for prev, cur in zip(missing, missing[1:] + [None]):
                if cur != prev + 1:
                    ranges.append(f"{a}-{prev}")
                    if cur is not None:
                        a = cur
            gaps[t] = f"{len(missing)} missing in {len(ranges)} gaps: {', '.join(ranges[:4])}{' ...' if len(ranges) > 4 else ''}"
    drops += (len(STREAMS) - len(seqs)) * ticks
    offered = ticks * len(STREAMS) / max(elapsed)
    for t, g in gaps.items():
        print(f"    {t}: {g}")
    return {"offered": offered, "recorded": count, "drops": drops, "expected": ticks * len(STREAMS)}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--zero-drop", type=float, default=0.0, help="seconds of the 1 kHz zero-drop run")
    ap.add_argument("--seconds", type=float, default=3.0, help="length of each ladder trial [3]")
    ap.add_argument("--multiples", default="1,5,10,0", help="rates as multiples of the rig's (0 = flat out)")
    ap.add_argument("--publishers", type=int, default=3, help="publisher processes (streams split among them)")
    ap.add_argument("--publisher-depth", type=int, default=0,
                    help="publisher history depth of the helper publishers (0 = ahis_common.topics' STREAM_QOS)")
    args = ap.parse_args()
    import os
    if args.publisher_depth:
        os.environ["RIG_STREAMS_DEPTH"] = str(args.publisher_depth)
    print(f"publisher history depth: {args.publisher_depth or 'topics.STREAM_QOS'}; "
          f"machine load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")

    import rclpy
    from ahis_bringup.graphcheck import wait_for_subscribers
    from ahis_bringup.graph import graph

    core = writer_core_rate()
    print(f"bag writer core alone: {core:,.0f} msg/s  (= {core / RIG_RATE:.1f}x the rig's {RIG_RATE:,.0f} msg/s)")
    env, lease = isolated_env()
    rclpy.init(args=[])
    node = rclpy.create_node("bench_probe")
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        launcher = Launcher(root / "logs", env)
        try:
            spec = next(s for s in graph("emulated") if s.name == "recorder")
            launcher.start("recorder", spec.argv({"bag_root": str(root)}))
            for k in STREAMS:
                from ahis_common.topics import topic
                assert wait_for_subscribers(node, topic(k).name, timeout_s=60)
            if args.zero_drop:
                r = trial(node, launcher, root, "zero_drop", int(args.zero_drop * 1000), 1000.0, args.publishers)
                print(f"zero-drop run: {args.zero_drop:.0f} s at 1 kHz x 6 streams: published {r['expected']}, "
                      f"recorded {r['recorded']}, drops {r['drops']}  (goal: 0 drops)")
            else:
                print(f"{'rate':>8} {'offered msg/s':>14} {'x rig':>6} {'recorded':>9} {'drops':>6}")
                for mult in [float(x) for x in args.multiples.split(",")]:
                    rate = mult * 1000.0
                    ticks = int(args.seconds * (rate if rate else 10000))
                    r = trial(node, launcher, root, f"t{int(mult)}", ticks, rate, args.publishers)
                    label = f"{mult:g}x" if mult else "flat out"
                    print(f"{label:>8} {r['offered']:>14,.0f} {r['offered'] / RIG_RATE:>6.1f} "
                          f"{r['recorded']:>9} {r['drops']:>6}")
                print("goal: >= 10x the rig's rate with 0 drops")
        finally:
            launcher.stop_all()
            node.destroy_node()
            rclpy.try_shutdown()
            lease.release()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
