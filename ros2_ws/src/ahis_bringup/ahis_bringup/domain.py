"""Pick a ROS domain id no other run on this machine holds (tests, parallel CI).

A lock file per id under the temp directory, held with ``flock`` for as long
as the returned handle lives; ids 120-230 (Fast DDS port arithmetic allows
0-232). Interactive use keeps to the low ids (0, the project's default 42, the
ones people pick by hand), so a test never shares a domain with a graph someone
started manually.

A domain that was leased or released in the last ``rest_s`` seconds is taken only when no
other is free: a process killed in it may still be in its peers' graphs until its DDS lease
runs out, and the next run should not start among those ghosts.
"""
from __future__ import annotations

import fcntl
import os
import random
import tempfile
import time
from pathlib import Path


class DomainLease:
    def __init__(self, domain_id: int, handle):
        self.domain_id = domain_id
        self._handle = handle

    def release(self) -> None:
        if self._handle is not None:
            os.utime(self._handle.name)   # the rest period of lease_domain starts now
            fcntl.flock(self._handle, fcntl.LOCK_UN)
            self._handle.close()
            self._handle = None


def lease_domain(low: int = 120, high: int = 230, exclude: tuple[int, ...] = (),
                 rest_s: float = 120.0) -> DomainLease:
    """Lock a free domain id in ``low..high``, preferring one unused for ``rest_s`` seconds."""
    ids = [i for i in range(low, high + 1) if i not in exclude]
    random.Random(os.getpid() ^ time.monotonic_ns()).shuffle(ids)
    lock_dir = Path(tempfile.gettempdir()) / "ahis-domains"
    lock_dir.mkdir(exist_ok=True)
    now = time.time()

    def rested(domain_id: int) -> bool:
        try:
            return now - (lock_dir / f"{domain_id}.lock").stat().st_mtime >= rest_s
        except FileNotFoundError:
            return True

    for domain_id in sorted(ids, key=lambda i: not rested(i)):   # stable: rested ones first, shuffled
        handle = open(lock_dir / f"{domain_id}.lock", "a")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        os.utime(handle.name)
        return DomainLease(domain_id, handle)
    raise RuntimeError(f"every ROS domain id {low}-{high} is held by another run")
