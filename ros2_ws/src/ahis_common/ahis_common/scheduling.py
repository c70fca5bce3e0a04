"""SCHED_FIFO for the loop's threads and for the safety monitor (Linux; no rclpy).

Priorities, highest first: the loop's thread in the rig-loop container (the plant's tick
thread or the rig bridge's I/O thread: ``tick_priority``, 50 by default), the container's
executor thread (one less), the container's other threads — DDS's — (five less), the safety
monitor's whole process (``scheduling_priority``, 40 by default), then everything else at
normal scheduling. Setting a real-time policy needs
CAP_SYS_NICE (root, or ``setcap``); without it the callers warn and run at normal scheduling.

A real-time policy is inherited by every thread and process started afterwards (SCHED_RESET_ON_FORK
would stop that for threads too, and DDS starts threads later), so only a process's own ``main``
may set it for the whole process: a node built beside others (a test, a container) must not.
"""
from __future__ import annotations

import os
import sys
import threading

PRIORITY_BOUNDS = (0, 99)
"""A priority parameter's range: 0 is normal scheduling, 1..99 a SCHED_FIFO priority."""

LOOP_GIL_SWITCH_INTERVAL_S = 5e-5
"""Python's GIL switch interval in a process whose loop thread shares the GIL with its executor's
thread (the plant's realtime tick, the rig bridge's I/O thread): a woken tick thread waits for
the GIL until the executor's callback drops it, at most this long after asking.

Python's default (5 ms) would hold the tick back by five periods. Measured on the composed loop
(``ahis bench loop --seconds 20``, 2026-12-25, slowed machine, in alternation), tick period error
p99 / max, medians: 2e-4 330 µs / 3.4 ms (7 runs); 5e-5 170 µs / 5.7 ms (13 runs); 2e-5 117 µs /
8.7 ms (9 runs); 1e-5 239 µs / 87 ms (3 runs: there the hand-overs themselves stall the tick).
0 missed ticks and 0 bag gaps in every run. 5e-5 halves the p99 and stays well off that cliff.
``benchmarks/wakeup_floor.py`` shows the mechanism without ROS."""


def quick_gil_handover() -> None:
    """Set :data:`LOOP_GIL_SWITCH_INTERVAL_S` for this process (its loop's tick owner calls it)."""
    sys.setswitchinterval(LOOP_GIL_SWITCH_INTERVAL_S)


def fifo_thread(priority: int, tid: int | None = None) -> None:
    """SCHED_FIFO at ``priority`` for thread ``tid`` (default: the calling thread). Raises OSError."""
    os.sched_setscheduler(threading.get_native_id() if tid is None else tid, os.SCHED_FIFO,
                          os.sched_param(priority))


def fifo_process(priority: int, keep_realtime: bool = False) -> list[int]:
    """SCHED_FIFO at ``priority`` for every thread of this process now (DDS's receive threads
    included: they were started before any node code runs); threads started later inherit it
    from their creator. ``keep_realtime``: threads already at a real-time policy keep theirs.
    Returns the thread ids changed; raises OSError when the first is refused."""
    changed = []
    for tid in _thread_ids():
        try:
            if keep_realtime and os.sched_getscheduler(tid) != os.SCHED_OTHER:
                continue
            fifo_thread(priority, tid)
        except ProcessLookupError:
            continue          # the thread ended meanwhile
        changed.append(tid)
    return changed


def policy(tid: int | None = None) -> tuple[int, int]:
    """(scheduling policy, priority) of thread ``tid`` (default: the calling thread)."""
    tid = threading.get_native_id() if tid is None else tid
    return os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority


def one_cpu_for_teardown() -> int:
    """Move every thread of this process to one CPU at normal scheduling; returns that CPU.

    For the DDS teardown at the end of a process: deleting the Fast DDS participant (rclpy's
    last ``destroy_node``, or the participant factory at exit) first waits until no discovery
    callback is running, and in the Fast DDS 2.14 of these wheels that wait does not block:
    it spins, taking and releasing the participant's listener mutex, which the callback's
    thread needs once more to finish (eProsima/Fast-DDS#6513). With that thread woken on the
    other CPU the spinner takes the mutex back first nearly every time, for seconds (the
    process then needs SIGKILL after SIGINT). On one CPU the woken thread preempts the
    spinner right at the release and finishes. A SCHED_FIFO spinner would never be preempted
    by a normal-priority DDS thread, hence normal scheduling for every thread.
    """
    cpu = min(os.sched_getaffinity(0))
    for tid in _thread_ids():
        try:
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
            os.sched_setaffinity(tid, {cpu})
        except OSError:
            continue          # the thread ended meanwhile; a refusal must not stop the teardown
    return cpu


def _thread_ids() -> list[int]:
    """This process's thread ids now."""
    return sorted(int(name) for name in os.listdir("/proc/self/task"))
