"""ahis_common.scheduling: a whole process to SCHED_FIFO, its existing threads and later ones."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

# In a child process: the test process itself must not become real-time.
CHILD = """
import json, os, subprocess, sys, threading
from ahis_common import scheduling
gate = threading.Event()
early = threading.Thread(target=gate.wait); early.start()
try:
    changed = scheduling.fifo_process(3)
except PermissionError as exc:
    print(json.dumps({"refused": str(exc)})); raise SystemExit(0)
late = threading.Thread(target=gate.wait); late.start()
tids = sorted(int(t) for t in os.listdir("/proc/self/task"))
grandchild = subprocess.run([sys.executable, "-c", "import os; print(os.sched_getscheduler(0))"],
                            capture_output=True, text=True, check=True).stdout.strip()
print(json.dumps({"changed": changed, "early": early.native_id, "late": late.native_id,
                  "policies": {t: scheduling.policy(t) for t in tids}, "grandchild": int(grandchild)}))
gate.set()
"""


def _child_result(code: str) -> dict:
    """What ``code``, run in a new Python process, prints as JSON; a skip where SCHED_FIFO is refused."""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    result = json.loads(out.stdout)
    if "refused" in result:
        pytest.skip(f"SCHED_FIFO refused here: {result['refused']}")
    return result


def test_fifo_process_covers_the_threads_that_exist_and_what_is_started_later():
    result = _child_result(CHILD)
    policies = {int(t): tuple(p) for t, p in result["policies"].items()}
    assert result["early"] in result["changed"] and result["late"] not in result["changed"]
    assert policies[result["late"]] == policies[result["early"]] == (os.SCHED_FIFO, 3)
    assert set(policies.values()) == {(os.SCHED_FIFO, 3)}
    # so is a process it starts: why only a process's own main may call it (the safety monitor's)
    assert result["grandchild"] == os.SCHED_FIFO


KEEP_CHILD = """
import json, threading
from ahis_common import scheduling
gate = threading.Event()
def tick():
    scheduling.fifo_thread(5)
    ready.set(); gate.wait()
ready = threading.Event()
loop = threading.Thread(target=tick); loop.start(); ready.wait()
other = threading.Thread(target=gate.wait); other.start()
try:
    scheduling.fifo_process(2, keep_realtime=True)   # the container's DDS threads, under its loop thread
except PermissionError as exc:
    print(json.dumps({"refused": str(exc)})); raise SystemExit(0)
print(json.dumps({"loop": scheduling.policy(loop.native_id), "other": scheduling.policy(other.native_id),
                  "main": scheduling.policy()}))
gate.set()
"""


def test_fifo_process_can_leave_the_real_time_threads_at_their_own_priority():
    result = _child_result(KEEP_CHILD)
    assert tuple(result["loop"]) == (os.SCHED_FIFO, 5)
    assert tuple(result["other"]) == tuple(result["main"]) == (os.SCHED_FIFO, 2)


TEARDOWN_CHILD = """
import json, os, threading
from ahis_common import scheduling
gate = threading.Event()
workers = [threading.Thread(target=gate.wait) for _ in range(3)]
for w in workers:
    w.start()
try:
    scheduling.fifo_process(3)     # as the safety monitor runs, or the composed loop's threads
except PermissionError:
    pass
cpu = scheduling.one_cpu_for_teardown()
tids = sorted(int(t) for t in os.listdir("/proc/self/task"))
print(json.dumps({"cpu": cpu, "threads": {t: [sorted(os.sched_getaffinity(t)), scheduling.policy(t)] for t in tids}}))
gate.set()
"""


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs two CPUs to show the move to one")
def test_teardown_puts_every_thread_on_one_cpu_at_normal_scheduling():
    out = subprocess.run([sys.executable, "-c", TEARDOWN_CHILD], capture_output=True, text=True, timeout=60,
                         check=True)
    result = json.loads(out.stdout)
    threads = result["threads"]
    assert len(threads) >= 4                  # the main thread and the three workers
    assert result["cpu"] in os.sched_getaffinity(0)
    for tid, (cpus, policy) in threads.items():
        assert cpus == [result["cpu"]], tid
        assert tuple(policy) == (os.SCHED_OTHER, 0), tid
