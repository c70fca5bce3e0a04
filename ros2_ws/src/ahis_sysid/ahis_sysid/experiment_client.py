"""Run an experiment action (``Sweep``, ``DropTest``; ahis_common.topics.ACTIONS) from a client node.

What ``ahis sweep start --wait``, ``ahis drop-test --wait`` and ``ahis demo`` share: send the
goal, hand each feedback's SweepProgress to the caller, return the action's result. A run that
makes no experiment-time progress for ``stall_timeout_s`` is cancelled and reported; Ctrl-C
cancels the run, waits until the sweep manager has closed its bag, and re-raises. A goal refused
as ``NOT_READY`` (a graph still starting) is sent again for up to ``ready_timeout_s``.
"""
from __future__ import annotations

import time
from typing import Callable, Optional

import rclpy
from rclpy.action import ActionClient
from rclpy.node import Node

from ahis_common.topics import action, relative

CANCEL_WAIT_S = 60.0
"""How long a cancelled run may take to zero its excitation and close its bag."""

NOT_READY = "not ready: "
"""How the sweep manager begins the reason of a refusal that waiting cures: it has seen no clock-source frames
yet (a graph that is still starting). A missing node's service is not one: the manager already
waits its ``service_timeout_s`` for discovery."""


def not_ready(message: str) -> bool:
    """Whether a refusal (action result or StartSweep response) is one that waiting cures."""
    return message.partition(": ")[2].startswith(NOT_READY)   # "refused: not ready: ..."


class ExperimentError(RuntimeError):
    """The experiment could not be run or followed (server missing, goal lost, no progress)."""


def _spin_until(node: Node, future, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not future.done():
        if time.monotonic() > deadline:
            raise ExperimentError(f"{what}: no answer within {timeout_s:g} s")
        rclpy.spin_once(node, timeout_sec=0.05)


def run_experiment(node: Node, key: str, goal, on_feedback: Optional[Callable] = None,
                   server_timeout_s: float = 15.0, stall_timeout_s: float = 120.0, ready_timeout_s: float = 0.0):
    """Run the ``key`` action (``sweep`` or ``drop_test``) with ``goal``; returns its Result.

    ``on_feedback(progress)`` gets every feedback's SweepProgress. Refused, aborted and cancelled
    runs come back as results (``result.state``, ``result.message``); ExperimentError is raised
    only when the run cannot be followed. A goal refused as not ready (:func:`not_ready`) is sent
    again, every 0.5 s, until ``ready_timeout_s`` has passed (0: once).
    """
    deadline = time.monotonic() + ready_timeout_s
    while True:
        result = _run_once(node, key, goal, on_feedback, server_timeout_s, stall_timeout_s)
        if result.state != "refused" or not not_ready(result.message) or time.monotonic() > deadline:
            return result
        pause = time.monotonic() + 0.5
        while time.monotonic() < pause:
            rclpy.spin_once(node, timeout_sec=0.05)


def _run_once(node: Node, key: str, goal, on_feedback: Optional[Callable], server_timeout_s: float,
              stall_timeout_s: float):
    name, action_type = action(key)
    client = ActionClient(node, action_type, relative(name))
    try:
        if not client.wait_for_server(timeout_sec=server_timeout_s):
            raise ExperimentError(f"action {name} is not available within {server_timeout_s:g} s "
                                  "(is the sweep manager running?)")
        seen = {"elapsed": -1.0, "at": time.monotonic()}

        def feedback(msg) -> None:
            p = msg.feedback.progress
            if p.elapsed_s != seen["elapsed"]:
                seen["elapsed"], seen["at"] = p.elapsed_s, time.monotonic()
            if on_feedback is not None:
                on_feedback(p)

        sent = client.send_goal_async(goal, feedback_callback=feedback)
        _spin_until(node, sent, server_timeout_s, f"goal to {name}")
        handle = sent.result()
        if not handle.accepted:
            raise ExperimentError(f"{name} rejected the goal")
        result = handle.get_result_async()
        try:
            while not result.done():
                rclpy.spin_once(node, timeout_sec=0.1)
                if time.monotonic() - seen["at"] > stall_timeout_s:
                    _spin_until(node, handle.cancel_goal_async(), server_timeout_s, f"cancel of {name}")
                    _spin_until(node, result, CANCEL_WAIT_S, f"result of the cancelled {name}")
                    raise ExperimentError(f"{name}: no experiment-time progress for {stall_timeout_s:g} s "
                                          f"(plant stalled?); cancelled: {result.result().result.message}")
        except KeyboardInterrupt:
            _spin_until(node, handle.cancel_goal_async(), server_timeout_s, f"cancel of {name}")
            _spin_until(node, result, CANCEL_WAIT_S, f"result of the cancelled {name}")
            raise
        return result.result().result
    finally:
        client.destroy()
