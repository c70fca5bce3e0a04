#!/usr/bin/env python3
"""Where one tick of the composed rig loop spends its time (issue 14).

Builds the loop's five nodes in this process exactly as the ``rig_loop`` container does
(same classes, configuration files and in-process bus), arms the compensator in LQG
moderate, and drives N ticks of the plant from this thread with no executor running, so
nothing else competes for the GIL: the figures are the tick's own CPU cost. Each DDS write
and each in-process callback is timed exclusively (a callback's time excludes the nested
callbacks and writes it triggers).

``--readers`` starts a second process that subscribes to every loop stream (as the
recorder, sweep manager and safety monitor do), so the DDS writes have matched readers.

    .venv/bin/python benchmarks/composed_tick_profile.py --ticks 5000 [--readers]

Output: one row per phase: median and p99 µs per tick, share of the tick, and the total.
Compare the total with the 1000 µs period; the issue's goal is p99 ≤ 1 ms measured to command.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from collections import defaultdict

import numpy as np

READER = r"""
import sys, time, rclpy
from ahis_common.ros import qos_profile
from ahis_common.topics import topic
rclpy.init()
n = rclpy.create_node("profile_reader")
subs = [n.create_subscription(topic(k).msg_class, topic(k).name, lambda m: None, qos_profile(topic(k).qos))
        for k in sys.argv[1:]]
print("ready", flush=True)
try:
    rclpy.spin(n)
except BaseException:
    pass
