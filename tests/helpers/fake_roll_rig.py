"""Test helper process: a minimal stand-in for plant + roll actuator (until the real ones land).

Publishes AdcFrame k every tick (stamp = k·1 ms, sequence k) and the roll
actuator's DisturbanceCommand k for it; serves /roll_actuator/set_profile
(none | sine | multisine | drop, with start_time_s and a cosine ramp_s) the
way SetProfile.srv describes it. Every accepted request is printed as one line
``profile <name> amplitude=<a> start_sequence=<k0>`` so tests can see them.

    fake_roll_rig.py [LIMIT_NM]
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
        self.create_timer(1.0 / FS, self.tick)

    def value(self, k):
        if self.profile is None:
            return 0.0, "none"
        req, k0 = self.profile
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
        self.k += 1


if __name__ == "__main__":
    raise SystemExit(run_node(FakeRollRig))
