"""Sweep planning: whole periods in whole samples, the documented defaults, clear refusals."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ahis_common.limits import MAX_MOTOR_SPEED_RAD_S
from ahis_sysid.core.sweep_plan import (
    ChannelLimits, DropTestRequest, SweepRequest, SweepRequestError, multisine, plan_drop_test, plan_sweep,
    request_from, schroeder_phases, snap_frequency,
)

LIMITS = ChannelLimits(disturbance_max_nm=500.0, disturbance_default_nm=50.0)
FS = 1000.0


def test_default_request_is_the_research_band_in_tenth_hertz_steps():
    plan = plan_sweep(SweepRequest(), LIMITS)
    requested = [s.requested_hz for s in plan.steps]
    assert len(requested) == 100
    assert requested[0] == pytest.approx(0.1) and requested[-1] == pytest.approx(10.0)
    assert plan.kind == "stepped_sine" and plan.channel == "disturbance"
    assert plan.amplitude == LIMITS.disturbance_default_nm
    assert all(s.periods == 5 for s in plan.steps)


def test_every_record_window_is_whole_periods_in_whole_samples():
    plan = plan_sweep(SweepRequest(frequencies_hz=[0.1, 0.7, 1.3, 2.1, 3.3, 7.77, 9.9]), LIMITS)
    for s in plan.steps:
        cycles = s.record_samples * s.frequency_hz / FS
        # exact: N samples hold `periods` periods to float rounding (1e-9 of a period)
        assert cycles == pytest.approx(s.periods, abs=1e-9)
        assert abs(s.frequency_hz - s.requested_hz) <= 0.01 * s.requested_hz
        # DFT of a sine at f_actual over the window: all energy in bin `periods` (no leakage)
        n = np.arange(s.record_samples)
        x = np.sin(2 * np.pi * s.frequency_hz * n / FS + 0.3)
        spec = np.abs(np.fft.rfft(x))
        assert np.argmax(spec) == s.periods
        assert np.delete(spec, s.periods).max() < 1e-6 * spec[s.periods]


def test_settling_respects_both_time_and_cycles():
    plan = plan_sweep(SweepRequest(frequencies_hz=[0.5, 5.0], settle_time_s=2.0, settle_cycles=3), LIMITS)
    slow, fast = plan.steps
    assert slow.settle_samples >= 3 / slow.frequency_hz * FS   # 3 cycles = 6 s > 2 s
    assert fast.settle_samples >= 2.0 * FS                     # 2 s > 3 cycles = 0.6 s
    assert plan.duration_s == pytest.approx(sum(s.samples for s in plan.steps) / FS)


def test_snap_frequency_is_exact_whole_periods():
    f, n = snap_frequency(3.0, 5, FS)   # 5 periods of 3 Hz = 1666.67 samples -> 1667
    assert n == 1667 and f == pytest.approx(5 * FS / 1667)


@pytest.mark.parametrize("req, match", [
    (SweepRequest(frequencies_hz=[1.0, -2.0]), "must be > 0"),
    (SweepRequest(frequencies_hz=[0.0]), "must be > 0"),
    (SweepRequest(start_hz=5.0, stop_hz=2.0), "must be above start_hz"),
    (SweepRequest(start_hz=5.0, stop_hz=5.0), "must be above start_hz"),
    (SweepRequest(step_hz=-0.1), "step_hz"),
    (SweepRequest(start_hz=-1.0), "start_hz"),
    (SweepRequest(frequencies_hz=[1.0, 400.0]), "sampling supports"),
    (SweepRequest(amplitude=501.0), "beyond the disturbance channel's limit"),
    (SweepRequest(channel="motor_speed", amplitude=MAX_MOTOR_SPEED_RAD_S * 1.01), "beyond the motor_speed"),
    (SweepRequest(channel="motor_speed", amplitude=100.0, frequencies_hz=[0.1]), "actuator"),
    (SweepRequest(amplitude=float("nan")), "finite"),
    (SweepRequest(frequencies_hz=[float("inf")]), "finite"),
    (SweepRequest(stop_hz=float("nan")), "finite"),
    (SweepRequest(kind="chirp"), "kind"),
    (SweepRequest(channel="left_wheel"), "channel"),
    (SweepRequest(controller_mode="turbo"), "controller_mode"),
    (SweepRequest(amplitude=-3.0), "amplitude"),
])
def test_bad_requests_are_refused_with_the_field_named(req, match):
    with pytest.raises(SweepRequestError, match=match):
        plan_sweep(req, LIMITS)


def test_frequency_not_recordable_in_whole_samples_is_refused():
    # 1 period of 333 Hz: 3.003 samples -> nearest whole sample is 333.3 Hz (0.1 %), fine at 1 %...
    # but with min_samples_per_period satisfied, 45 Hz with 1 period: 22.2 samples -> 45.45 Hz (1 %)
    with pytest.raises(SweepRequestError, match="whole periods"):
        plan_sweep(SweepRequest(frequencies_hz=[47.0], record_periods=1), LIMITS)


def test_multisine_is_one_step_of_whole_periods_over_the_band():
    plan = plan_sweep(SweepRequest(kind="multisine", start_hz=0.1, stop_hz=10.0, step_hz=0.1), LIMITS)
    assert len(plan.steps) == 1
    s = plan.steps[0]
    assert s.frequency_hz == pytest.approx(0.1)
    assert len(s.frequencies_hz) == 100
    assert s.record_samples == s.periods * round(FS / s.frequency_hz)
    for f in s.frequencies_hz:   # each line: whole cycles in the window
        cyc = f * s.record_samples / FS
        assert cyc == pytest.approx(round(cyc), abs=1e-9)
    stepped = plan_sweep(SweepRequest(), LIMITS)
    assert plan.duration_s < stepped.duration_s / 3


def test_schroeder_phases_give_a_lower_crest_factor_than_zero_phases():
    f = np.arange(1, 51) * 0.1
    t = np.arange(10000) / FS
    sch = multisine(t, f, 1.0)
    zero = multisine(t, f, 1.0, np.zeros(len(f)))
    crest = lambda x: np.max(np.abs(x)) / np.sqrt(np.mean(x ** 2))
    assert np.max(np.abs(sch)) == pytest.approx(1.0)
    assert crest(sch) < 0.5 * crest(zero)
    assert schroeder_phases(4)[0] == 0.0 and schroeder_phases(4)[1] == pytest.approx(-math.pi / 2)


def test_drop_test_defaults_and_limits():
    plan = plan_drop_test(DropTestRequest(), LIMITS)
    assert plan.hold_samples == 3000 and plan.record_samples == 5000
    assert plan.hold_moment_nm == LIMITS.disturbance_default_nm
    with pytest.raises(SweepRequestError, match="disturbance limit"):
        plan_drop_test(DropTestRequest(hold_moment_nm=-600.0), LIMITS)
    with pytest.raises(SweepRequestError, match="finite"):
        plan_drop_test(DropTestRequest(hold_time_s=float("nan")), LIMITS)


@pytest.mark.parametrize("plan, request_type", [(plan_sweep, SweepRequest), (plan_drop_test, DropTestRequest)])
def test_an_unknown_controller_mode_is_refused_with_the_known_ones(plan, request_type):
    # the sweep and the drop test refuse it in the same words, listing what is accepted
    with pytest.raises(SweepRequestError, match=r"controller_mode 'turbo' unknown; use one of .*'lqg'"):
        plan(request_type(controller_mode="turbo"), LIMITS)


@pytest.mark.parametrize("cls, interfaces", [
    (SweepRequest, ["ahis_msgs.srv:StartSweep.Request", "ahis_msgs.action:Sweep.Goal"]),
    (DropTestRequest, ["ahis_msgs.srv:RunDropTest.Request", "ahis_msgs.action:DropTest.Goal"]),
])
def test_a_request_is_read_by_field_name_from_its_service_request_and_its_action_goal(cls, interfaces):
    import importlib
    from dataclasses import fields

    names = {f.name for f in fields(cls)}
    for spec in interfaces:
        module, _, path = spec.partition(":")
        kind, part = path.split(".")
        msg_class = getattr(getattr(importlib.import_module(module), kind), part)
        assert set(msg_class.get_fields_and_field_types()) == names, spec   # nothing dropped, nothing extra
        msg = msg_class()
        for f in fields(cls):
            value = getattr(msg, f.name)
            if isinstance(value, str):
                setattr(msg, f.name, f"{f.name}-text")
            elif isinstance(value, float):
                setattr(msg, f.name, float(len(f.name)))
            elif isinstance(value, int):
                setattr(msg, f.name, len(f.name))
            else:
                setattr(msg, f.name, [1.5, 2.5])
        req = request_from(cls, msg)
        for f in fields(cls):
            got = getattr(req, f.name)
            assert got == (tuple(getattr(msg, f.name)) if isinstance(got, tuple) else getattr(msg, f.name)), f.name
        if cls is SweepRequest:
            assert req.frequencies_hz == (1.5, 2.5)   # float64[] arrives as array.array, kept as a tuple
