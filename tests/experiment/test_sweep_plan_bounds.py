"""Bounds of experiment plans: huge values are refused quickly with the bound in the message."""
from __future__ import annotations

import pytest

from ahis_sysid.core.sweep_plan import (ChannelLimits, DropTestRequest, PlanRules, SweepRequest,
                                        SweepRequestError, frequency_list, plan_drop_test, plan_sweep)

LIMITS = ChannelLimits(disturbance_max_nm=500.0, disturbance_default_nm=50.0)
RULES = PlanRules()
UINT32_MAX = 2**32 - 1


@pytest.mark.parametrize("fields, message", [
    (dict(stop_hz=1e300), r"stop_hz = 1e\+300 Hz is beyond .*at most 50 Hz"),
    (dict(start_hz=1e-300), "start_hz = 1e-300 Hz: at least 0.001 Hz"),
    (dict(step_hz=1e300), "step_hz = 1e\\+300 Hz is wider than the band"),
    (dict(start_hz=0.001, stop_hz=50.0, step_hz=0.001), "at most 2000 per run"),
    (dict(frequencies_hz=[1.0] * 2001), "2001 frequencies: at most 2000"),
    (dict(frequencies_hz=[5e-324]), "at least 0.001 Hz"),
    (dict(settle_time_s=1e300), "settle_time_s = 1e\\+300 s: at most 3600 s"),
    (dict(settle_cycles=UINT32_MAX), "settle_cycles = 4294967295: must be a whole number in 0..10000"),
    (dict(record_periods=UINT32_MAX), "record_periods = 4294967295: must be a whole number in 0..10000"),
    (dict(record_periods=-1), "record_periods = -1"),
    (dict(kind="multisine", frequencies_hz=[1e-300, 2e-300]), "at least 0.001 Hz"),
])
def test_out_of_bound_requests_are_refused_naming_field_and_bound(fields, message):
    # refused before any list is built (stop_hz=1e300 used to stall the node building the list)
    with pytest.raises(SweepRequestError, match=message):
        plan_sweep(SweepRequest(**fields), LIMITS)


def test_a_plan_longer_than_a_day_is_refused_with_its_duration():
    # 2000 steps over 1..2 Hz with 100 whole periods each: ≥ 2000·100/2 s ≈ 28 h > 24 h
    req = SweepRequest(start_hz=1.0, stop_hz=1.0 + 1999 * 0.0005, step_hz=0.0005, record_periods=100)
    with pytest.raises(SweepRequestError, match="planned experiment takes .* beyond the limit of 86400 s"):
        plan_sweep(req, LIMITS)


def test_largest_per_step_values_inside_the_day_are_accepted():
    plan = plan_sweep(SweepRequest(frequencies_hz=[10.0], settle_time_s=RULES.max_settle_time_s,
                                   record_periods=RULES.max_record_periods), LIMITS)
    assert plan.duration_s <= RULES.max_duration_s


def test_step_wider_than_the_band_is_refused_only_when_asked_for():
    assert frequency_list(SweepRequest(start_hz=1.0, stop_hz=1.05)) == [1.0]   # default step, one frequency
    with pytest.raises(SweepRequestError, match="wider than the band"):
        frequency_list(SweepRequest(start_hz=1.0, stop_hz=1.05, step_hz=0.1))


@pytest.mark.parametrize("fields", [dict(hold_time_s=1e300), dict(record_time_s=1e20),
                                    dict(hold_time_s=50_000.0, record_time_s=50_000.0)])
def test_drop_test_longer_than_a_day_is_refused(fields):
    with pytest.raises(SweepRequestError, match="beyond the limit of 86400 s"):
        plan_drop_test(DropTestRequest(**fields), LIMITS)
