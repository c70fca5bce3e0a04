"""Lockstep closed loop with the real plant processes: plant, lvdt_sensor, roll_actuator, compensator.

A disturbance sine at the twin's roll resonance; the compensator switches passive →
moderate → aggressive in one run. The roll amplitude of each segment's settled part
(least-squares sine fit on the LvdtReading stream, by stamp, so a dropped sample in
the probe does not matter) is compared with the prediction of the design core. Each
segment starts at the emulated time the rig says it began (the first sine tick, the
compensator's status on the switch), not at the probe's newest reading, which can lag
the lockstep plant by seconds on a loaded machine.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import rclpy

from ahis_bringup.graph import COMPENSATOR_WITHOUT_MONITOR, LAYOUTS, available, graph
from ahis_common.ros import call_service, stamp_to_ns, subscription
from ahis_common.topics import TICK_PERIOD_S, service as service_of
from ahis_lqg.core import presets
from ahis_lqg.core.models import twin_channels
from ahis_lqg.core.predict import attenuation_at
from harness import arm_compensator
from timeouts import SERVICE_CALL_S

pytestmark = [pytest.mark.ros, pytest.mark.slow]
NEEDED = ("plant", "lvdt_sensor", "roll_actuator", "compensator")
F_RES_HZ = 2.1
SEGMENT_S = 8.0      # per mode: 5 s to settle, 3 s (6.3 periods) analysed
SETTLE_S = 5.0


def _specs_available() -> bool:
    have = {s.name for s in available(graph("emulated"))}
    return all(n in have for n in NEEDED)


@pytest.mark.skipif(not _specs_available(), reason="plant nodes not merged into this branch yet")
@pytest.mark.parametrize("layout", LAYOUTS)
def test_lockstep_resonant_roll_lqg_below_passive_aggressive_below_moderate(launcher, ros_node, layout):
    # the plant's end ends the rig_loop container (compensator included) in the composed layout, and a
    # loaded probe lags the lockstep plant by seconds: run well past the last segment, teardown stops it
    launcher.graph(NEEDED, layout, overrides={"plant": {"clock_mode": "lockstep", "duration_s": 3 * SEGMENT_S + 60.0},
                                               "compensator": COMPENSATOR_WITHOUT_MONITOR})
    launcher.wait_ready(list(NEEDED))
    readings: list[tuple[float, float]] = []
    anchor: list[tuple[int, float]] = []     # one reading's (AdcFrame sequence, stamp [s])
    statuses: list = []

    def on_reading(m) -> None:
        readings.append((stamp_to_ns(m.header.stamp) * 1e-9, m.roll_angle_rad))
        anchor[:] = [(m.sequence, readings[-1][0])]

    sine_from: list[float] = []              # stamp of the first tick with the sine applied [s]

    def on_disturbance(m) -> None:
        if m.profile == "sine" and not sine_from:
            sine_from.append(stamp_to_ns(m.header.stamp) * 1e-9)

    subs = [subscription(ros_node, "lvdt", on_reading), subscription(ros_node, "controller_status", statuses.append),
            subscription(ros_node, "disturbance_command", on_disturbance)]
    _n, prof = service_of("set_disturbance")
    _n, mode_srv = service_of("set_mode")

    def spin_until(done) -> None:
        while not done():
            rclpy.spin_once(ros_node, timeout_sec=0.1)
            assert all(p.alive() for p in launcher.procs), launcher.logs()

    def switched(name: str) -> float:
        """Emulated time of the switch to ``name``, armed: the stamp of the last reading the
        compensator had answered when its status said so (lockstep frames are one tick apart;
        the probe itself may have lost that reading)."""
        def seq():
            return next((st.last_sequence for st in statuses
                         if (st.mode, st.preset, st.armed) == ("lqg", name, True)), None)
        spin_until(lambda: seq() is not None)
        (k0, t0), = anchor
        return t0 + (seq() - k0) * TICK_PERIOD_S

    try:
        r = call_service(ros_node, "set_disturbance",
                         prof.Request(profile="sine", amplitude=30.0, frequency_hz=F_RES_HZ), timeout_s=SERVICE_CALL_S)
        assert r.success, r.message
        spin_until(lambda: sine_from)
        switch_at = {"passive": sine_from[0]}
        for before, name in (("passive", "moderate"), ("moderate", "aggressive")):
            spin_until(lambda: readings and readings[-1][0] >= switch_at[before] + SEGMENT_S)
            resp = call_service(ros_node, "set_mode", mode_srv.Request(mode="lqg", preset=name), timeout_s=SERVICE_CALL_S)
            assert resp.success, resp.message
            if name == "moderate":
                armed = arm_compensator(ros_node)
                assert armed.success, armed.message
            switch_at[name] = switched(name)
        spin_until(lambda: readings[-1][0] >= switch_at["aggressive"] + SEGMENT_S)
    finally:
        for sub in subs:
            ros_node.destroy_subscription(sub)
    t, roll = np.array(readings).T

    def amplitude(t0: float) -> float:
        sel = (t >= t0 + SETTLE_S) & (t < t0 + SEGMENT_S - 0.05)
        tt = t[sel]
        basis = np.column_stack([np.sin(2 * np.pi * F_RES_HZ * tt), np.cos(2 * np.pi * F_RES_HZ * tt),
                                 np.ones_like(tt), tt])
        coef, *_ = np.linalg.lstsq(basis, roll[sel], rcond=None)
        return float(math.hypot(coef[0], coef[1]))

    a_passive = amplitude(switch_at["passive"])
    a_mod = amplitude(switch_at["moderate"])
    a_agg = amplitude(switch_at["aggressive"])
    assert a_mod < a_passive and a_agg < a_mod, (a_passive, a_mod, a_agg)
    for name, a in (("moderate", a_mod), ("aggressive", a_agg)):
        predicted = attenuation_at(twin_channels(), presets.preset_design(name).compensator_ss(), 1e-3, F_RES_HZ)
        measured = 20 * math.log10(a_passive / a)
        print(f"lockstep {name}: roll {a * 1e3:.3f} mrad vs passive {a_passive * 1e3:.3f} mrad, "
              f"attenuation measured {measured:.2f} dB, predicted {predicted:.2f} dB")
        assert measured == pytest.approx(predicted, abs=1.0)  # issue: within 1 dB
