"""Test helper process: a recorder stand-in whose first answer to /recorder/start comes late.

Serves /recorder/start and /recorder/stop without recording anything. The first start request is
answered only after DELAY_S (argv[1]); every request is answered as the real recorder does
(a repeated start of the bag being recorded succeeds with its path). Prints one line per request,
``start <name> answered after <s> s`` / ``stop``, so a test can count them.
"""
import sys
import time
from pathlib import Path

from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node

from ahis_common.ros import run_node, service_server


class LateRecorder(Node):
    def __init__(self):
        super().__init__("late_recorder")
        self.delay_s = float(sys.argv[1])
        self.starts = 0
        self.recording = ""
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
        response.success, response.bag_path = bool(self.recording), str(Path("/nonexistent") / self.recording)
        response.message = "stopped" if self.recording else "not recording"
        self.recording = ""
        print("stop", flush=True)
        return response


if __name__ == "__main__":
    raise SystemExit(run_node(LateRecorder, executor_factory=lambda: MultiThreadedExecutor(num_threads=2)))
