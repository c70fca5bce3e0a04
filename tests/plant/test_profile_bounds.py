"""Bounds of excitation profiles: every set field sane, the start tick a sane uint64.

Shared by /roll_actuator/set_profile and /compensator/set_excitation, so both
refuse the same values with the same message.
"""
from __future__ import annotations

import numpy as np
import pytest

from ahis_plant_sim.core.profiles import (MAX_DURATION_S, MAX_FREQUENCY_HZ, MAX_MULTISINE_LINES,
                                          MAX_MULTISINE_PERIOD_S, MAX_START_LEAD_S, ProfileError, ProfileSpec,
                                          make_profile, start_tick)

LIMIT = 500.0
TS = 1e-3
SINE = dict(profile="sine", amplitude=10.0, frequency_hz=1.0)


@pytest.mark.parametrize("field, value, message", [
    ("frequency_hz", 1e300, r"frequency_hz must be in \(0, 50\] Hz"),
    ("frequency_hz", 60.0, "at least 20 samples per period"),
    ("start_hz", 1e300, "start_hz must be in"),        # set but unused by a sine: still refused
    ("stop_hz", -1.0, "stop_hz must be in"),
    ("frequencies_hz", (1e300,), "frequencies_hz must be in"),
    ("duration_s", 1e300, "duration_s must be at most 86400 s"),
    ("ramp_s", 1e20, "ramp_s must be at most 86400 s"),
    ("start_time_s", 1e300, "start_time_s must be at most"),
])
def test_a_set_field_beyond_its_bound_is_refused_naming_the_field_and_bound(field, value, message):
    with pytest.raises(ProfileError, match=message):
        make_profile(ProfileSpec(**{**SINE, field: value}), LIMIT)


def test_the_highest_frequency_has_twenty_samples_per_period_of_the_1khz_tick():
    assert MAX_FREQUENCY_HZ == pytest.approx(1000.0 / 20)
    make_profile(ProfileSpec(**{**SINE, "frequency_hz": MAX_FREQUENCY_HZ}), LIMIT)   # the bound itself is legal


def test_unset_zero_fields_and_longest_legal_values_are_accepted():
    make_profile(ProfileSpec(**SINE, duration_s=MAX_DURATION_S, ramp_s=MAX_DURATION_S), LIMIT)
    make_profile(ProfileSpec("chirp", amplitude=10.0, start_hz=0.1, stop_hz=MAX_FREQUENCY_HZ,
                             duration_s=MAX_DURATION_S), LIMIT)


def test_multisine_with_too_many_lines_or_too_long_a_period_is_refused():
    lines = tuple(0.1 * (k + 1) for k in range(MAX_MULTISINE_LINES + 1))
    with pytest.raises(ProfileError, match=f"at most {MAX_MULTISINE_LINES}"):
        make_profile(ProfileSpec("multisine", amplitude=10.0, frequencies_hz=lines), LIMIT)
    with pytest.raises(ProfileError, match="lines; at most"):   # a band of 0.01 Hz spacing up to 50 Hz
        make_profile(ProfileSpec("multisine", amplitude=10.0, start_hz=0.05, stop_hz=50.0, duration_s=20.0), LIMIT)
    with pytest.raises(ProfileError, match=f"at most {MAX_MULTISINE_PERIOD_S:g} s"):
        make_profile(ProfileSpec("multisine", amplitude=10.0, start_hz=1, stop_hz=2, duration_s=100.0), LIMIT)


def test_largest_legal_multisine_is_accepted_with_its_peak_at_the_amplitude():
    # 100 lines over a 20 s period: the peak search runs on the 1 ms tick grid here (bounded work)
    p = make_profile(ProfileSpec("multisine", amplitude=10.0, start_hz=0.05, stop_hz=5.0,
                                 duration_s=MAX_MULTISINE_PERIOD_S), LIMIT)
    assert p.lines_hz.size == MAX_MULTISINE_LINES
    ticks = np.arange(0.0, MAX_MULTISINE_PERIOD_S, 1e-3)
    assert np.abs(p.values(ticks)).max() == pytest.approx(10.0, rel=1e-9)   # the same grid the scale came from


def test_start_tick_zero_is_the_next_tick_and_a_time_maps_to_its_tick():
    assert start_tick(0.0, 1234, TS) == 1234
    assert start_tick(2.0, 1234, TS) == 2000


def test_start_time_in_the_past_is_refused_or_moved_to_the_next_tick():
    with pytest.raises(ProfileError, match="in the past"):
        start_tick(1.0, 5000, TS)
    assert start_tick(1.0, 5000, TS, past="clamp") == 5000


@pytest.mark.parametrize("t", [1e300, float("nan"), float("inf"), -1.0])
def test_insane_start_times_are_refused_before_any_tick_is_computed(t):
    with pytest.raises(ProfileError, match="start_time_s"):
        start_tick(t, 10, TS)


def test_start_more_than_a_day_ahead_is_refused_and_the_day_itself_is_legal():
    next_k = 10_000
    assert start_tick(next_k * TS + MAX_START_LEAD_S, next_k, TS) == next_k + round(MAX_START_LEAD_S / TS)
    with pytest.raises(ProfileError, match="more than 86400 s after"):
        start_tick(next_k * TS + MAX_START_LEAD_S + 1.0, next_k, TS)
