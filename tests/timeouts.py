"""Every time limit of the graph tests, in one place (seconds).

Limits, not expectations: on a quiet machine each wait ends in a small fraction of its limit.
They are sized for the condition CI runs in — two cores shared with other work (the issue-20
runs had a CPU hog on one core and load averages of 6-12) — where a Python node process takes
5-20 s from exec to its readiness announcement. A limit that is reached fails the test with
what was seen; nothing here is a sleep.
"""
from __future__ import annotations

NODE_READY_S = 120.0
"""A started node process announces readiness (ahis_common.ros.announce_ready): Python and rclpy
start-up, the node's constructor, DDS participant creation. Several nodes start at once and
share the same two cores, so this is per wait, not per node."""

DISCOVERY_S = 60.0
"""A ready node's endpoints (publishers, subscriptions, services) are matched by the probe."""

SERVICE_CALL_S = 30.0
"""One service call to a ready server is answered."""

STOP_GRACE_S = 5.0
"""SIGINT to SIGKILL when the harness stops a process (nodes finalise bags, zero outputs)."""

GHOST_LEAVE_S = 30.0
"""A stopped process's node leaves the probe's graph: immediate for a clean exit, the test
profile's 5 s participant lease (tests/fastdds_profile.xml) after a SIGKILL, plus load."""

DESIGN_CALL_S = 150.0
"""A service call whose server computes first (set_mode with an LQG design from a model)."""

PROCESS_EXIT_S = 60.0
"""A process that ends by itself (the plant after its duration_s) has exited."""

ABSENT_SERVICE_S = 10.0
"""How long a test looks for a server that may legitimately be missing from the graph (the
fuzz test's table lists such services as not tested); all nodes are ready by then, so a
present server is found in well under this."""

ARM_RETRY_S = 20.0
"""A compensator that refuses to arm because its roll readings paused past its watchdog (stale)
is asked again until this long: the separate layout's DDS path lags like that under load. (With
one of the two cores taken by other work, its five 1 kHz processes have answered no reading for
over 30 s on end: a backlog that does not clear; waiting longer does not help.)"""

STOP_SEEN_S = 30.0
"""A plant stop that the safety monitor's trip caused reaches the test's own truth subscription,
which can lag the graph by seconds in the separate layout under load."""
