"""Test helper process: a node that exercises ahis_common.ros.run_node's shutdown order.

- a tick thread publishes AdcFrame on /rig/adc back to back (as the plant's real-time tick
  thread does), a 100 Hz timer publishes too;
- ``wind_down()`` waits for five more timer callbacks (the executor must still spin);
- ``close()`` stops the tick thread, then publishes one last AdcFrame with frame_id "closed"
  and ``lvdt_left_v`` = the timer callbacks seen during the wind-down; it prints those and
  how many objects the collector had frozen (``gc.get_freeze_count``) while the node spun.

Arguments: ``--slow-start`` sleeps 3 s in the constructor after printing "building";
``--stop-after N`` asks for its own shutdown (``request_shutdown``) after N timer callbacks;
``--hang-in-close S`` makes ``close()`` sleep S seconds first (a teardown that hangs);
``--stream-fails-after N`` reads its own /rig/adc through ``PolledStreams``, whose callback
raises at the N-th frame (a node's stream thread that fails); ``--events`` spins it with
rclpy's EventsExecutor (``ahis_common.ros.events_executor``, as the real-time container).
"""
import gc
import sys
import threading
import time

from rclpy.node import Node

from rclpy.executors import SingleThreadedExecutor

from ahis_common.ros import PolledStreams, events_executor, publisher, request_shutdown, run_node, use_fast_heartbeats
from ahis_common.topics import topic


class StoppingNode(Node):
    def __init__(self, slow_start: bool, stop_after: int, hang_in_close_s: float = 0.0,
                 stream_fails_after: int = 0) -> None:
        super().__init__("stopping_node")
        if slow_start:
            print("building", flush=True)
            time.sleep(3.0)
        self.pub = publisher(self, "adc")
        self.msg = topic("adc").msg_class()
        self.stop_after = stop_after
        self.hang_in_close_s = hang_in_close_s
        self.timer_calls = 0
        self.frozen_while_spinning = 0
        self.winding_down_from: int | None = None
        self.create_timer(0.01, self.on_timer)
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self.thread = threading.Thread(target=self.tick, daemon=True)
        self.thread.start()
        self.streams = None
        if stream_fails_after:
            frames = []

            def on_frame(msg) -> None:
                frames.append(msg.sequence)
                if len(frames) == stream_fails_after:
                    raise RuntimeError(f"frame {len(frames)} refused (test)")

            self.streams = PolledStreams(self, 0.01)
            self.streams.subscribe("adc", on_frame)
            self.streams.start()

    def tick(self) -> None:
        seq = 0
        while not self._stop.is_set():
            with self._lock:
                self.msg.sequence = seq
                self.pub.publish(self.msg)
            seq += 1
            time.sleep(0.0005)

    def on_timer(self) -> None:
        self.timer_calls += 1
        self.frozen_while_spinning = gc.get_freeze_count()
        if self.stop_after and self.timer_calls == self.stop_after:
            request_shutdown(self, "done")

    def wind_down(self):
        self.winding_down_from = self.timer_calls
        return lambda: self.timer_calls >= self.winding_down_from + 5

    def close(self) -> None:
        time.sleep(self.hang_in_close_s)
        if self.streams is not None:
            self.streams.close()
        self._stop.set()
        self.thread.join(timeout=2.0)
        with self._lock:
            self.msg.header.frame_id = "closed"
            self.msg.lvdt_left_v = float(self.timer_calls - (self.winding_down_from or self.timer_calls))
            self.pub.publish(self.msg)
        print(f"closed: {self.msg.lvdt_left_v:g} timer callbacks during the wind-down; "
              f"{self.frozen_while_spinning} objects frozen while spinning", flush=True)


if __name__ == "__main__":
    argv = sys.argv[1:]
    stop_after = int(argv[argv.index("--stop-after") + 1]) if "--stop-after" in argv else 0
    hang_s = float(argv[argv.index("--hang-in-close") + 1]) if "--hang-in-close" in argv else 0.0
    fails_after = int(argv[argv.index("--stream-fails-after") + 1]) if "--stream-fails-after" in argv else 0
    # the frame close() publishes must reach a reader that dropped it (a loaded machine): at Fast
    # DDS's 3 s heartbeat the resend comes after run_node's linger has destroyed the writer
    use_fast_heartbeats()
    executor = events_executor if "--events" in argv else SingleThreadedExecutor
    raise SystemExit(run_node(lambda: StoppingNode("--slow-start" in argv, stop_after, hang_s, fails_after),
                              executor_factory=executor))
