"""rig_loop: the composed layout's container — the 1 kHz loop's nodes in one process.

Command line (what :func:`ahis_bringup.graph.processes` writes)::

    rig_loop [--ros-args <global args>] \\
        --node ahis_lqg.nodes.compensator:CompensatorNode --ros-args -r __node:=compensator -p ... \\
        --node ahis_plant_sim.nodes.plant:PlantNode --ros-args -r __node:=plant -p ...

Each ``--node`` section builds one rclpy node from ``module:Class`` with that section's
arguments only (``cli_args``, ``use_global_arguments=False``), so every node keeps its own
name, params file and ``-p`` overrides exactly as its own process would. The nodes share
one context and the in-process bus (``ahis_common.ros.run_container``): the tick owner,
built last, runs plant → sensors → compensator → plant in its own publish calls.
"""
from __future__ import annotations

import importlib
import sys
from typing import Callable, Sequence

from ahis_bringup.graph import NODE_FLAG

EXECUTOR_ENV = "AHIS_LOOP_EXECUTOR"
"""``events`` (the real-time default) or ``single``: the real-time container's executor.

In real time the executor thread (services, parameters, timers, the safety status) shares the
GIL with the tick thread, and rclpy's SingleThreadedExecutor rebuilds its wait set over every
entity of the five nodes in Python at each wake-up: ~20 % of a core, idle. rclpy's C++
EventsExecutor dispatches without that: 3 % of a core, and the armed loop's tick period error
p99 437 → 181 µs, reading → command latency p99 501 → 293 µs (``ahis bench loop --seconds 20``,
5 alternating runs each, 2026-12-24). In lockstep the executor drives the plant's ticks
(zero-period timers) and stays the SingleThreadedExecutor: under the EventsExecutor those
timers starved the services (the sweep's call to /roll_actuator/set_profile went unanswered
for 5 s in 2 of 2 ``ahis bench lockstep`` runs, 2026-12-25)."""


class ContainerUsageError(ValueError):
    pass


def split_sections(argv: Sequence[str]) -> tuple[list[str], list[tuple[str, list[str]]]]:
    """(the container's own arguments, [(module:Class, node cli_args), ...]) of ``argv`` (no argv[0])."""
    own: list[str] = []
    sections: list[tuple[str, list[str]]] = []
    current: list[str] | None = None
    i = 0
    while i < len(argv):
        arg = argv[i]
        if arg == NODE_FLAG:
            if i + 1 >= len(argv) or ":" not in argv[i + 1]:
                raise ContainerUsageError(f"{NODE_FLAG} needs module:Class, got "
                                          f"{argv[i + 1] if i + 1 < len(argv) else 'nothing'!r}")
            current = []
            sections.append((argv[i + 1], current))
            i += 2
            continue
        (own if current is None else current).append(arg)
        i += 1
    if not sections:
        raise ContainerUsageError(f"no nodes given (expected {NODE_FLAG} module:Class --ros-args ...)")
    return own, sections


def node_factory(component: str, cli_args: list[str]) -> Callable[[], object]:
    module, _, cls = component.partition(":")
    try:
        node_class = getattr(importlib.import_module(module), cls)
    except (ImportError, AttributeError) as exc:
        raise ContainerUsageError(f"cannot load node {component!r}: {exc}") from None
    from ahis_common.ros_parameters import node_arguments

    def build():
        with node_arguments(cli_args):
            return node_class(cli_args=list(cli_args), use_global_arguments=False)
    return build


def main(argv: list[str] | None = None) -> int:
    from rclpy.executors import SingleThreadedExecutor

    from ahis_common.ros import (executor_from_env, run_container, use_asynchronous_writes, use_fast_heartbeats,
                                 use_loopback_udp)
    argv = list(sys.argv if argv is None else argv)
    try:
        own, sections = split_sections(argv[1:])
        factories = [node_factory(c, a) for c, a in sections]
    except ContainerUsageError as exc:
        print(f"rig_loop: {exc}", file=sys.stderr, flush=True)
        return 2
    from ahis_plant_sim.nodes.plant import lockstep_requested
    executor = SingleThreadedExecutor
    try:   # the environment's choices, each refused with its variable and value
        if any(c.endswith(":PlantNode") and lockstep_requested(a) for c, a in sections):
            use_fast_heartbeats()   # the plant's lockstep back-pressure covers every writer in here
        else:
            executor = executor_from_env(EXECUTOR_ENV)
            use_asynchronous_writes()   # the tick thread does not send to the outside readers itself
        use_loopback_udp()      # a reader joining must not stall the tick (its docstring says how)
    except ValueError as exc:
        print(f"rig_loop: {exc}", file=sys.stderr, flush=True)
        return 2
    return run_container(factories, args=[argv[0], *own], executor_factory=executor)


if __name__ == "__main__":
    raise SystemExit(main())
