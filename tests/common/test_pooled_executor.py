"""ahis_common.ros.PooledExecutor: rclpy's MultiThreadedExecutor without its busy wait.

Real rclpy nodes in two contexts of this process (the writer's stands in for another process).
What the sweep manager needs of it: each callback's task goes to the thread pool once (rclpy
7.1's MultiThreadedExecutor hands the same task out again on every pass of its wait loop until
a pool thread starts it: thousands of times a second, benchmarks/multithreaded_executor_spin.py),
every callback still runs, a callback that blocks leaves the others running, and a callback's
exception still ends the spin.
"""
from __future__ import annotations

import threading
import time

import pytest

pytestmark = pytest.mark.ros

PUBLISH_PERIOD_S = 0.02


@pytest.fixture
def probe(two_contexts):
    """(reader node, its PooledExecutor with two threads, a started writer thread, stop event)."""
    import rclpy
    from std_msgs.msg import String
    from ahis_common.ros import PooledExecutor
    reader_ctx, writer_ctx = two_contexts
    reader = rclpy.create_node("pooled_reader", context=reader_ctx)
    writer = rclpy.create_node("pooled_writer", context=writer_ctx)
    executor = PooledExecutor(num_threads=2, context=reader_ctx)
    executor.add_node(reader)
    pub = writer.create_publisher(String, "pooled_probe", 10)
    stop = threading.Event()

    def write() -> None:
        while not stop.wait(PUBLISH_PERIOD_S):
            pub.publish(String(data="probe"))
    threading.Thread(target=write, daemon=True).start()
    yield reader, executor, pub, stop
    stop.set()
    executor.shutdown(timeout_sec=1.0)
    reader.destroy_node()
    writer.destroy_node()


def _subscribe(reader, callback):
    from rclpy.callback_groups import ReentrantCallbackGroup
    from std_msgs.msg import String
    group = ReentrantCallbackGroup()   # as the sweep manager's: callbacks may run side by side
    reader.create_subscription(String, "pooled_probe", callback, 10, callback_group=group)
    return group


def _wait_matched(pub, timeout_s: float = 15.0) -> None:
    deadline = time.monotonic() + timeout_s
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.02)
    assert pub.get_subscription_count() == 1, "the reader never matched the writer"


def _spin_in_thread(executor) -> tuple[threading.Thread, list]:
    raised: list = []

    def spin() -> None:
        try:
            executor.spin()
        except Exception as exc:  # noqa: BLE001 - the test looks at it
            raised.append(exc)
    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    return thread, raised


def test_each_callback_task_goes_to_the_pool_once(probe):
    reader, executor, pub, stop = probe
    calls = {"message": 0, "timer": 0}
    group = _subscribe(reader, lambda _m: calls.__setitem__("message", calls["message"] + 1))
    reader.create_timer(0.05, lambda: calls.__setitem__("timer", calls["timer"] + 1), callback_group=group)
    submits = [0]
    submit = executor._executor.submit

    def counted(*args, **kwargs):
        submits[0] += 1
        return submit(*args, **kwargs)
    executor._executor.submit = counted
    _wait_matched(pub)
    thread, raised = _spin_in_thread(executor)
    time.sleep(1.5)
    stop.set()                      # no more messages; the timer goes on until the executor stops
    executor.shutdown(timeout_sec=2.0)
    thread.join(timeout=5.0)
    assert not raised
    handled = calls["message"] + calls["timer"]
    assert calls["message"] >= 10 and calls["timer"] >= 5, calls   # 75 and 30 due in 1.5 s: it ran them
    # one submission per callback; at most 2 more, for tasks in the pool or a take that found
    # its message already gone when the executor stopped (the stock executor: thousands more)
    assert handled <= submits[0] <= handled + 2, (submits[0], calls)


def test_a_callback_that_blocks_leaves_the_others_running(probe):
    reader, executor, pub, _stop = probe
    during: list[int] = []
    release, blocking = threading.Event(), threading.Event()
    received = [0]
    group = _subscribe(reader, lambda _m: received.__setitem__(0, received[0] + 1))

    def block_once() -> None:
        if blocking.is_set():
            return
        blocking.set()
        start = received[0]
        release.wait(5.0)            # one of the two pool threads held, as by a sweep's run
        during.append(received[0] - start)
    timer = reader.create_timer(0.05, block_once, callback_group=group)
    _wait_matched(pub)
    thread, raised = _spin_in_thread(executor)
    assert blocking.wait(10.0), "the timer never ran"
    time.sleep(1.0)
    release.set()
    deadline = time.monotonic() + 5.0
    while not during and time.monotonic() < deadline:
        time.sleep(0.01)
    timer.cancel()
    executor.shutdown(timeout_sec=2.0)
    thread.join(timeout=5.0)
    assert not raised
    assert during and during[0] >= 10, f"messages handled while a callback blocked for 1 s: {during}"   # 50 sent


def test_a_callback_exception_ends_the_spin(probe):
    reader, executor, _pub, _stop = probe

    def fail() -> None:
        raise ValueError("the callback failed")
    reader.create_timer(0.05, fail)
    thread, raised = _spin_in_thread(executor)
    thread.join(timeout=10.0)
    assert not thread.is_alive(), "the spin went on after the callback raised"
    assert len(raised) == 1 and isinstance(raised[0], ValueError) and "the callback failed" in str(raised[0])
