"""Sensor chain (RIG.md §9): calibrations, 12-bit quantisation, saturation and noise."""
from __future__ import annotations

import numpy as np
import pytest

from ahis_common.paramfile import ParameterFileError
from ahis_plant_sim.core.parameters import package_config_dir
from ahis_plant_sim.core.sensors import AdcRange, SensorChain, SensorConfig, load_sensor_config

CFG = load_sensor_config(package_config_dir() / "sensors.yaml")
QUIET = SensorConfig(**{**CFG.__dict__, "noise_enabled": False})


def test_calibrations_reproduce_rig_md_formulas():
    # table 6.1 at the static voltage, AST4100 at 14 bar
    assert CFG.lvdt_displacement(CFG.lvdt_static_voltage_v) == 0.0
    assert CFG.lvdt_displacement(-1.0) == pytest.approx(6.0037e-3)   # 1 V lower = body 6.0 mm higher
    assert CFG.pressure(1.036 + 14 / 25, "left") == pytest.approx(14e5)
    assert CFG.pressure(0.940, "right") == pytest.approx(0.0)


@pytest.mark.parametrize("rng_seed", [0, 1])
def test_voltage_round_trip_through_calibration_is_within_one_adc_count(rng_seed):
    rng = np.random.default_rng(rng_seed)
    lsb_l, lsb_p = CFG.lvdt_range.lsb_v, CFG.pressure_range.lsb_v
    for v in rng.uniform(-5.9, 5.9, 200):
        q, _ = CFG.lvdt_range.quantise(v)
        back = CFG.lvdt_voltage(CFG.lvdt_displacement(q))
        assert abs(back - q) <= lsb_l and abs(q - v) <= lsb_l / 2 + 1e-12
    for v in rng.uniform(0.1, 4.9, 200):
        for side in ("left", "right"):
            q, _ = CFG.pressure_range.quantise(v)
            assert abs(CFG.pressure_voltage(CFG.pressure(q, side), side) - q) <= lsb_p


def test_physical_to_adc_to_calibrated_is_within_one_count_without_noise():
    chain = SensorChain(QUIET, np.random.default_rng(0))
    left, right, pl, pr = 0.012, -0.020, 15.3e5, 12.1e5
    v = chain.sample(left, right, pl, pr)
    assert chain.saturated_channels == 0
    assert abs(QUIET.lvdt_displacement(v[0]) - left) <= abs(6.0037e-3 * CFG.lvdt_range.lsb_v)
    assert abs(QUIET.pressure(v[3], "right") - pr) <= 25e5 * CFG.pressure_range.lsb_v


def test_quantisation_is_12_bit_and_saturation_is_flagged_per_channel():
    rng = AdcRange(-6.0, 6.0, 12)
    assert rng.lsb_v == pytest.approx(12.0 / 4095)
    assert rng.quantise(7.0) == (6.0, True) and rng.quantise(-9.0) == (-6.0, True)
    assert rng.quantise(float("nan"))[1]
    chain = SensorChain(QUIET, np.random.default_rng(0))
    chain.sample(0.0, -0.05, 14e5, 14e5)    # right LVDT 50 mm down: 8.3 V, past +6 V
    assert chain.saturated_channels == 0b0010


def test_noise_has_the_configured_snr_and_is_deterministic_per_seed():
    n = 20000
    a = SensorChain(CFG, np.random.default_rng(7))
    volts = np.array([list(a.sample(0.0, 0.0, 14e5, 14e5)) for _ in range(n)])
    sigma = volts.std(axis=0)
    expected = CFG.noise_sigmas_v()
    # 20000 samples: the std estimate is within ±2 % (5 σ of its spread ≈ 5/√(2n) = 2.5 %), plus
    # the quantisation noise LSB/√12 added in quadrature
    lsb = np.array([CFG.lvdt_range.lsb_v] * 2 + [CFG.pressure_range.lsb_v] * 2)
    np.testing.assert_allclose(sigma, np.sqrt(expected**2 + lsb**2 / 12), rtol=0.03)
    assert 20 * np.log10(CFG.lvdt_reference_rms_v / expected[0]) == pytest.approx(30.0)
    b = SensorChain(CFG, np.random.default_rng(7))
    again = np.array([list(b.sample(0.0, 0.0, 14e5, 14e5)) for _ in range(n)])
    np.testing.assert_array_equal(volts, again)


def test_bad_sensor_file_is_rejected_naming_the_key(tmp_path):
    bad = tmp_path / "sensors.yaml"
    bad.write_text((package_config_dir() / "sensors.yaml").read_text().replace("snr_db: 30.0", "snr_db: -3"))
    with pytest.raises(ParameterFileError, match=r"sensors.yaml:\d+: key 'noise.snr_db': must be > 0"):
        load_sensor_config(bad)
