"""Scenario inputs: ISO 8608 road synthesis, lane-change profiles, scenario series, peak tables."""
from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ahis_common.limits import LIMITS
from ahis_studies.core import lane_change, road
from ahis_studies.core.peaks import peak_table, peak_table_csv, peak_table_markdown
from ahis_studies.core.results import SimulationResult
from ahis_studies.core.scenarios import (GRAVITY, SCENARIOS, ScenarioError, ScenarioSettings, build_scenario,
                                         roll_force_from_lateral_acceleration)

RIG = dict(body_mass=475.0, cg_height=0.5, half_track=0.7)  # RIG.md §2


class TestIso8608Road:
    def test_profile_variance_equals_the_integral_of_the_class_psd_over_the_band(self):
        dt, n, v = 1e-3, 200_000, 60 / 3.6
        left, right = road.iso8608_tracks(n, dt, v, "C", seed=3)
        freq = np.fft.rfftfreq(n, dt) / v
        band = (freq >= road.ISO8608_BAND[0]) & (freq <= road.ISO8608_BAND[1])
        expected = np.sum(road.iso8608_psd(freq[band], "C")) / (n * dt * v)
        # sum of cosines with fixed amplitudes: the variance is exact up to float rounding
        assert_allclose(np.var(left), expected, rtol=1e-9)
        assert_allclose(np.var(right), expected, rtol=1e-9)

    def test_class_d_is_twice_the_rms_of_class_c(self):
        a = road.iso8608_tracks(20_000, 1e-3, 15.0, "C", seed=1)[0]
        b = road.iso8608_tracks(20_000, 1e-3, 15.0, "D", seed=1)[0]
        assert_allclose(np.std(b) / np.std(a), 2.0, rtol=1e-12)  # G_d ×4 per class → RMS ×2

    def test_same_seed_same_profile_other_seed_other_profile(self):
        a = road.iso8608_tracks(5000, 1e-3, 15.0, seed=7)
        b = road.iso8608_tracks(5000, 1e-3, 15.0, seed=7)
        c = road.iso8608_tracks(5000, 1e-3, 15.0, seed=8)
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
        assert not np.allclose(a[0], c[0])

    def test_independent_tracks_are_uncorrelated_and_identical_tracks_equal(self):
        left, right = road.iso8608_tracks(100_000, 1e-3, 20.0, track_correlation=0.0, seed=2)
        # many independent random-phase lines: the sample correlation is small but not zero
        assert abs(np.corrcoef(left, right)[0, 1]) < 0.3
        left, right = road.iso8608_tracks(10_000, 1e-3, 20.0, track_correlation=1.0, seed=2)
        assert_allclose(left, right)

    def test_bad_class_speed_or_correlation_is_rejected_with_the_reason(self):
        with pytest.raises(road.RoadProfileError, match="road class 'Z'"):
            road.iso8608_tracks(100, 1e-3, 10.0, "Z")
        with pytest.raises(road.RoadProfileError, match="speed"):
            road.iso8608_tracks(100, 1e-3, 0.0)
        with pytest.raises(road.RoadProfileError, match="track_correlation"):
            road.iso8608_tracks(100, 1e-3, 10.0, track_correlation=1.5)


class TestLaneChange:
    def test_double_integral_of_lateral_acceleration_gives_the_iso3888_offset(self):
        dt, v = 1e-4, 50 / 3.6
        t = np.arange(0, 3.0, dt)
        a = lane_change.single_lane_change(t, 0.0, v)
        lateral_speed = np.cumsum(a) * dt
        offset = np.cumsum(lateral_speed) * dt
        # rectangle-rule integration at 0.1 ms: error well under 1 mm
        assert_allclose(offset[-1], lane_change.ISO3888_OFFSET_M, atol=5e-3)
        assert abs(lateral_speed[-1]) < 1e-3  # back to straight driving

    def test_double_lane_change_returns_to_the_original_lane(self):
        dt, v = 1e-4, 50 / 3.6
        t = np.arange(0, 10.0, dt)
        a = lane_change.double_lane_change(t, 0.0, v)
        offset = np.cumsum(np.cumsum(a) * dt) * dt
        assert abs(offset[-1]) < 5e-3
        assert_allclose(offset.max(), lane_change.ISO3888_OFFSET_M, atol=5e-3)  # side lane reached
        assert a[0] == 0.0 and a[-1] == 0.0

    def test_peak_lateral_acceleration_scales_with_speed_squared(self):
        t = np.arange(0, 5, 1e-3)
        a1 = np.max(lane_change.single_lane_change(t, 0.0, 10.0))
        a2 = np.max(lane_change.single_lane_change(t, 0.0, 20.0))
        assert_allclose(a2 / a1, 4.0, rtol=1e-3)


class TestScenarios:
    def test_roll_force_is_m_s_a_l_h_over_b(self):
        assert_allclose(roll_force_from_lateral_acceleration(GRAVITY, **RIG), 475 * GRAVITY * 0.5 / 0.7)

    @pytest.mark.parametrize("name", SCENARIOS)
    def test_every_scenario_is_on_the_tick_grid_and_finite(self, name):
        sc = build_scenario(name, **RIG, seed=1)
        assert_allclose(np.diff(sc.time), 1e-3, rtol=1e-9)
        assert sc.inputs.shape == (sc.time.size, 3)
        assert np.all(np.isfinite(sc.inputs))
        assert sc.description

    def test_step_holds_the_stated_lateral_acceleration_after_the_step_time(self):
        settings = ScenarioSettings(lateral_acceleration=2.0, step_time=0.25)
        sc = build_scenario("step", **RIG, settings=settings)
        assert np.all(sc.lateral_acceleration[sc.time < 0.25] == 0)
        assert np.all(sc.lateral_acceleration[sc.time >= 0.25] == 2.0)

    def test_resonant_sine_runs_at_the_given_frequency(self):
        sc = build_scenario("sine-resonant", **RIG, resonance_rad_s=20.0)
        spectrum = np.abs(np.fft.rfft(sc.lateral_acceleration))
        f = np.fft.rfftfreq(sc.time.size, 1e-3)
        assert_allclose(2 * np.pi * f[np.argmax(spectrum)], 20.0, atol=2 * np.pi / sc.time[-1])

    def test_unknown_scenario_names_the_known_ones(self):
        with pytest.raises(ScenarioError, match="step"):
            build_scenario("hairpin", **RIG)


def _result(disp, speed, dp) -> SimulationResult:
    n = len(disp)
    p = np.zeros((n, 4))
    p[:, 0] = dp
    return SimulationResult("test", "test", np.arange(n) * 1e-3, np.zeros(n), np.zeros(n), np.asarray(disp),
                            np.asarray(speed), p, np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n))


class TestPeakTable:
    def test_rows_follow_the_limits_and_mark_exceeded_and_warning(self):
        # 120 mm displacement (> 100 mm), 0.85 m/s (85 % of 1000 mm/s), 1 bar
        rows = peak_table(_result([0, -0.12, 0.05], [0.0, 0.85, -0.1], [0.0, 1e5, 0.0]))
        assert [r.name for r in rows] == [lim.name for lim in LIMITS]
        by = {r.name: r for r in rows}
        assert by["actuator_displacement"].status == "EXCEEDED"
        assert by["actuator_displacement"].peak == pytest.approx(0.12)
        assert by["actuator_speed"].status == "warning"
        assert by["differential_pressure"].status == "ok"
        md = peak_table_markdown(rows)
        assert "**EXCEEDED**" in md and "120 mm" in md
        assert "EXCEEDED" in peak_table_csv(rows, {"scenario": "x"})
