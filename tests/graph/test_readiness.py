"""Readiness announcements: what the graph tests wait for instead of a name in discovery."""
from __future__ import annotations

import os
import signal
import time

import pytest
import rclpy

from ahis_bringup.graphcheck import node_names
from conftest import HELPERS
from harness import NodeNotReady, readiness_of
from timeouts import GHOST_LEAVE_S

pytestmark = pytest.mark.ros


def test_a_node_announces_its_name_pid_and_the_token_it_was_started_with(launcher, ros_node):
    proc = launcher.python("talker", HELPERS / "talker.py")
    launcher.wait_ready(["talker"])
    started = launcher.started[-1]
    mine = [a for a in readiness_of(ros_node).seen if a.pid == proc.pid]
    assert [(a.node, a.token) for a in mine] == [("/talker", started.token)]
    assert mine[0].started_ns <= time.time_ns()


def test_a_wait_that_gives_up_names_the_node_what_it_saw_and_its_log(launcher, ros_node):
    launcher.python("quiet", HELPERS / "silent_node.py", "quiet")
    with pytest.raises(NodeNotReady) as err:
        launcher.wait_ready(["quiet"], timeout_s=8.0)
    text = str(err.value)
    assert "no readiness announcement from ['quiet']" in text
    assert "quiet: process quiet pid" in text and "alive" in text
    assert "quiet: up, announcing nothing" in text          # the process's log tail


def test_a_process_that_exits_before_announcing_fails_the_wait_at_once(launcher, ros_node):
    launcher.start("crasher", ["python3", "-c", "import sys; print('bad configuration'); sys.exit(3)"])
    t0 = time.monotonic()
    with pytest.raises(NodeNotReady) as err:
        launcher.wait_ready(["crasher"], timeout_s=60.0)
    assert time.monotonic() - t0 < 30.0                     # not the whole limit
    assert "exited with 3" in str(err.value) and "bad configuration" in str(err.value)


def test_a_killed_nodes_ghost_cannot_satisfy_the_wait_for_its_successor(launcher, ros_node):
    first = launcher.python("talker", HELPERS / "talker.py")
    launcher.wait_ready(["talker"])
    os.kill(first.pid, signal.SIGKILL)
    first.popen.wait()
    # same node name, a new process that never announces: the ghost's latched announcement
    # (and its name, still in the graph for the lease) must not count for it
    launcher.python("talker", HELPERS / "silent_node.py", "talker")
    with pytest.raises(NodeNotReady) as err:
        launcher.wait_ready(["talker"], timeout_s=8.0)
    assert f"pid {first.pid}" in str(err.value)              # the ghost is reported as seen


def test_a_sigkilled_participant_leaves_the_graph_within_the_test_profiles_lease(launcher, ros_node):
    proc = launcher.python("talker", HELPERS / "talker.py")
    launcher.wait_ready(["talker"])
    os.kill(proc.pid, signal.SIGKILL)
    proc.popen.wait()
    t0 = time.monotonic()
    while "talker" in node_names(ros_node) and time.monotonic() - t0 < GHOST_LEAVE_S:
        rclpy.spin_once(ros_node, timeout_sec=0.1)
    # Fast DDS's default lease is 20 s; tests/fastdds_profile.xml sets 5 s. 15 s tells the two
    # apart with 10 s of slack for a loaded machine.
    assert time.monotonic() - t0 < 15.0, "the killed node's name stayed: is the test DDS profile applied?"
