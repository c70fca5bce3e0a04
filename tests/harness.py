"""Test harness: real node processes in an isolated ROS domain, always torn down.

- ``RosTestEnv`` leases a domain id no other run on this machine holds, keeps
  discovery on localhost, and owns one rclpy node in the test process for
  probing the graph.
- ``Launcher`` starts processes (installed node executables or scripts) with
  that environment, captures each one's output to a log file, and stops them
  all (SIGINT, then SIGKILL after a grace period) however the test ends.
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Callable, Sequence

from ahis_bringup.domain import lease_domain
from ahis_bringup.graph import NodeSpec, graph
from ahis_bringup.procs import ManagedProcess, start_process, stop_all


class Launcher:
    def __init__(self, log_dir: Path, env: dict[str, str]):
        self.log_dir = log_dir
        self.env = env
        self.procs: list[ManagedProcess] = []

    def start(self, name: str, argv: Sequence[str]) -> ManagedProcess:
        proc = start_process(name, argv, self.log_dir, env=self.env)
        self.procs.append(proc)
        return proc

    def python(self, name: str, script: Path, *args: str) -> ManagedProcess:
        return self.start(name, [sys.executable, str(script), *args])

    def node(self, spec: NodeSpec | str, **params: object) -> ManagedProcess:
        """Start a node of the emulated graph by name (or spec), with parameter overrides."""
        if isinstance(spec, str):
            spec = next(s for s in graph("emulated") if s.name == spec)
        return self.start(spec.name, spec.argv(params))

    def stop_all(self, grace_s: float = 5.0) -> None:
        stop_all(self.procs, grace_s=grace_s)

    def logs(self) -> str:
        parts = []
        for p in self.procs:
            parts.append(f"----- {p.name} (pid {p.pid}, exit {p.popen.returncode}) -----\n{p.output()[-4000:]}")
        return "\n".join(parts)


def wait_until(predicate: Callable[[], bool], timeout_s: float, spin: Callable[[], None] | None = None,
               what: str = "condition") -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout_s} s waiting for {what}")
        if spin is not None:
            spin()
        else:
            time.sleep(0.01)


def isolated_env() -> tuple[dict[str, str], object]:
    lease = lease_domain()
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(lease.domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    os.environ["ROS_DOMAIN_ID"] = env["ROS_DOMAIN_ID"]
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return env, lease
