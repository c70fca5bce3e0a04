"""ahis_common.ros.run_node's shutdown order, on a helper node process (tests/helpers/stopping_node.py).

SIGINT, SIGTERM, or the node's own ``request_shutdown``: the spin ends while rclpy's context
is still valid, ``wind_down()`` runs with the executor still spinning, then ``close()`` stops
the node's publishing thread and still publishes; exit status 0, nothing in the log of a
node torn down under its own thread (``harness.SHUTDOWN_FAULTS``). A teardown that hangs
writes every thread's stack to the log (``ahis_common.ros.HUNG_STOP_S``); one that does not,
nothing.
"""
from __future__ import annotations

import re
import signal

import pytest
import rclpy

from ahis_common.ros import HUNG_STOP_S, subscription
from conftest import HELPERS
from harness import shutdown_faults, wait_until
from timeouts import DISCOVERY_S, NODE_READY_S, PROCESS_EXIT_S

pytestmark = pytest.mark.ros

STACK_DUMP = "most recent call first"
"""faulthandler's header line of each thread's stack."""


def _spin(node) -> None:
    rclpy.spin_once(node, timeout_sec=0.02)


def _final_frame(ros_node, frames: list, proc) -> object:
    wait_until(lambda: not proc.alive(), PROCESS_EXIT_S, lambda: _spin(ros_node), "the helper to exit")
    wait_until(lambda: frames and frames[-1].header.frame_id == "closed", DISCOVERY_S, lambda: _spin(ros_node),
               "the frame close() publishes")
    return frames[-1]


@pytest.mark.parametrize("sig, executor", [(signal.SIGINT, "single"), (signal.SIGTERM, "single"),
                                           (signal.SIGINT, "events")],
                         ids=["SIGINT", "SIGTERM", "SIGINT-EventsExecutor"])
def test_a_signal_winds_down_spinning_then_closes_with_the_context_still_valid(launcher, ros_node, sig, executor):
    """The EventsExecutor (the real-time container's) takes no guard condition to be woken by
    the stop request: its spin loop must still see it, wind down with timers running, close."""
    frames: list = []
    sub = subscription(ros_node, "adc", frames.append, drain=5000)
    try:
        proc = launcher.python("stopping_node", HELPERS / "stopping_node.py",
                               *(["--events"] if executor == "events" else []))
        launcher.wait_ready(["stopping_node"], timeout_s=NODE_READY_S)
        wait_until(lambda: len(frames) > 100, DISCOVERY_S, lambda: _spin(ros_node), "frames from the tick thread")
        proc.send(sig)
        last = _final_frame(ros_node, frames, proc)
    finally:
        ros_node.destroy_subscription(sub)
    log = proc.output()
    assert proc.popen.returncode == 0, log
    assert not shutdown_faults(log), log
    assert f"{sig.name}: stopping" in log
    assert STACK_DUMP not in log, log
    assert last.lvdt_left_v >= 5, "the timer did not run during the wind-down"
    # what was built before spinning is out of the collector's walks (a full collection holds the GIL)
    frozen = int(re.search(r"(\d+) objects frozen while spinning", log).group(1))
    assert frozen > 1000, log


def test_a_signal_while_the_node_is_being_built_ends_the_run_cleanly_once_built(launcher, ros_node):
    proc = launcher.python("stopping_node", HELPERS / "stopping_node.py", "--slow-start")
    wait_until(lambda: "building" in proc.output(), NODE_READY_S, what="the helper's constructor")
    proc.send(signal.SIGTERM)
    wait_until(lambda: not proc.alive(), PROCESS_EXIT_S, lambda: _spin(ros_node), "the helper to exit")
    log = proc.output()
    assert proc.popen.returncode == 0 and not shutdown_faults(log), log
    assert "SIGTERM: stopping" in log and "closed:" in log    # built, spun down, closed: not killed


def test_a_node_that_asks_for_its_own_shutdown_is_closed_like_on_a_signal(launcher, ros_node):
    frames: list = []
    sub = subscription(ros_node, "adc", frames.append, drain=5000)
    try:
        proc = launcher.python("stopping_node", HELPERS / "stopping_node.py", "--stop-after", "500")
        launcher.wait_ready(["stopping_node"], timeout_s=NODE_READY_S)
        last = _final_frame(ros_node, frames, proc)
    finally:
        ros_node.destroy_subscription(sub)
    log = proc.output()
    assert proc.popen.returncode == 0 and not shutdown_faults(log), log
    assert "done: stopping" in log
    assert last.lvdt_left_v >= 5


def test_a_stream_thread_that_fails_stops_the_process_with_exit_status_1_and_says_why(launcher, ros_node):
    """A node must not run on without a stream it judges (the safety monitor): PolledStreams
    logs the exception, and the process shuts down as on a signal, closing, but exits 1."""
    proc = launcher.python("stopping_node", HELPERS / "stopping_node.py", "--stream-fails-after", "50")
    wait_until(lambda: not proc.alive(), NODE_READY_S + PROCESS_EXIT_S, lambda: _spin(ros_node), "the helper to exit")
    log = proc.output()
    assert proc.popen.returncode == 1, log
    assert "stopping_node-streams failed, stopping the process" in log and "frame 50 refused (test)" in log, log
    assert "Traceback" in log, "the log says where it failed"
    teardown = log[log.index("): stopping"):]
    assert "closed:" in teardown and not shutdown_faults(teardown), log     # closed as on a signal


def test_a_teardown_that_hangs_writes_where_it_hangs_to_the_log(launcher, ros_node):
    hang_s = HUNG_STOP_S + 1.5     # past the dump, well inside PROCESS_EXIT_S
    proc = launcher.python("stopping_node", HELPERS / "stopping_node.py", "--hang-in-close", str(hang_s))
    launcher.wait_ready(["stopping_node"], timeout_s=NODE_READY_S)
    proc.send(signal.SIGINT)
    wait_until(lambda: not proc.alive(), PROCESS_EXIT_S, lambda: _spin(ros_node), "the helper to exit")
    log = proc.output()
    assert proc.popen.returncode == 0, log        # it did end: the dump does not kill
    dump = log[log.index(STACK_DUMP):] if STACK_DUMP in log else ""
    assert re.search(r"stopping_node\.py.* in close", dump), f"no stack through close() in the log:\n{log[-3000:]}"
    assert "closed:" in log
