"""``bin/ahis live`` as a user runs it: URLs printed, page served, Ctrl-C stops it; bad input refused."""
from __future__ import annotations

import os
import select
import signal
import socket
import subprocess
import time
import urllib.request
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
AHIS = REPO / "bin" / "ahis"


@pytest.mark.parametrize("args, message", [
    (["--rate", "/sensors/nope=5"], "unknown topic '/sensors/nope'"),
    (["--rate", "/sensors/lvdt=0"], "must be in (0, 1000]"),
    (["--display-rate", "fast"], "not a number"),
    (["--allow-origin", "evil.example"], "scheme://host"),
    (["--port", "70000"], "must be in [0, 65535]"),
])
def test_bad_options_are_refused_before_anything_starts(args, message):
    res = subprocess.run([str(AHIS), "live", *args], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and message in res.stderr, res.stderr
    assert "live scope page" not in res.stdout


def _read_available(proc: subprocess.Popen, wait_s: float = 0.5) -> str:
    """What the process wrote within ``wait_s``, from the file descriptor, not the text wrapper:
    select() cannot see lines the wrapper buffered."""
    ready, _w, _x = select.select([proc.stdout.fileno()], [], [], wait_s)
    return os.read(proc.stdout.fileno(), 65536).decode(errors="replace") if ready else ""


def read_until(proc: subprocess.Popen, needle: str, timeout_s: float) -> str:
    out = ""
    deadline = time.monotonic() + timeout_s
    while needle not in out:
        assert proc.poll() is None, f"ahis live exited {proc.returncode}: {out}"
        assert time.monotonic() < deadline, f"no {needle!r} within {timeout_s} s: {out}"
        out += _read_available(proc)
    return out


def drain_until_exit(proc: subprocess.Popen, timeout_s: float) -> tuple[int, str]:
    """Exit status and the output until then, read as a terminal would: a pipe nobody reads
    fills up and blocks the writers (this process and the live_view node share it)."""
    out = ""
    deadline = time.monotonic() + timeout_s
    while proc.poll() is None:
        assert time.monotonic() < deadline, f"ahis live still running {timeout_s} s after Ctrl-C: {out}"
        out += _read_available(proc)
    return proc.returncode, out


@pytest.mark.ros
def test_live_prints_its_urls_serves_the_page_and_stops_on_ctrl_c(ros_env):
    proc = subprocess.Popen([str(AHIS), "live", "--port", "0"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env=ros_env, start_new_session=True)
    try:
        out = read_until(proc, "Ctrl-C stops it", 120)
        page = next(line.split(": ", 1)[1].strip() for line in out.splitlines() if "live scope page:" in line)
        assert page.startswith("http://127.0.0.1:") and "ws://127.0.0.1:" in out and "app.foxglove.dev" in out
        with urllib.request.urlopen(page, timeout=10) as resp:
            assert resp.status == 200 and b"live scope" in resp.read()
        proc.send_signal(signal.SIGINT)
        status, after = drain_until_exit(proc, 30)
        assert status == 0, out + after
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)   # its own session: ahis live and the live_view node
            proc.wait()


@pytest.mark.ros
def test_node_reports_a_busy_port_as_a_configuration_error(ros_env, launcher):
    from ahis_bringup.graph import LIVE_VIEW
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        proc = launcher.start("live_view", LIVE_VIEW.argv({"port": port}))
        assert proc.popen.wait(timeout=120) == 2
    assert f"cannot listen on 127.0.0.1:{port}" in proc.output()


@pytest.mark.ros
def test_node_refuses_a_bad_rate_setting_with_the_entry_named(ros_env, launcher):
    from ahis_bringup.graph import LIVE_VIEW
    proc = launcher.start("live_view", LIVE_VIEW.argv({"topic_rates": "/sensors/lvdt=often"}))
    assert proc.popen.wait(timeout=120) == 2
    assert "configuration error" in proc.output() and "'/sensors/lvdt=often'" in proc.output()


@pytest.mark.ros
def test_the_live_views_readers_live_in_its_namespace(ros_env, ros_node, launcher):
    """Its taps node must resolve the streams' relative names where the live view itself runs
    (a graph started with --namespace rig_a publishes /rig_a/rig/adc, not /rig/adc)."""
    from ahis_bringup.graph import LIVE_VIEW
    from harness import wait_until
    from timeouts import NODE_READY_S
    proc = launcher.start("live_view", LIVE_VIEW.argv({"port": 0}, namespace="/rig_a"))
    wait_until(lambda: ("live_view_taps", "/rig_a") in ros_node.get_node_names_and_namespaces() or not proc.alive(),
               NODE_READY_S, what="the live view's taps node")
    assert proc.alive(), proc.output()
    names = ros_node.get_node_names_and_namespaces()
    assert ("live_view", "/rig_a") in names and ("live_view_taps", "/") not in names, names
    proc.send(signal.SIGINT)
    assert proc.popen.wait(timeout=30) == 0, proc.output()
