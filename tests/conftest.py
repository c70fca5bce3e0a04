"""Shared fixtures. ROS fixtures start rclpy only when a test asks for them."""
from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from harness import Launcher, isolated_env, readiness_of  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
HELPERS = Path(__file__).parent / "helpers"


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    if not SHARED.is_dir():
        pytest.skip(f"shared reference folder not found at {SHARED}")
    return SHARED


@pytest.fixture(scope="session")
def shared_runs() -> dict:
    """Results of deterministic runs that several tests compare against (bag paths, by name), made by
    the first test that needs one (see tests/bridge/test_bridge_whole_graph.py:fake_device_sweep)."""
    return {}


@pytest.fixture(scope="module")
def ros_env():
    """Environment of an isolated ROS domain, leased afresh for each test module.

    Per module, not per session: whatever a module's processes leave behind (a SIGKILLed
    participant, a name in a peer's graph cache) cannot reach the next module's waits.
    """
    env, lease = isolated_env()
    yield env
    lease.release()


@pytest.fixture(scope="module")
def ros_node(ros_env):
    """An rclpy node in the test process, on the module's domain, for probing the graph.

    It also collects readiness announcements (``harness.readiness_of``) whenever it spins.
    """
    import rclpy
    rclpy.init(args=[], domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("pytest_probe")
    readiness_of(node)   # subscribe now: announcements arrive while the test spins the probe
    yield node
    node.destroy_node()
    rclpy.try_shutdown()   # a fresh default context for the next module's rclpy.init


def pytest_collection_modifyitems(config, items) -> None:
    """Files that hold a slow test run first (otherwise in collection order): on bin/test's two
    workers the long modules then start at once and the short ones fill in behind them, rather
    than one long module running alone at the end of the phase."""
    slow_files = {item.nodeid.split("::")[0] for item in items if item.get_closest_marker("slow")}
    items.sort(key=lambda item: item.nodeid.split("::")[0] not in slow_files)


_config = None


def pytest_configure(config) -> None:
    global _config
    _config = config
    # A run started as a background job (`.ci/run &`, `setsid ... &`) inherits SIGINT ignored, and
    # so would every process the tests start: a Python CLI (ahis live, ahis demo) then ignores the
    # Ctrl-C the tests send it. The tests play a terminal's foreground job, whose SIGINT is default.
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def pytest_runtest_logreport(report) -> None:
    """Append the id of every test that is rerun to $AHIS_TEST_REPORT_DIR/reruns.txt (.ci/run
    prints them); in the controlling process only when running on pytest-xdist workers."""
    report_dir = os.environ.get("AHIS_TEST_REPORT_DIR")
    if report.outcome != "rerun" or not report_dir or hasattr(_config, "workerinput"):
        return
    with open(Path(report_dir) / "reruns.txt", "a") as f:
        f.write(f"{report.nodeid}\n")
    # the failure that caused the rerun: pytest prints only the rerun's outcome, and a rerun that
    # passes would otherwise hide why the first try failed
    with open(Path(report_dir) / "rerun_failures.txt", "a") as f:
        f.write(f"===== {report.nodeid} ({report.when})\n{report.longreprtext}\n")


@pytest.hookimpl(tryfirst=True, hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, f"rep_{rep.when}", rep)


@pytest.fixture
def launcher(request, ros_env, tmp_path):
    """Start real processes in the isolated domain; all are stopped at teardown.

    ``launcher.wait_ready(...)`` waits for the started nodes' readiness announcements on the
    module's probe node. When the test fails, every process's captured output is printed.
    """
    launch = Launcher(tmp_path / "logs", ros_env, probe=lambda: request.getfixturevalue("ros_node"))
    yield launch
    launch.stop_all()
    rep = getattr(request.node, "rep_call", None)
    if rep is not None and rep.failed:
        print(launch.logs())
