"""The browser scope in headless Chromium while a short sweep runs on the emulated graph.

``bin/ahis up --live`` starts the whole emulated graph (lockstep) with the live
view in a leased domain; the test arms the LQG compensator, starts a two-step
roll-moment sweep, opens the page in Debian's Chromium (driven over its DevTools
protocol, tests/helpers/chromium_cdp.py), waits until every trace is drawn over
most of the time window, checks the page's own counters (samples per channel,
no decode error, the sweep's progress shown), saves a screenshot and the page's
PNG export; a trip fraction set on the running safety monitor moves the page's trip lines. ``AHIS_UPDATE_DOCS_IMG=1`` copies the screenshot to docs/img/.
"""
from __future__ import annotations

import base64
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ahis_common.ros import call_service, subscription, wait_for
from ahis_common.topics import service, topic

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "helpers"))
from chromium_cdp import Chromium, chromium_path  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.solo,
              pytest.mark.skipif(chromium_path() is None, reason="chromium not installed (.ci/run installs it)")]
REPO = Path(__file__).resolve().parents[2]
AHIS = REPO / "bin" / "ahis"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def ahis(args, env, timeout=300):
    return subprocess.run([str(AHIS), *args], capture_output=True, text=True, env=env, timeout=timeout)


def test_scope_page_draws_a_running_sweep_in_headless_chromium(ros_env, ros_node, tmp_path):
    from std_srvs.srv import SetBool, Trigger
    env = dict(ros_env, AHIS_RUN_DIR=str(tmp_path / "run"))
    env.pop("AHIS_DOMAIN_ID", None)
    # polls at 5x the display rate: the composed lockstep graph runs faster than the default polls' 2x
    up = ahis(["up", "--live", "--clock", "lockstep", "--timeout", "120", "-p", "live_view.port=0",
               "-p", "live_view.poll_rate_hz=500.0",
               "-p", "safety_monitor.stale_timeout_s=5.0",     # the demo's lockstep timeout (limits unchanged)
               "-p", f"recorder.bag_root={tmp_path / 'bags'}"], env)
    browser = None
    try:
        assert up.returncode == 0, up.stdout + up.stderr
        assert "live scope page: http://127.0.0.1:" in up.stdout and "Foxglove:" in up.stdout, up.stdout
        urls = json.loads((tmp_path / "run" / "live_view.json").read_text())

        # closed loop: streams flowing, a start-up trip (sensors later than the plant) reset, LQG armed
        counts = {"lvdt": 0}
        subscription(ros_node, "lvdt", lambda _m: counts.__setitem__("lvdt", counts["lvdt"] + 1), drain=1000)
        safety: list = []
        subscription(ros_node, "safety_status", safety.append)
        assert wait_for(lambda: counts["lvdt"] > 200, 120, node=ros_node), "no LVDT stream"
        if safety and safety[-1].tripped:
            assert call_service(ros_node, "safety_reset", Trigger.Request()).success
        assert wait_for(lambda: call_service(ros_node, "arm", SetBool.Request(data=True)).success, 90,
                        node=ros_node, poll_s=0.5), "compensator refused to arm"
        req = service("sweep_start")[1].Request(frequencies_hz=[1.6, 2.3], amplitude=60.0, settle_time_s=2.0,
                                                settle_cycles=2, record_periods=6, controller_mode="lqg",
                                                controller_preset="moderate", run_name="live_scope")
        resp = None
        deadline = time.monotonic() + 90
        while resp is None or (not resp.accepted and time.monotonic() < deadline):
            resp = call_service(ros_node, "sweep_start", req, timeout_s=30)
            if not resp.accepted:
                time.sleep(0.5)
        assert resp.accepted, resp.message

        browser = Chromium(urls["page"], width=1400, height=900)
        # the default 10 s window filled with samples (lockstep: emulated seconds, however fast the machine)
        browser.wait_for("window.ahisScope && ahisScope.tracesDrawn >= 7 && ahisScope.spanS >= 9", 300)
        page = browser.evaluate("JSON.stringify({samples: ahisScope.samples, per: ahisScope.perTopic, span: ahisScope.spanS,"
                                " errors: ahisScope.decodeErrors, drawn: ahisScope.tracesDrawn,"
                                " count: document.getElementById('sample-count').dataset.count,"
                                " sweep: document.getElementById('sweep').textContent,"
                                " safety: document.getElementById('safety').textContent,"
                                " controller: document.getElementById('controller').textContent})")
        page = json.loads(page)
        for key in ("lvdt", "pressure", "motor_command", "disturbance_command", "controller_status", "safety_status"):
            assert page["per"].get(topic(key).name, 0) > 0, (key, page)
        # 10 s of emulated time on lvdt: at most the 100 Hz display rate's 1000 samples; fewer when the
        # composed lockstep graph runs faster than poll_rate_hz / display rate x real time (the display
        # channel thins, a known limit of the polled readers); the exact display rate is
        # test_live_view_graph's subject
        assert 300 <= page["per"][topic("lvdt").name] <= 1010
        assert 0 < int(page["count"]) <= page["samples"]        # the shown counter is updated once per frame
        assert page["errors"] == 0, "every message decoded from its advertised schema"
        assert "live_scope" in page["sweep"] and "step" in page["sweep"], page["sweep"]
        assert "ARMED" in page["controller"], page["controller"]
        shot = browser.screenshot(tmp_path / "live_scope.png")
        # still drawn after the screenshot: the window follows the streams' sample time, which a
        # status message stamped on the wall clock (ControllerStatus in lockstep) must not move
        assert browser.evaluate("ahisScope.tracesDrawn") >= 7
        assert shot.read_bytes().startswith(PNG_MAGIC) and shot.stat().st_size > 50_000
        exported = browser.evaluate("ahisScope.snapshotPng()")
        assert exported.startswith("data:image/png;base64,")
        assert base64.b64decode(exported.split(",", 1)[1]).startswith(PNG_MAGIC)
        if os.environ.get("AHIS_UPDATE_DOCS_IMG") == "1":
            shutil.copy(shot, REPO / "docs" / "img" / "live_scope.png")

        # the trip lines follow the monitor's trip fraction, set at run time (as `ros2 param set` does)
        from rclpy.parameter import Parameter
        from rclpy.parameter_client import AsyncParameterClient
        installed = browser.evaluate("ahisScope.cfg.trip_fraction")
        client = AsyncParameterClient(ros_node, "safety_monitor")
        assert client.wait_for_services(timeout_sec=30)
        future = client.set_parameters([Parameter("trip_fraction", value=0.95)])
        assert wait_for(future.done, 30, node=ros_node) and future.result().results[0].successful
        browser.wait_for("Math.abs(ahisScope.cfg.trip_fraction - 0.95) < 1e-9", 30)
        lines = json.loads(browser.evaluate("JSON.stringify(ahisScope.cfg.differential_pressure_bar)"))
        assert installed != 0.95 and lines["trip"] == pytest.approx(0.95 * lines["limit"], rel=1e-12)
    finally:
        if browser is not None:
            browser.close()
        ahis(["down"], env, timeout=60)
        state = tmp_path / "run" / "graph.json"
        if state.exists():           # never leave a graph in the session's domain
            for p in json.loads(state.read_text())["processes"]:
                try:
                    os.killpg(p["pid"], 9)
                except (ProcessLookupError, PermissionError):
                    pass
