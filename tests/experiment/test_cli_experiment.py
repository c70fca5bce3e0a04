"""`ahis sweep start --wait`, `sweep status`, `sweep stop`, `drop-test` against running nodes."""
from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from ahis_bringup.graphcheck import wait_for_subscribers
from ahis_common.topics import service

from conftest import HELPERS
from timeouts import DISCOVERY_S

pytestmark = pytest.mark.ros
AHIS = Path(__file__).resolve().parents[2] / "bin" / "ahis"


def run(env, *args, timeout=240):
    return subprocess.run([str(AHIS), *map(str, args)], capture_output=True, text=True, env=env, timeout=timeout)


def test_sweep_start_wait_shows_progress_then_the_bag_path(launcher, ros_node, ros_env, tmp_path):
    env = dict(ros_env)
    env.pop("AHIS_DOMAIN_ID", None)
    launcher.python("fake_roll_rig", HELPERS / "fake_roll_rig.py")
    launcher.node("recorder", bag_root=str(tmp_path))
    launcher.node("sweep_manager")
    launcher.wait_ready(["fake_roll_rig", "recorder", "sweep_manager"])
    assert wait_for_subscribers(ros_node, "/rig/adc", count=2, timeout_s=DISCOVERY_S)   # recorder + sweep manager

    idle_stop = run(env, "sweep", "stop")
    assert idle_stop.returncode == 1 and "no experiment is running" in idle_stop.stderr
    bad = run(env, "sweep", "start", "--start", "3", "--stop", "1")
    assert bad.returncode == 1 and "above start_hz" in bad.stderr

    res = run(env, "sweep", "start", "--freqs", "4,8", "--settle-time", "0.2", "--settle-cycles", "1",
              "--periods", "2", "--name", "cli1", "--wait")
    assert res.returncode == 0, res.stdout + res.stderr
    assert res.stdout.strip().splitlines()[-1] == str(tmp_path / "cli1")
    assert "100.0%" in res.stderr and "step 2/2" in res.stderr

    st = run(env, "sweep", "status")
    assert st.returncode == 0 and "state:    done" in st.stdout and "cli1" in st.stdout
    info = run(env, "bag", "info", tmp_path / "cli1")
    assert info.returncode == 0 and "steps (2, stepped_sine on disturbance" in info.stdout

    drop = run(env, "drop-test", "--hold-time", "0.3", "--record-time", "0.4", "--name", "drop1", "--wait")
    assert drop.returncode == 0, drop.stderr
    assert drop.stdout.strip().splitlines()[-1] == str(tmp_path / "drop1")