"""
STREAMS = ("adc", "truth", "lvdt", "pressure", "motor_command", "disturbance_command")


class PhaseClock:
    """Exclusive time per label for nested phases (a stack of open phases)."""

    def __init__(self) -> None:
        self.stack: list[list] = []          # [label, start_ns, child_ns]
        self.tick: dict[str, int] = defaultdict(int)

    def enter(self, label: str) -> None:
        self.stack.append([label, time.perf_counter_ns(), 0])

    def leave(self) -> None:
        label, start, child = self.stack.pop()
        spent = time.perf_counter_ns() - start
        self.tick[label] += spent - child
        if self.stack:
            self.stack[-1][2] += spent


def instrument(bus, clock: PhaseClock) -> None:
    for name, pubs in bus.publishers.items():
        for pub in pubs:
            dds = pub.dds

            class Timed:
                def __init__(self, inner, label):
                    self._inner, self._label = inner, label

                def publish(self, msg):
                    clock.enter(self._label)
                    try:
                        self._inner.publish(msg)
                    finally:
                        clock.leave()

                def __getattr__(self, item):
                    return getattr(self._inner, item)

            pub.dds = Timed(dds, f"dds write {name}")
    for name, subs in bus.subscribers.items():
        for i, (node, cb) in enumerate(subs):
            def timed(msg, _cb=cb, _label=f"{node.get_name()} on {name}"):
                clock.enter(_label)
                try:
                    _cb(msg)
                finally:
                    clock.leave()
            subs[i] = (node, timed)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ticks", type=int, default=5000)
    ap.add_argument("--readers", action="store_true", help="an outside process subscribes to every loop stream")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()

    import rclpy
    from ahis_bringup import graph
    from ahis_bringup.rig_loop import node_factory
    from ahis_common import ros
    from ahis_msgs.srv import SetControllerMode as SetMode
    from std_srvs.srv import SetBool

    reader = None
    if a.readers:
        reader = subprocess.Popen([sys.executable, "-c", READER, *STREAMS], stdout=subprocess.PIPE, text=True)
        reader.stdout.readline()
    rclpy.init()
    bus = ros.enable_in_process()
    specs = [s for s in graph.EMULATED if s.name in graph.LOOP_NODES]
    specs.sort(key=lambda s: s.name in graph.TICK_OWNERS)
    nodes = []
    try:
        for s in specs:
            extra = {"plant": {"clock_mode": "lockstep", "duration_s": 3600.0},
                     "compensator": graph.COMPENSATOR_WITHOUT_MONITOR}.get(s.name)
            nodes.append(node_factory(s.component, s.ros_args(extra))())
        bus.seal()
        by_name = {n.get_name(): n for n in nodes}
        comp, plant = by_name["compensator"], by_name["plant"]
        r = comp.on_set_mode(SetMode.Request(mode="lqg", preset="moderate"), SetMode.Response())
        assert r.success, r.message
        if reader is not None:
            time.sleep(2.0)       # discovery: the writes below must have their matched readers
        clock = PhaseClock()
        instrument(bus, clock)
        to_command = []          # tick start -> the command reaches the plant (in-process), ns
        t_tick = [0]
        subs = bus.subscribers[ros.topic("motor_command").name]
        node0, cb0 = subs[0]

        def at_plant(msg, _cb=cb0):
            to_command.append(time.perf_counter_ns() - t_tick[0])
            _cb(msg)
        subs[0] = (node0, at_plant)
        totals, per_tick = [], []
        for k in range(a.ticks):
            if k == 100:          # armed after the estimator has settled on the first readings
                r = comp.on_arm(SetBool.Request(data=True), SetBool.Response())
                assert r.success, r.message
            clock.tick = defaultdict(int)
            t0 = t_tick[0] = time.perf_counter_ns()
            clock.enter("plant: emulator sample + message fill")
            plant.publish_frame(time.time_ns())
            clock.leave()
            clock.enter("plant: emulator step + stop logic")
            plant.advance()
            clock.leave()
            totals.append(time.perf_counter_ns() - t0)
            per_tick.append(dict(clock.tick))
        # the first ticks pay for imports and first-use allocations
        totals, per_tick = totals[100:], per_tick[100:]
        labels = sorted({k for t in per_tick for k in t})
        rows = []
        for lab in labels:
            v = np.array([t.get(lab, 0) for t in per_tick]) / 1e3
            rows.append({"phase": lab, "p50_us": float(np.median(v)), "p99_us": float(np.percentile(v, 99)),
                         "mean_us": float(v.mean())})
        rows.sort(key=lambda r: -r["mean_us"])
        tot = np.array(totals) / 1e3
        cmd = np.array(to_command[-len(totals):]) / 1e3
        out = {"ticks": len(totals), "readers": bool(a.readers), "armed": comp.comp.armed,
               "total_us": {"p50": float(np.median(tot)), "p99": float(np.percentile(tot, 99)),
                            "max": float(tot.max())},
               "tick_start_to_command_us": {"p50": float(np.median(cmd)), "p99": float(np.percentile(cmd, 99))},
               "phases": rows, "load_average": os.getloadavg()}
        if a.json:
            print(json.dumps(out))
            return 0
        mean_total = sum(r["mean_us"] for r in rows)
        print(f"{out['ticks']} ticks, outside readers: {'yes' if a.readers else 'no'}, "
              f"armed: {out['armed']}, load average {out['load_average'][0]:.2f}")
        print(f"{'phase':<52} {'p50 µs':>8} {'p99 µs':>8} {'mean µs':>8} {'share':>6}")
        for r in rows:
            print(f"{r['phase']:<52} {r['p50_us']:8.1f} {r['p99_us']:8.1f} {r['mean_us']:8.1f} "
                  f"{100 * r['mean_us'] / mean_total:5.1f}%")
        print(f"{'whole tick':<52} {out['total_us']['p50']:8.1f} {out['total_us']['p99']:8.1f} "
              f"{tot.mean():8.1f}   (max {out['total_us']['max']:.0f} µs)")
        print(f"{'tick start -> command at the plant':<52} {np.median(cmd):8.1f} {np.percentile(cmd, 99):8.1f} "
              f"{cmd.mean():8.1f}")
        return 0
    finally:
        for n in reversed(nodes):
            n.destroy_node()
        rclpy.try_shutdown()
        if reader is not None:
            reader.terminate()
            reader.wait(5)


if __name__ == "__main__":
    raise SystemExit(main())
