"""Test harness: real node processes in an isolated ROS domain, always torn down.

- ``isolated_env`` leases a domain id no other run on this machine holds (and that nobody
  used in the last two minutes), keeps discovery on localhost, and points Fast DDS at the
  tests' profile (``fastdds_profile.xml``: a 5 s participant lease, so a SIGKILLed process's
  ghost leaves the graph within seconds, not the default 20 s).
- ``ReadinessTracker`` collects the readiness announcements (``ahis_common.ros.announce_ready``)
  that nodes publish, latched, on the ``node_ready`` topic.
- ``Launcher`` starts processes (installed node executables or scripts) with that environment
  and a token of their own, captures each one's output to a log file, waits until the nodes
  of the processes IT started say they are ready (node name + PID + token: a ghost of an
  earlier process cannot answer for them), and stops them all (SIGINT, then SIGKILL after a
  grace period) however the test ends.
"""
from __future__ import annotations

import os
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Sequence

from ahis_bringup.domain import lease_domain
from ahis_bringup.graph import NodeSpec, graph, processes
from ahis_bringup.procs import ManagedProcess, start_process, stop_all
from timeouts import ARM_RETRY_S, NODE_READY_S, SERVICE_CALL_S, STOP_GRACE_S

FASTDDS_PROFILE = Path(__file__).with_name("fastdds_profile.xml")
LOG_TAIL_CHARS = 4000


class NodeNotReady(AssertionError):
    """A started node did not announce readiness in time (or its process exited first)."""


@dataclass
class Started:
    """One process the launcher started, with the nodes it is expected to announce."""

    proc: ManagedProcess
    token: str
    nodes: tuple[str, ...]
    ready: set[str] = field(default_factory=set)


class ReadinessTracker:
    """Every readiness announcement seen on the probe node (it collects while the probe spins)."""

    def __init__(self, node) -> None:
        from ahis_common.ros import subscription
        self.node = node
        self.seen: list = []                 # ahis_common.ros.ReadyAnnouncement, arrival order
        self.malformed: list[str] = []
        self._sub = subscription(node, "node_ready", self._on_message)

    def _on_message(self, msg) -> None:
        from ahis_common.ros import ReadyAnnouncement
        try:
            self.seen.append(ReadyAnnouncement.from_msg(msg))
        except ValueError as exc:
            self.malformed.append(str(exc))

    def announced(self, node_name: str, pid: int, token: str) -> bool:
        return any(a.node.lstrip("/") == node_name and a.pid == pid and a.token == token for a in self.seen)

    def others_for(self, node_name: str, pid: int, token: str) -> list[str]:
        """Announcements under this name from other processes (ghosts, or an earlier start)."""
        return [f"pid {a.pid} token {a.token[:8]}" for a in self.seen
                if a.node.lstrip("/") == node_name and (a.pid, a.token) != (pid, token)]

    def spin_once(self, timeout_s: float = 0.05) -> None:
        import rclpy
        rclpy.spin_once(self.node, timeout_sec=timeout_s)


def readiness_of(node) -> ReadinessTracker:
    """The tracker of a probe node, created on first use (kept on the node)."""
    tracker = getattr(node, "_ahis_readiness", None)
    if tracker is None:
        tracker = ReadinessTracker(node)
        node._ahis_readiness = tracker
    return tracker


