"""Lockstep emulation with the compensator in the loop: emulated s per wall s (goal ≥ 2×).

1. In-process reference: the plant's emulator core + the compensator core, tick by tick
   (the arithmetic ceiling, no ROS).
2. The real graph: plant (clock_mode lockstep), lvdt_sensor, roll_actuator and compensator
   as separate processes in a leased ROS domain, lqg moderate armed; emulated time from
   the LvdtReading stamps against the wall clock. Skipped when the plant nodes are not
   installed.
Usage: bin/env.sh python benchmarks/bench_lqg_lockstep.py [emulated_seconds]
"""
from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def in_process(seconds: float) -> None:
    from ahis_lqg.core import compensator as core
    from ahis_plant_sim.core.parameters import default_rig_parameters
    from ahis_plant_sim.core.rig import RigEmulator
    from ahis_plant_sim.core.sensors import SensorConfig
    cfg = SensorConfig()
    emu = RigEmulator("identified", default_rig_parameters(), cfg, seed=0)
    comp = core.build({}, 1e-3, core.lqg_law_for("moderate", 1e-3)[0])
    comp.set_mode("lqg")
    comp.arm(True)
    n = int(seconds * 1000)
    t0 = time.perf_counter()
    for k in range(n):
        v = emu.sample()
        roll, _ = cfg.roll_and_bounce(cfg.lvdt_displacement(v[0]), cfg.lvdt_displacement(v[1]))
        emu.set_motor_speed_command(comp.tick_si(roll).motor_speed_rad_s)
        emu.set_roll_moment_command(30.0 * np.sin(2 * np.pi * 2.1 * k * 1e-3))
        emu.step()
    wall = time.perf_counter() - t0
    print(f"in-process emulator core + compensator core: {seconds / wall:.1f} emulated s per wall s")


def graph_run(seconds: float) -> None:
    from ahis_bringup.domain import lease_domain
    from ahis_bringup.graph import COMPENSATOR_WITHOUT_MONITOR, available, graph
    needed = ("plant", "lvdt_sensor", "roll_actuator", "compensator")
    specs = {s.name: s for s in available(graph("emulated"))}
    if not all(n in specs for n in needed):
        print("graph lockstep: skipped (plant nodes not installed in this workspace)")
        return
    lease = lease_domain()
    os.environ["ROS_DOMAIN_ID"] = str(lease.domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    import rclpy
    from ahis_bringup.graphcheck import wait_for_nodes
    from ahis_bringup.procs import start_process, stop_all
    from ahis_common.ros import call_service, stamp_to_ns, subscription
    from ahis_common.topics import service
    logs = Path(tempfile.mkdtemp(prefix="bench_lockstep_"))
    procs = [start_process(n, specs[n].argv(COMPENSATOR_WITHOUT_MONITOR if n == "compensator" else None), logs, env=dict(os.environ)) for n in needed[1:]]
    rclpy.init()
    node = rclpy.create_node("bench_probe")
    try:
        assert not wait_for_nodes(node, list(needed[1:]), timeout_s=90)
        _n, mode = service("set_mode")
        _n, arm = service("arm")
        assert call_service(node, "set_mode", mode.Request(mode="lqg", preset="moderate"), timeout_s=30).success
        assert call_service(node, "arm", arm.Request(data=True), timeout_s=30).success
        stamps: list[tuple[float, float]] = []
        sub = subscription(node, "lvdt", lambda m: stamps.append((stamp_to_ns(m.header.stamp) * 1e-9, time.monotonic())))
        procs.append(start_process("plant", specs["plant"].argv({"clock_mode": "lockstep", "duration_s": seconds + 1}),
                                   logs, env=dict(os.environ)))
        deadline = time.monotonic() + 30 * seconds + 60
        while (not stamps or stamps[-1][0] < seconds) and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        node.destroy_subscription(sub)
        s = np.array(stamps)
        sel = s[:, 0] >= 0.5   # after start-up
        emu = s[sel, 0][-1] - s[sel, 0][0]
        wall = s[sel, 1][-1] - s[sel, 1][0]
        print(f"graph lockstep (4 processes, compensator armed): {emu / wall:.2f} emulated s per wall s "
              f"(goal ≥ 2), {len(s)} readings received by the probe")
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        stop_all(procs)
        lease.release()


if __name__ == "__main__":
    secs = float(sys.argv[1]) if len(sys.argv) > 1 else 5.0
    in_process(secs)
    graph_run(secs)
