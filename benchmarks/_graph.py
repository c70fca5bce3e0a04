"""Start plant-sim nodes on a leased isolated domain for the benchmarks (always torn down)."""
from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

from ahis_bringup.domain import lease_domain
from ahis_bringup.graph import graph, processes
from ahis_bringup.procs import start_process, stop_all


def run_plant(plant_params: dict, others: tuple[str, ...], timeout_s: float, layout: str = "separate") -> dict:
    """Run the plant (with ``duration_s`` set) plus ``others`` in ``layout``; return its timing report.

    Composed: one rig_loop process (the plant's end ends it); separate: the others first, then the plant.
    """
    lease = lease_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(lease.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    specs = {s.name: s for s in graph("emulated")}
    log_dir = Path(tempfile.mkdtemp(prefix="ahis_bench_"))
    report = log_dir / "timing.json"
    procs = []
    plant_over = {**plant_params, "timing_report_file": str(report)}
    try:
        if layout == "composed":
            (ps,) = processes(tuple(specs[n] for n in (*others, "plant")), "composed", {"plant": plant_over})
            plant = start_process(ps.name, ps.argv, log_dir, env=env)
        else:
            for name in others:
                procs.append(start_process(name, specs[name].argv(), log_dir, env=env))
            time.sleep(3.0)   # let the others start (the plant then waits on the graph itself)
            plant = start_process("plant", specs["plant"].argv(plant_over), log_dir, env=env)
        procs.append(plant)
        deadline = time.monotonic() + timeout_s
        while plant.popen.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        if plant.popen.poll() is None:
            raise TimeoutError(f"plant did not finish within {timeout_s} s; logs in {log_dir}")
        if not report.exists():
            raise RuntimeError(f"no timing report; plant output:\n{plant.output()}")
        return json.loads(report.read_text())
    finally:
        stop_all(procs)
        lease.release()
