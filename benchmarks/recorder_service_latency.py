"""How long the recorder takes to answer record_start and record_stop while the rig's streams flow
through it (the demo's load: the composed loop in lockstep, a roll-moment sine, LQG armed), and
where the time goes.

    bin/env.sh python benchmarks/recorder_service_latency.py [--calls 20] [--record-s 2.0] [--profile FILE]

Each call is timed three ways, from one long-lived client (the sweep manager's way):

- ``answer``: request sent -> answer received (what a caller's timeout sees);
- ``request``: request sent -> the recorder's log line for it (``recording ...`` / ``bag ... closed``,
  ROS log time, the same wall clock): delivery plus the wait in the recorder's executor;
- ``reply``: that log line -> answer received: the reply's way back.

A reliable DDS sample dropped on a full transport queue is resent only after its writer's next
heartbeat (Fast DDS: every 3 s by default), so lost requests show as ``request`` times of seconds
and lost replies as ``reply`` times of seconds; an executor busy with the streams shows as
``request`` times without a gap near 3 s. ``--profile`` runs every process with that Fast DDS
profile instead of the tests' (tests/fastdds_profile.xml), to compare side by side.
"""
from __future__ import annotations

import argparse
import os
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from harness import Launcher, isolated_env  # noqa: E402

NODES = ("plant", "lvdt_sensor", "pressure_sensor", "roll_actuator", "compensator", "recorder")
LOG_TIME = re.compile(r"\[INFO\] \[(\d+\.\d+)\] \[recorder\]: (recording \d+ topics into (\S+)|bag (\S+) closed)")


def _log_times(text: str) -> dict[tuple[str, str], float]:
    """(kind, bag name) -> wall time of the recorder's log line for that start or stop."""
    out = {}
    for m in LOG_TIME.finditer(text):
        kind, path = ("start", m.group(3)) if m.group(3) else ("stop", m.group(4))
        out[(kind, Path(path).name)] = float(m.group(1))
    return out


def _summary(name: str, values: list[float]) -> str:
    if not values:
        return f"{name:<8} (none)"
    v = sorted(values)
    p90 = v[min(len(v) - 1, int(round(0.9 * (len(v) - 1))))]
    return (f"{name:<8} n={len(v):<3} median {1e3 * statistics.median(v):8.1f} ms   p90 {1e3 * p90:8.1f} ms   "
            f"max {1e3 * v[-1]:8.1f} ms   > 1 s: {sum(x > 1.0 for x in v)}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--calls", type=int, default=20, help="start/stop pairs [20]")
    ap.add_argument("--record-s", type=float, default=2.0, help="wall seconds recorded per pair [2]")
    ap.add_argument("--profile", type=Path, default=None, help="Fast DDS profile for every process")
    args = ap.parse_args(argv)

    env, lease = isolated_env(args.profile)
    import rclpy
    from ahis_bringup.graph import COMPENSATOR_WITHOUT_MONITOR
    from ahis_common.ros import call_service, service_client
    from ahis_common.topics import service

    rclpy.init()
    node = rclpy.create_node("bench_recorder_service_latency")
    log_dir = Path(tempfile.mkdtemp(prefix="ahis_bench_"))
    launcher = Launcher(log_dir, env, probe=lambda: node)
    sent: list[tuple[str, str, float, float]] = []      # kind, bag, sent, answered (wall time)
    try:
        procs = launcher.graph(NODES, "composed", overrides={"plant": {"clock_mode": "lockstep"},
                                                             "compensator": COMPENSATOR_WITHOUT_MONITOR,
                                                             "recorder": {"bag_root": str(log_dir / "bags")}})
        launcher.wait_ready(list(NODES))
        dist = service("set_disturbance")[1].Request(profile="sine", amplitude=300.0, frequency_hz=2.1)
        assert call_service(node, "set_disturbance", dist, timeout_s=60).success
        mode = service("set_mode")[1].Request(mode="lqg", preset="moderate")
        assert call_service(node, "set_mode", mode, timeout_s=60).success
        assert call_service(node, "arm", service("arm")[1].Request(data=True), timeout_s=60).success
        start_client, stop_client = service_client(node, "record_start"), service_client(node, "record_stop")
        start_client.wait_for_service(timeout_sec=60)
        stop_client.wait_for_service(timeout_sec=60)
        for i in range(args.calls):
            name = f"latency_{i:03d}"
            t0 = time.time()
            r = call_service(node, "record_start", service("record_start")[1].Request(name=name), timeout_s=60,
                             client=start_client)
            sent.append(("start", name, t0, time.time()))
            assert r.success, r.message
            time.sleep(args.record_s)
            t0 = time.time()
            r = call_service(node, "record_stop", service("record_stop")[1].Request(), timeout_s=60,
                             client=stop_client)
            sent.append(("stop", name, t0, time.time()))
            assert r.success, r.message
            print(f"  {i + 1}/{args.calls}: start {1e3 * (sent[-2][3] - sent[-2][2]):.1f} ms, "
                  f"stop {1e3 * (sent[-1][3] - sent[-1][2]):.1f} ms ({r.message_count} messages)", file=sys.stderr)
        logged = _log_times(procs["recorder"].output())
    finally:
        launcher.stop_all()
        node.destroy_node()
        rclpy.try_shutdown()
        lease.release()
    load = os.getloadavg()
    print(f"recorder service latency, composed lockstep graph + recorder, {args.calls} start/stop pairs, "
          f"{args.record_s:g} s each; profile {env['FASTDDS_DEFAULT_PROFILES_FILE']}; "
          f"load average {load[0]:.1f} / {load[1]:.1f}")
    for kind in ("start", "stop"):
        rows = [(s, a, logged.get((kind, name))) for k, name, s, a in sent if k == kind]
        print(f"record_{kind}:")
        print("  " + _summary("answer", [a - s for s, a, _l in rows]))
        print("  " + _summary("request", [lg - s for s, _a, lg in rows if lg is not None]))
        print("  " + _summary("reply", [a - lg for _s, a, lg in rows if lg is not None]))
        missing = sum(lg is None for _s, _a, lg in rows)
        if missing:
            print(f"  ({missing} calls without a matching log line)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
