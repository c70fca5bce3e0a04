"""Run rig nodes as OS processes and always stop them (used by ``ahis up`` and the tests).

Pure Python (no rclpy): a node is started from its installed console script
(``install/<pkg>/lib/<pkg>/<exe>``, what ``ros2 run`` would run) in its own
session, with its output captured to a log file. Stopping sends SIGINT (the ROS
way: nodes finalise bags, zero outputs), waits a grace period, then SIGKILLs
the whole process group.
"""
from __future__ import annotations

import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

from ahis_common.paths import executable_path, install_dir, project_root, share_dir  # noqa: F401 - re-exported for callers of procs


@dataclass
class ManagedProcess:
    """One started process and its captured output."""

    name: str
    popen: subprocess.Popen
    log_path: Path
    _log_file: object = field(default=None, repr=False)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def alive(self) -> bool:
        return self.popen.poll() is None

    def output(self) -> str:
        try:
            return self.log_path.read_text(errors="replace")
        except OSError:
            return ""

    def send(self, sig: int) -> None:
        if self.alive():
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass

    def stop(self, grace_s: float = 5.0, interrupt: bool = True) -> int | None:
        """SIGINT (unless ``interrupt`` is false: already sent), wait up to ``grace_s``, then
        SIGKILL the process group. Returns the exit code."""
        if interrupt:
            self.send(signal.SIGINT)
        try:
            self.popen.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            pass
        kill_group(self.pid)
        try:
            self.popen.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            pass
        if self._log_file is not None:
            self._log_file.close()  # type: ignore[attr-defined]
            self._log_file = None
        return self.popen.returncode


def kill_group(pid: int) -> None:
    try:
        os.killpg(pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def start_process(name: str, argv: Sequence[str], log_dir: Path,
                  env: Mapping[str, str] | None = None, cwd: Path | None = None) -> ManagedProcess:
    """Start ``argv`` in a new session with stdout+stderr to ``log_dir/name.log``."""
    log_dir.mkdir(parents=True, exist_ok=True)
    log_path = log_dir / f"{name}.log"
    log_file = open(log_path, "ab", buffering=0)
    popen = subprocess.Popen(
        list(argv), stdout=log_file, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
        env=dict(env) if env is not None else None, cwd=cwd, start_new_session=True)
    return ManagedProcess(name, popen, log_path, log_file)


def stop_all(procs: Sequence[ManagedProcess], grace_s: float = 5.0) -> None:
    """Stop processes in reverse start order; all get one SIGINT first, then the waits."""
    for p in reversed(procs):
        p.send(signal.SIGINT)
    deadline = time.monotonic() + grace_s
    for p in reversed(procs):
        remaining = max(0.1, deadline - time.monotonic())
        p.stop(grace_s=remaining, interrupt=False)
