"""Test helper process: a recorder stand-in whose first answers come late.

Serves /recorder/start and /recorder/stop without recording anything. The first start request is
answered only after START_DELAY_S (argv[1]), the first stop after STOP_DELAY_S (argv[2], default 0);
every request is answered as the real recorder does (a repeated start of the bag being recorded
succeeds with its path; a stop with nothing recording fails and names the last bag closed). Prints
one line per request, ``start <name> answered after <s> s`` / ``stop answered after <s> s``, so a
test can count them, and each stop request's fields.
"""
import sys
import time
from pathlib import Path

from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from ahis_common.ros import PooledExecutor, run_node, service_server


class LateRecorder(Node):
    def __init__(self):
        super().__init__("late_recorder")
        self.delay_s = float(sys.argv[1])
        self.stop_delay_s = float(sys.argv[2]) if len(sys.argv) > 2 else 0.0
        self.starts = self.stops = 0
        self.recording = self.last_closed = ""
        group = ReentrantCallbackGroup()     # the late answer must not hold up the next request
        service_server(self, "record_start", self.on_start, callback_group=group)
        service_server(self, "record_stop", self.on_stop, callback_group=group)

    def on_start(self, request, response):
        self.starts += 1
        delay = self.delay_s if self.starts == 1 else 0.0
        time.sleep(delay)
        if self.recording and self.recording != request.name:
            response.success, response.message = False, f"already recording {self.recording}; stop it first"
        else:
            self.recording = request.name
            response.success, response.message = True, f"recording {request.name}"
        response.bag_path = str(Path("/nonexistent") / self.recording)
        print(f"start {request.name} answered after {delay:g} s", flush=True)
        return response

    def on_stop(self, request, response):
        self.stops += 1
        print(f"stop request until_sequence={request.until_sequence} wait_s={request.wait_s:g}", flush=True)
        delay = self.stop_delay_s if self.stops == 1 else 0.0
        time.sleep(delay)
        if self.recording:
            self.last_closed, self.recording = str(Path("/nonexistent") / self.recording), ""
            response.success, response.message = True, "stopped"
        else:
            response.success, response.message = False, "not recording"
        response.bag_path = self.last_closed
        print(f"stop answered after {delay:g} s", flush=True)
        return response


if __name__ == "__main__":
    raise SystemExit(run_node(LateRecorder, executor_factory=lambda: PooledExecutor(num_threads=2)))
