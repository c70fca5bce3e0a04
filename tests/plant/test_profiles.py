"""Excitation profiles (shared by the roll actuator and the compensator's excitation)."""
from __future__ import annotations

import numpy as np
import pytest

from ahis_plant_sim.core.profiles import (PROFILE_KINDS, ProfileError, ProfileSpec, make_profile,
                                          schroeder_phases)

LIMIT = 500.0
T = np.arange(0, 10, 1e-3)


def test_sine_has_the_requested_amplitude_frequency_and_offset():
    p = make_profile(ProfileSpec("sine", amplitude=100, frequency_hz=2.0, offset=10), LIMIT)
    v = p.values(T)
    assert v.max() == pytest.approx(110, abs=1e-6) and v.min() == pytest.approx(-90, abs=1e-6)
    assert p.value(0.125) == pytest.approx(110)          # quarter period of 2 Hz
    assert p.value(-1.0) == 10                            # before the start: offset only


def test_cosine_ramp_in_fades_the_excitation_in():
    p = make_profile(ProfileSpec("sine", amplitude=100, frequency_hz=5.0, ramp_s=1.0), LIMIT)
    v = p.values(T)
    assert np.abs(v[:100]).max() < 3.0                    # first 0.1 s: ramp < 2.5 %
    assert np.abs(v[2000:3000]).max() == pytest.approx(100, rel=1e-3)


def test_step_and_drop_hold_then_release():
    step = make_profile(ProfileSpec("step", amplitude=-200), LIMIT)
    assert step.value(0.0) == -200 and step.value(5.0) == -200
    drop = make_profile(ProfileSpec("drop", amplitude=300, duration_s=1.5), LIMIT)
    assert drop.value(1.4) == 300 and drop.value(1.5) == 0.0
    assert make_profile(ProfileSpec("drop", amplitude=300), LIMIT).value(1.9) == 300  # default hold 2 s


def test_chirp_sweeps_between_the_band_edges():
    p = make_profile(ProfileSpec("chirp", amplitude=50, start_hz=1.0, stop_hz=5.0, duration_s=8.0), LIMIT)
    v = p.values(np.arange(0, 8, 1e-3))
    zero_crossings = np.flatnonzero(np.diff(np.sign(v)) != 0)
    assert 2 * 1.0 * 0.5 <= len(zero_crossings[zero_crossings < 500]) <= 2 * 1.3 * 0.5 + 1
    assert p.value(8.5) == 0.0


def test_multisine_uses_schroeder_phases_and_its_peak_is_the_amplitude():
    p = make_profile(ProfileSpec("multisine", amplitude=80, start_hz=0.5, stop_hz=5.0, duration_s=2.0), LIMIT)
    np.testing.assert_allclose(p.lines_hz, np.arange(1, 11) * 0.5)
    v = p.values(np.arange(0, 2, 1e-4))
    assert np.abs(v).max() == pytest.approx(80, rel=1e-6)
    assert np.abs(v).max() / v.std() < 2.0                  # Schroeder: low crest factor
    np.testing.assert_allclose(schroeder_phases(3), [0, -2 * np.pi / 3, -2 * np.pi])
    # periodic with the period duration_s
    assert p.value(0.37) == pytest.approx(p.value(2.37), abs=1e-9)


def test_file_profile_interpolates_csv_samples(tmp_path):
    f = tmp_path / "w.csv"
    f.write_text("time_s,value\n0,0\n1,100\n2,-50\n")
    p = make_profile(ProfileSpec("file", file_path=str(f)), LIMIT)
    assert p.value(0.5) == pytest.approx(50) and p.value(1.5) == pytest.approx(25)
    assert p.value(3.0) == 0.0 and p.peak == 100


@pytest.mark.parametrize("spec,match", [
    (ProfileSpec("square", amplitude=1), "unknown profile 'square'"),
    (ProfileSpec("sine", amplitude=600, frequency_hz=1), "exceeds the channel's limit 500"),
    (ProfileSpec("sine", amplitude=400, offset=200, frequency_hz=1), "exceeds"),
    (ProfileSpec("sine", amplitude=10, frequency_hz=0), "frequency_hz must be in"),
    (ProfileSpec("sine", amplitude=float("nan"), frequency_hz=1), "amplitude must be finite"),
    (ProfileSpec("chirp", amplitude=10, start_hz=1, stop_hz=900), "stop_hz must be in"),
    (ProfileSpec("multisine", amplitude=10, start_hz=5, stop_hz=1), "stop_hz .* must be >= start_hz"),
    (ProfileSpec("file", file_path="/nonexistent.csv"), "cannot read profile file"),
    (ProfileSpec("sine", amplitude=-1, frequency_hz=1), "must be >= 0"),
])
def test_invalid_requests_raise_a_profile_error_saying_why(spec, match):
    with pytest.raises(ProfileError, match=match):
        make_profile(spec, LIMIT, "N·m")


def test_file_profile_errors_name_the_line(tmp_path):
    f = tmp_path / "bad.csv"
    f.write_text("time_s,value\n0,0\n0,1\n")
    with pytest.raises(ProfileError, match=r"bad.csv:3: time_s must increase"):
        make_profile(ProfileSpec("file", file_path=str(f)), LIMIT)
    f.write_text("t,v\n0,0\n")
    with pytest.raises(ProfileError, match="header must be 'time_s,value'"):
        make_profile(ProfileSpec("file", file_path=str(f)), LIMIT)


def test_every_kind_is_accepted_with_sensible_fields(tmp_path):
    f = tmp_path / "w.csv"
    f.write_text("time_s,value\n0,0\n1,1\n")
    fields = {"sine": dict(frequency_hz=1), "chirp": dict(start_hz=1, stop_hz=2),
              "multisine": dict(frequencies_hz=(1.0, 2.0)), "file": dict(file_path=str(f))}
    for kind in PROFILE_KINDS:
        p = make_profile(ProfileSpec(kind, amplitude=1.0, **fields.get(kind, {})), LIMIT)
        assert np.all(np.isfinite(p.values(T[:100])))


@pytest.mark.parametrize("spec", [ProfileSpec("none", offset=5.0),
                                  ProfileSpec("sine", amplitude=120, offset=-10, frequency_hz=2.3, ramp_s=0.7),
                                  ProfileSpec("sine", amplitude=80, frequency_hz=0.4)])
def test_scalar_value_matches_the_vectorised_values(spec):
    p = make_profile(spec, LIMIT)
    t = np.concatenate([[-0.5, 0.0], np.linspace(0.001, 3.0, 301)])
    # scalar math vs numpy: equal to rounding (1e-12 of the amplitude)
    assert [p.value(float(x)) for x in t] == pytest.approx(list(p.values(t)), abs=1e-9)
