"""roll_actuator: the roll-disturbance actuator's command generator.

On every AdcFrame k it publishes DisturbanceCommand k with the active profile's value at
experiment time t = k·Ts (time comes from the frame stream, so it runs the same in both
clock modes). /roll_actuator/set_profile (SetProfile.srv, N·m) validates a request with
ahis_plant_sim.core.profiles; a refused request changes nothing and answers why.
"""
from __future__ import annotations

from rclpy.node import Node

from ahis_common.limits import MAX_ROLL_MOMENT_NM
from ahis_common.paramfile import Field
from ahis_common.ros import publisher, run_loop_node, service_server, subscription
from ahis_common.topics import TICK_PERIOD_S
from ahis_plant_sim.core.profiles import NO_PROFILE, Profile, ProfileError, ProfileSpec, make_profile, start_tick
from ahis_plant_sim.nodes._params import load_node_config

def _within_rig_limit(value: float) -> str | None:
    if 0.0 < value <= MAX_ROLL_MOMENT_NM:
        return None
    return f"must be > 0 and <= {MAX_ROLL_MOMENT_NM:g} N·m (ahis_common.limits.MAX_ROLL_MOMENT_NM)"


SCHEMA = {"max_roll_moment_nm": Field("float", check=_within_rig_limit,
                                      doc="amplitude limit of any profile, |offset| + peak [N·m]")}


def spec_from_request(req) -> ProfileSpec:
    """SetProfile request fields → ProfileSpec (the pure core's validated description)."""
    return ProfileSpec(profile=req.profile, amplitude=req.amplitude, offset=req.offset,
                       frequency_hz=req.frequency_hz, start_hz=req.start_hz, stop_hz=req.stop_hz,
                       duration_s=req.duration_s, frequencies_hz=tuple(req.frequencies_hz),
                       file_path=req.file_path, ramp_s=req.ramp_s, start_time_s=req.start_time_s)


class RollActuatorNode(Node):
    def __init__(self, **node_options) -> None:
        """``node_options``: rclpy Node keywords (a container passes ``cli_args``, ``use_global_arguments``)."""
        super().__init__("roll_actuator", **node_options)
        cfg = load_node_config(self, "roll_actuator.yaml", "roll_actuator", SCHEMA)
        self.limit_nm = cfg["max_roll_moment_nm"]
        self._active: Profile = NO_PROFILE
        self._active_start_k = 0
        self._pending: tuple[Profile, int] | None = None
        self._last_k = -1
        from ahis_msgs.msg import DisturbanceCommand
        self._out = DisturbanceCommand()
        self._pub = publisher(self, "disturbance_command")
        self._sub = subscription(self, "adc", self._on_frame)
        self._srv = service_server(self, "set_disturbance", self._on_set_profile)

    def _on_frame(self, frame) -> None:
        k = frame.sequence
        self._last_k = k
        if self._pending is not None and k >= self._pending[1]:
            self._active, self._active_start_k = self._pending
            self._pending = None
        value = self._active.value((k - self._active_start_k) * TICK_PERIOD_S)
        out = self._out
        out.header = frame.header
        out.sequence = k
        out.roll_moment_nm = value
        out.profile = self._active.kind
        self._pub.publish(out)

    def _on_set_profile(self, req, res):
        try:
            profile = make_profile(spec_from_request(req), self.limit_nm, "N·m")
            start_k = start_tick(req.start_time_s, self._last_k + 1, TICK_PERIOD_S)
        except ProfileError as exc:
            res.success = False
            res.message = str(exc)
            self.get_logger().warning(f"set_profile refused: {exc}")
            return res
        self._pending = (profile, start_k)
        res.success = True
        res.start_sequence = start_k
        res.start_time_s = start_k * TICK_PERIOD_S
        res.message = f"{profile.kind} starts at tick {start_k} ({res.start_time_s:g} s)"
        self.get_logger().info(res.message)
        return res


def main(args: list[str] | None = None) -> int:
    return run_loop_node(RollActuatorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
