"""Test helper process: answers /compensator/set_mode, accepting only known modes."""
from rclpy.node import Node

from ahis_common.ros import run_node, service_server


class ModeServer(Node):
    def __init__(self):
        super().__init__("mode_server")
        self.mode = "passive"
        service_server(self, "set_mode", self.on_set_mode)

    def on_set_mode(self, request, response):
        if request.mode not in ("passive", "lqg", "pid", "integral"):
            response.success = False
            response.message = f"unknown mode {request.mode!r}"
        else:
            self.mode = request.mode
            response.success = True
            response.message = f"mode set to {self.mode}"
        response.mode = self.mode
        return response


if __name__ == "__main__":
    raise SystemExit(run_node(ModeServer))
