"""FRF points from step records and FRF tables (RIG.md §10)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ahis_sysid.core.errors import FrfTableError, StepDataError
from ahis_sysid.core.frf import FrfTable, extract_step, read_frf_csv, table_from_steps, write_frf_csv

TS = 1e-3


def _sine_record(freq_hz: float, periods: int, gain: complex, *, offset=0.0, drift=0.0, noise=0.0, seed=0):
    n = int(round(periods / (freq_hz * TS)))
    t = np.arange(n) * TS
    u = np.sin(2 * math.pi * freq_hz * t)
    y = abs(gain) * np.sin(2 * math.pi * freq_hz * t + np.angle(gain)) + offset + drift * t
    y = y + np.random.default_rng(seed).normal(0, noise, n)
    return u, y


class TestExtractStep:
    def test_point_of_a_clean_sine_is_its_gain_and_phase(self):
        gain = 3.0 * np.exp(-1j * math.radians(40.0))
        u, y = _sine_record(2.5, 4, gain)
        p = extract_step(y, u, TS, frequencies_hz=[2.5])
        # whole periods, no leakage: exact up to float rounding
        assert_allclose(p.response, [gain], rtol=1e-9)
        assert_allclose(p.freq_hz, [2.5])

    def test_offset_outside_the_excitation_bin_does_not_change_the_point(self):
        gain = 0.5j
        u, y = _sine_record(1.0, 3, gain, offset=7.0)
        p = extract_step(y, u, TS, reference=u)
        assert_allclose(p.response, [gain], rtol=1e-9, atol=1e-12)

    def test_bin_is_found_from_the_reference_when_no_frequency_is_given(self):
        u, y = _sine_record(4.0, 5, 2.0)
        p = extract_step(y, u + 0.3 * np.sin(2 * math.pi * 9.0 * np.arange(u.size) * TS), TS, reference=u)
        assert_allclose(p.freq_hz, [4.0])

    def test_several_periods_give_std_and_coherence(self):
        u, y = _sine_record(2.0, 8, 1.5, noise=0.05, seed=3)
        p = extract_step(y, u, TS, frequencies_hz=[2.0])
        assert p.std_magnitude_db is not None and p.coherence is not None
        # the point's standard deviation: white noise σ = 0.05 over N = 4000 samples gives
        # σ_W = 2σ/√N on a unit input; radial half: σ_dB = 20/ln10 · σ_W/(|W|√2). The estimate has
        # ≈ 50 degrees of freedom (±20 % at 2σ): ±30 % stated
        expected_db = 20 / math.log(10) * (2 * 0.05 / math.sqrt(4000)) / (1.5 * math.sqrt(2))
        assert p.std_magnitude_db[0] == pytest.approx(expected_db, rel=0.3)
        assert p.std_phase_deg[0] == pytest.approx(math.degrees(2 * 0.05 / math.sqrt(4000) / (1.5 * math.sqrt(2))),
                                                   rel=0.3)
        assert 0.99 < p.coherence[0] <= 1.0

    def test_multisine_gives_every_excited_line(self):
        f0, lines = 0.5, [0.5, 1.5, 2.5, 4.0]
        n = int(round(2 / (f0 * TS)))
        t = np.arange(n) * TS
        gains = [1.0, 0.5j, -2.0, 0.1 - 0.2j]
        u = sum(np.cos(2 * math.pi * f * t + k) for k, f in enumerate(lines))
        y = sum(abs(g) * np.cos(2 * math.pi * f * t + k + np.angle(g)) for k, (f, g) in enumerate(zip(lines, gains)))
        p = extract_step(y, u, TS, frequencies_hz=lines, reference=None)
        assert_allclose(p.freq_hz, lines)
        assert_allclose(p.response, gains, rtol=1e-8, atol=1e-10)

    def test_record_that_is_not_whole_periods_is_trimmed_to_whole_periods(self):
        u, y = _sine_record(2.0, 3, 1.0)
        extra = 123
        u2 = np.concatenate([u, np.sin(2 * math.pi * 2.0 * (u.size + np.arange(extra)) * TS)])
        y2 = np.concatenate([y, np.sin(2 * math.pi * 2.0 * (y.size + np.arange(extra)) * TS)])
        p = extract_step(y2, u2, TS, frequencies_hz=[2.0])
        assert p.samples == u.size and p.periods == 3
        assert_allclose(p.response, [1.0], rtol=1e-9)

    def test_too_few_samples_is_an_error_naming_the_step(self):
        with pytest.raises(StepDataError, match="step 7: only 5 samples"):
            extract_step(np.ones(5), np.ones(5), TS, step_index=7)

    def test_no_whole_period_is_an_error(self):
        u, y = _sine_record(1.0, 1, 1.0)
        with pytest.raises(StepDataError, match="no whole period"):
            extract_step(y[:600], u[:600], TS, frequencies_hz=[1.0])

    def test_non_finite_sample_is_an_error_naming_the_signal(self):
        u, y = _sine_record(1.0, 2, 1.0)
        y[10] = np.nan
        with pytest.raises(StepDataError, match="non-finite output sample at index 10"):
            extract_step(y, u, TS, frequencies_hz=[1.0])

    def test_marker_frequency_disagreeing_with_the_reference_is_an_error(self):
        u, y = _sine_record(2.0, 4, 1.0)
        with pytest.raises(StepDataError, match="largest bin"):
            extract_step(y, u, TS, reference=u, frequencies_hz=[1.0])


class TestFrfTables:
    def test_csv_round_trip_keeps_points_and_std(self, tmp_path):
        table = FrfTable([0.1, 1.0, 5.0], [1 + 1j, -2.0 + 0.1j, 0.01j], [0.1, 0.2, 0.3], [1.0, 2.0, 3.0], [0.9, 0.99, 1.0])
        back = read_frf_csv(write_frf_csv(table, tmp_path / "t.csv"))
        assert_allclose(back.response, table.response, rtol=1e-8)  # 10 significant digits written
        assert_allclose(back.std_phase_deg, table.std_phase_deg)
        assert (tmp_path / "t.csv").read_text().splitlines()[0] == \
            "freq_hz,magnitude_db,phase_deg,std_magnitude_db,std_phase_deg,coherence"

    def test_reference_tables_read_in_db(self, shared_dir):
        t = read_frf_csv(shared_dir / "spec" / "data" / "actuator_displacement_to_roll.csv")
        assert len(t) == 31
        assert_allclose(t.magnitude_db[0], 8.5)
        assert_allclose(t.phase_deg[0], -1.8)

    def test_absolute_magnitude_header_and_override(self, tmp_path):
        p = tmp_path / "abs.csv"
        p.write_text("freq_hz,magnitude,phase_deg\n1,10,0\n2,1,90\n")
        assert_allclose(read_frf_csv(p).magnitude_db, [20.0, 0.0])
        assert_allclose(read_frf_csv(p, magnitude="db").magnitude_db, [10.0, 1.0])

    def test_non_finite_value_is_an_error_naming_line_and_column(self, tmp_path):
        p = tmp_path / "bad.csv"
        p.write_text("freq_hz,magnitude_db,phase_deg\n1,10,0\n2,nan,90\n")
        with pytest.raises(FrfTableError, match=r"bad.csv:3: magnitude_db = 'nan' is not finite"):
            read_frf_csv(p)

    def test_missing_column_is_an_error(self, tmp_path):
        p = tmp_path / "bad.csv"
        p.write_text("freq_hz,phase_deg\n1,0\n")
        with pytest.raises(FrfTableError, match="magnitude"):
            read_frf_csv(p)

    def test_steps_are_sorted_by_frequency(self):
        a = extract_step(*_sine_record(4.0, 2, 1.0)[::-1], TS, frequencies_hz=[4.0], step_index=0)
        b = extract_step(*_sine_record(1.0, 2, 2.0)[::-1], TS, frequencies_hz=[1.0], step_index=1)
        t = table_from_steps([a, b])
        assert_allclose(t.freq_hz, [1.0, 4.0])
