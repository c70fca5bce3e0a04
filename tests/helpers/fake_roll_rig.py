"""Test helper process: a minimal stand-in for plant + roll actuator (until the real ones land).

Publishes AdcFrame k every tick (stamp = k·1 ms, sequence k) and the roll
actuator's DisturbanceCommand k for it; serves /roll_actuator/set_profile
(none | sine | multisine | drop, with start_time_s and a cosine ramp_s) the
way SetProfile.srv describes it. Every accepted request is printed as one line
``profile <name> amplitude=<a> start_sequence=<k0>`` so tests can see them.

    fake_roll_rig.py [LIMIT_NM] [--compensator]

With ``--compensator`` it also serves /compensator/set_excitation (motor-speed
excitation, published as MotorSpeedCommand.excitation_rad_s) and
/compensator/set_mode.
"""
import math
import sys

from rclpy.node import Node

from ahis_common.ros import publisher, run_node, service_server, stamp_from_ns
from ahis_common.topics import topic

FS = 1000.0


class FakeRollRig(Node):
    def __init__(self):
        super().__init__("fake_roll_rig")
        self.limit = float(sys.argv[1]) if len(sys.argv) > 1 and not sys.argv[1].startswith("-") else 500.0
        self.adc = publisher(self, "adc")
        self.dist = publisher(self, "disturbance_command")
        self.k = 0
        self.profile = None   # (request, k0)
        service_server(self, "set_disturbance", self.on_set_profile)
        self.compensator = "--compensator" in sys.argv
        self.excitation = None   # (request, k0) of /compensator/set_excitation
        self.mode = "passive"
        if self.compensator:   # also stand in for the compensator's excitation and mode services
            self.motor = publisher(self, "motor_command")
            service_server(self, "set_excitation", self.on_set_excitation)
            service_server(self, "set_mode", self.on_set_mode)
        self.create_timer(1.0 / FS, self.tick)

    def on_set_excitation(self, req, resp):
        saved, self.profile = self.profile, self.excitation
        limit, self.limit = self.limit, 300.0
        resp = self.on_set_profile(req, resp)
        self.excitation, self.profile, self.limit = self.profile, saved, limit
        return resp

    def on_set_mode(self, req, resp):
        resp.success = req.mode in ("passive", "lqg", "pid", "integral")
        if resp.success:
            self.mode = req.mode
            print(f"mode {req.mode}", flush=True)
        resp.message, resp.mode = ("ok" if resp.success else f"unknown mode {req.mode!r}"), self.mode
        return resp

    def value(self, k, which=None):
        profile = self.profile if which is None else which
        if profile is None:
            return 0.0, "none"
        req, k0 = profile
        if k < k0:
            return 0.0, req.profile
        t = (k - k0) / FS
        ramp = 1.0 if req.ramp_s <= 0 or t >= req.ramp_s else 0.5 * (1 - math.cos(math.pi * t / req.ramp_s))
        if req.profile == "sine":
            return ramp * req.amplitude * math.sin(2 * math.pi * req.frequency_hz * t), "sine"
        if req.profile == "multisine":
            n = len(req.frequencies_hz)
            s = sum(math.cos(2 * math.pi * f * t - math.pi * (i + 1) * i / n) for i, f in enumerate(req.frequencies_hz))
            return ramp * req.amplitude * s / max(1, n) * 2, "multisine"
        if req.profile == "drop":
            return (ramp * req.amplitude if t < req.duration_s else 0.0), "drop"
        return 0.0, "none"

    def on_set_profile(self, req, resp):
        values = [req.amplitude, req.frequency_hz, req.start_time_s, req.ramp_s, req.duration_s, *req.frequencies_hz]
        if req.profile not in ("none", "sine", "multisine", "drop"):
            resp.success, resp.message = False, f"unknown profile {req.profile!r}"
        elif not all(math.isfinite(v) for v in values):
            resp.success, resp.message = False, "non-finite value"
        elif abs(req.amplitude) > self.limit:
            resp.success, resp.message = False, f"amplitude beyond {self.limit} N·m"
        else:
            k0 = max(self.k + 1, int(math.ceil(req.start_time_s * FS - 1e-6))) if req.start_time_s > 0 else self.k + 1
            self.profile = (req, k0) if req.profile != "none" else None
            resp.success, resp.message = True, "ok"
            resp.start_sequence, resp.start_time_s = k0, k0 / FS
            print(f"profile {req.profile} amplitude={req.amplitude} frequency={req.frequency_hz} start_sequence={k0}",
                  flush=True)
        return resp

    def tick(self):
        k = self.k
        stamp = stamp_from_ns(k * 1_000_000)
        m = topic("adc").msg_class()
        m.header.stamp, m.sequence = stamp, k
        self.adc.publish(m)
        d = topic("disturbance_command").msg_class()
        d.header.stamp, d.sequence = stamp, k
        d.roll_moment_nm, d.profile = self.value(k)
        self.dist.publish(d)
        if self.compensator:
            c = topic("motor_command").msg_class()
            c.header.stamp, c.sequence = stamp, k
            c.excitation_rad_s = self.value(k, self.excitation)[0] if self.excitation else 0.0
            c.motor_speed_rad_s = c.excitation_rad_s
            self.motor.publish(c)
        self.k += 1


if __name__ == "__main__":
    raise SystemExit(run_node(FakeRollRig))
