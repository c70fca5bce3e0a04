"""``bin/ahis monitor`` as a user runs it: one frame with --once, and live in a real terminal (tmux)."""
from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest
import rclpy

from ahis_common import limits as L
from ahis_common.ros import publisher
from ahis_common.topics import topic

pytestmark = [pytest.mark.ros, pytest.mark.solo]

REPO = Path(__file__).resolve().parents[2]
AHIS = REPO / "bin" / "ahis"


def cli_env(ros_env) -> dict[str, str]:
    env = dict(ros_env)
    env.pop("AHIS_DOMAIN_ID", None)   # the leased ROS_DOMAIN_ID must win
    return env


def test_monitor_once_prints_one_frame_with_the_safety_state_and_every_limit(launcher, ros_node, ros_env):
    launcher.node("safety_monitor")
    launcher.wait_ready(["safety_monitor"])
    res = subprocess.run([str(AHIS), "monitor", "--once", "--wait", "4", "--width", "110"],
                         capture_output=True, text=True, env=cli_env(ros_env), timeout=120)
    assert res.returncode == 0, res.stderr
    assert "SAFETY  ok (not tripped)" in res.stdout, res.stdout
    for lim in L.LIMITS:
        assert lim.name[:22] in res.stdout


@pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux not installed")
def test_monitor_renders_live_in_a_tmux_terminal_during_a_sweep(launcher, ros_node, ros_env, tmp_path):
    launcher.node("safety_monitor")
    launcher.wait_ready(["safety_monitor"])
    sock = f"ahis-safety-test-{os.getpid()}"
    env = cli_env(ros_env)
    tmux = ["tmux", "-L", sock]
    cmd = f"{AHIS} monitor --rate 4 --duration 60 --width 110"
    subprocess.run(tmux + ["new-session", "-d", "-s", "mon", "-x", "120", "-y", "30", cmd], check=True, env=env)
    progress = publisher(ros_node, "sweep_progress")
    try:
        deadline = time.monotonic() + 90
        screen = ""
        while time.monotonic() < deadline:
            progress.publish(topic("sweep_progress").msg_class(
                run_name="fake_sweep", state="recording", step_index=2, step_count=10, frequency_hz=2.3,
                percent=25.0, kind="stepped_sine", channel="disturbance"))
            rclpy.spin_once(ros_node, timeout_sec=0.2)
            screen = subprocess.run(tmux + ["capture-pane", "-p", "-t", "mon"], capture_output=True,
                                    text=True).stdout
            if "recording" in screen and "SAFETY  ok" in screen:
                break
        assert "AHIS rig monitor" in screen and "LIMITS" in screen, screen
        assert "fake_sweep recording step 3/10" in screen and "SAFETY  ok" in screen, screen
    finally:
        ros_node.destroy_publisher(progress)
        subprocess.run(tmux + ["kill-server"], capture_output=True)
