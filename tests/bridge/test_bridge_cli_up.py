"""``bin/ahis up --graph real`` with the fake device: the bridge comes up in place of the plant."""
from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from ahis_bringup.procs import executable_path
from harness import wait_until

pytestmark = [pytest.mark.ros, pytest.mark.solo]

REPO = Path(__file__).resolve().parents[2]
AHIS = REPO / "bin" / "ahis"


def run(args, env, timeout=240):
    return subprocess.run([str(AHIS), *args], capture_output=True, text=True, env=env, timeout=timeout)


def test_up_graph_real_runs_the_bridge_on_the_fake_device_tty(launcher, ros_env, tmp_path):
    link = tmp_path / "rig_tty"
    launcher.start("fake_device", [str(executable_path("ahis_rig_bridge", "fake_device")), "--link", str(link)])
    wait_until(link.exists, 60, what="fake device's pty link")
    env = dict(ros_env, AHIS_RUN_DIR=str(tmp_path / "run"))
    env.pop("AHIS_DOMAIN_ID", None)
    up = run(["up", "--graph", "real", "-p", f"rig_bridge.device={link}", "--timeout", "90"], env)
    try:
        assert up.returncode == 0, up.stdout + up.stderr
        st = run(["status", "--json"], env)
        status = json.loads(st.stdout)
        started = {n for p in status["processes"] for n in p["nodes"]}   # a container hosts several
        assert "rig_bridge" in started and "plant" not in started
        assert "rig_bridge" in status["nodes"]
        assert ["/rig/adc", "ahis_msgs/msg/AdcFrame"] in status["topics"]
        log = Path(next(p["log"] for p in status["processes"] if "rig_bridge" in p["nodes"]))
        wait_until(lambda: "frames flowing" in log.read_text(), 60, what="the bridge's 'frames flowing' log line")
        assert str(link) in log.read_text()
    finally:
        down = run(["down"], env)
    assert down.returncode == 0 and "stopped" in down.stdout
