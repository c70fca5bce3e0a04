"""End to end (issue 17): a lockstep roll-moment sweep of the emulated twin, identified with
``--orders auto``, gives the twin's 2 poles / 1 zero (RIG.md §8 w → y) within 1 dB.

Real plant (lockstep, waiting for the disturbance command), sensors and roll actuator composed,
recorder and sweep manager as processes in a leased ROS domain; the demo's open-loop roll-moment grid and
timing (8 points 1–3 Hz, settle ≥ 4 s, 3 periods; plan.py), high frequency first as the demo.
"""
from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ahis_bringup.graph import available, graph
from timeouts import NODE_READY_S

pytestmark = [pytest.mark.ros, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[2]
NEED = ("plant", "lvdt_sensor", "pressure_sensor", "roll_actuator", "recorder", "sweep_manager")
GRID_HZ = (3.0, 2.4, 2.2, 2.1, 2.0, 1.8, 1.5, 1.0)
TWIN_NUM, TWIN_DEN = [-97.64, 1.063e4], [1.0, 1.547, 176.7]   # RIG.md §8 roll moment → roll (kN·m → mrad)


def _installed():
    return {s.name for s in available(graph("emulated"))}


@pytest.mark.skipif(not set(NEED) <= _installed(), reason="emulated plant nodes not installed")
def test_lockstep_roll_moment_sweep_identified_with_orders_auto_gives_the_twins_2_1(launcher, ros_node, tmp_path):
    from ahis_common.topics import action
    from ahis_sysid.experiment_client import run_experiment
    launcher.graph(NEED, "composed", overrides={
        "plant": {"clock_mode": "lockstep", "lockstep_wait_for": "[disturbance_command]"},
        "recorder": {"bag_root": str(tmp_path)}})
    launcher.wait_ready(NEED)

    goal = action("sweep")[1].Goal(kind="stepped_sine", channel="disturbance", frequencies_hz=list(GRID_HZ),
                                   amplitude=15.0, settle_time_s=4.0, settle_cycles=2, record_periods=3,
                                   run_name="auto")    # open loop: no compensator in this graph
    result = run_experiment(ros_node, "sweep", goal, server_timeout_s=NODE_READY_S, stall_timeout_s=NODE_READY_S,
                            ready_timeout_s=NODE_READY_S)
    assert result.state == "done", result.message

    r = subprocess.run([str(REPO / "bin" / "ahis"), "identify", str(tmp_path / "auto"),
                        "--input", "/rig/disturbance_command.roll_moment_nm", "--output", "/sensors/lvdt.roll_angle_rad",
                        "--orders", "auto", "--out", str(tmp_path / "id"), "--json"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert (out["chosen"]["poles"], out["chosen"]["zeros"]) == (2, 1), out["candidates"]
    assert out["model"]["weighted"] and out["chosen"]["chi2_p"] is not None
    header = (tmp_path / "id" / "frf.csv").read_text().splitlines()[0]
    assert "std_magnitude_db" in header and "std_phase_deg" in header
    # within 1 dB of the twin over the measured band (the demo's acceptance)
    f = np.array(GRID_HZ)
    s = 2j * np.pi * f
    fit = np.polyval(out["model"]["num"], s) / np.polyval(out["model"]["den"], s)
    twin = np.polyval(TWIN_NUM, s) / np.polyval(TWIN_DEN, s)
    assert np.max(np.abs(20 * np.log10(np.abs(fit / twin)))) < 1.0