class Launcher:
    def __init__(self, log_dir: Path, env: dict[str, str], probe: Callable[[], object] | None = None):
        """``probe``: returns the test process's rclpy node (called on the first ``wait_ready``)."""
        self.log_dir = log_dir
        self.env = env
        self.procs: list[ManagedProcess] = []
        self.started: list[Started] = []
        self._probe = probe

    def start(self, name: str, argv: Sequence[str], nodes: Iterable[str] | None = None) -> ManagedProcess:
        """Start ``argv`` as process ``name``; ``nodes``: the node names it hosts (default: ``name``)."""
        from ahis_common.ros import PROCESS_TOKEN_ENV
        token = uuid.uuid4().hex
        proc = start_process(name, argv, self.log_dir, env={**self.env, PROCESS_TOKEN_ENV: token})
        self.procs.append(proc)
        self.started.append(Started(proc, token, tuple(nodes) if nodes is not None else (name,)))
        return proc

    def python(self, name: str, script: Path, *args: str) -> ManagedProcess:
        return self.start(name, [sys.executable, str(script), *args])

    def node(self, spec: NodeSpec | str, params_file: Path | None = None, **params: object) -> ManagedProcess:
        """Start a node of the emulated graph by name (or spec), with parameter overrides and a
        ``ros__parameters`` file (``--params-file``, as ``ros2 run`` and launch files pass it)."""
        if isinstance(spec, str):
            spec = next(s for s in graph("emulated") if s.name == spec)
        extra = ["--params-file", str(params_file)] if params_file is not None else []
        return self.start(spec.name, [*spec.argv(params), *extra])

    def wait_ready(self, names: Iterable[str] | None = None, timeout_s: float = NODE_READY_S) -> None:
        """Wait until every named node (default: every node started so far) announced readiness.

        A name refers to the latest process this launcher started that hosts it. Raises
        :class:`NodeNotReady` naming the node, what was seen (announcements under its name from
        other processes, whether the name is in the graph) and the tail of its process's log;
        at once if that process exited.
        """
        if self._probe is None:
            raise RuntimeError("this Launcher has no probe node to watch readiness with")
        tracker = readiness_of(self._probe())
        pending: dict[str, Started] = {}
        for name in (names if names is not None else [n for s in self.started for n in s.nodes]):
            owner = next((s for s in reversed(self.started) if name in s.nodes), None)
            if owner is None:
                raise ValueError(f"node {name!r} was not started by this launcher "
                                 f"(started: {[n for s in self.started for n in s.nodes]})")
            pending[name] = owner
        t0 = time.monotonic()
        while True:
            for name, owner in list(pending.items()):
                if name in owner.ready or tracker.announced(name, owner.proc.pid, owner.token):
                    owner.ready.add(name)
                    del pending[name]
            if not pending:
                return
            dead = [(n, s) for n, s in pending.items() if not s.proc.alive()]
            if dead:
                raise NodeNotReady(self._not_ready_report(tracker, dict(dead), time.monotonic() - t0, exited=True))
            if time.monotonic() - t0 > timeout_s:
                raise NodeNotReady(self._not_ready_report(tracker, pending, timeout_s, exited=False))
            tracker.spin_once(0.05)

    def _not_ready_report(self, tracker: ReadinessTracker, pending: dict[str, Started], waited_s: float,
                          exited: bool) -> str:
        from ahis_bringup.graphcheck import node_names
        in_graph = node_names(tracker.node)
        ready = sorted(n for s in self.started for n in s.ready)
        lines = [f"{'process exited before' if exited else 'no'} readiness announcement from "
                 f"{sorted(pending)} after {waited_s:.1f} s (ready: {ready})"]
        for name, owner in pending.items():
            p = owner.proc
            state = "alive" if p.alive() else f"exited with {p.popen.returncode}"
            others = tracker.others_for(name, p.pid, owner.token)
            lines.append(f"- {name}: process {p.name} pid {p.pid} token {owner.token[:8]} {state}; "
                         f"name {'IS' if name in in_graph else 'is not'} in the graph; "
                         f"announcements under this name from other processes: {others or 'none'}")
        if tracker.malformed:
            lines.append(f"malformed announcements: {tracker.malformed}")
        for owner in {id(s): s for s in pending.values()}.values():
            lines.append(f"----- log tail of {owner.proc.name} ({owner.proc.log_path}) -----\n"
                         f"{owner.proc.output()[-LOG_TAIL_CHARS:]}")
        return "\n".join(lines)

    def graph(self, names: Sequence[str], layout: str = "separate", graph_name: str = "emulated",
              overrides: dict[str, dict[str, object]] | None = None,
              own_process: tuple[str, ...] = (), namespace: str = "/",
              params_files: tuple[Path, ...] = ()) -> dict[str, ManagedProcess]:
        """Start the nodes ``names`` of a graph in ``layout`` (ahis_bringup.graph.processes), in ROS
        ``namespace``, with the graph's ``params_files`` (as ``ahis up --params-file``).

        Returns node name (``ns/name`` in a namespace) → its process; in the composed layout the
        loop's nodes share one (but those in ``own_process``).
        """
        specs = tuple(s for s in graph(graph_name) if s.name in names)
        out: dict[str, ManagedProcess] = {}
        for ps in processes(specs, layout, overrides or {}, own_process, namespace, params_files):
            proc = self.start(ps.name, ps.argv, nodes=ps.nodes)
            out.update({n: proc for n in ps.nodes})
        return out

    def stop_all(self, grace_s: float = STOP_GRACE_S) -> None:
        stop_all(self.procs, grace_s=grace_s)

    def logs(self) -> str:
        parts = []
        for p in self.procs:
            parts.append(f"----- {p.name} (pid {p.pid}, exit {p.popen.returncode}) -----\n"
                         f"{p.output()[-LOG_TAIL_CHARS:]}")
        return "\n".join(parts)


SHUTDOWN_FAULTS = ("Traceback", "context is invalid", "Failed to publish", "Unable to convert call argument",
                   "error while closing", "InvalidHandle", "ExternalShutdownException")
"""Log text of a node torn down under its own callbacks or threads (rclpy's context shut down
before the node's close() ran): none of it may appear in a cleanly stopped node's log."""


def shutdown_faults(log_text: str) -> list[str]:
    """The lines of a process's log that hold one of :data:`SHUTDOWN_FAULTS`."""
    return [line.strip() for line in log_text.splitlines() if any(f in line for f in SHUTDOWN_FAULTS)]


def wait_until(predicate: Callable[[], bool], timeout_s: float, spin: Callable[[], None] | None = None,
               what: str | Callable[[], str] = "condition") -> None:
    """Poll ``predicate`` until true; TimeoutError naming ``what`` (a callable: called then, so the
    message can say what was last seen)."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout_s} s waiting for {what() if callable(what) else what}")
        if spin is not None:
            spin()
        else:
            time.sleep(0.01)


RETRIED_REFUSALS = ("stale", "no safety status")
"""Refusals that a moment ends, so the call is made again: a compensator that has not had a
roll reading for its watchdog time refuses as stale (on a loaded machine the loop's readings
pause like that: the separate layout's DDS path; a lockstep plant waiting for a slow reader's
acknowledgement), and one that has not yet heard the safety monitor refuses to arm or excite
(discovery between two processes started together can take a second or more)."""


def call_until_answered(ros_node, key: str, request):
    """Call the service ``key`` until it accepts or refuses for a reason not in RETRIED_REFUSALS,
    for up to ARM_RETRY_S; its last answer."""
    from ahis_common.ros import call_service
    answer = {}

    def answered() -> bool:
        answer["r"] = call_service(ros_node, key, request, timeout_s=SERVICE_CALL_S)
        return answer["r"].success or not any(r in answer["r"].message for r in RETRIED_REFUSALS)
    wait_until(answered, ARM_RETRY_S, lambda: time.sleep(0.2),
               lambda: f"{key} answered other than {' or '.join(RETRIED_REFUSALS)} (its last answer: {answer['r'].message})")
    return answer["r"]


def arm_compensator(ros_node):
    """Arm the compensator (:func:`call_until_answered`); its answer."""
    from ahis_common.topics import service
    return call_until_answered(ros_node, "arm", service("arm")[1].Request(data=True))


def isolated_env(profile: Path | None = None) -> tuple[dict[str, str], object]:
    """Environment of a freshly leased ROS domain; also applied to this process's os.environ
    (the probe node and in-process CLI calls join the same domain with the same profile).
    ``profile``: a Fast DDS profile instead of the tests' (benchmarks compare them side by side)."""
    lease = lease_domain()
    profile_file = str((profile or FASTDDS_PROFILE).resolve())
    settings = {
        "ROS_DOMAIN_ID": str(lease.domain_id),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "PYTHONUNBUFFERED": "1",
        # both names: Fast DDS 2.x reads FASTRTPS_*, later versions FASTDDS_*
        "FASTDDS_DEFAULT_PROFILES_FILE": profile_file,
        "FASTRTPS_DEFAULT_PROFILES_FILE": profile_file,
    }
    os.environ.update(settings)
    return {**os.environ, **settings}, lease
