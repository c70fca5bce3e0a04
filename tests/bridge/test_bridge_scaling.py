"""Pure tests of counts ↔ volts ↔ SI through the conditioning amplifiers (RIG.md §1, §9)."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from ahis_common.paramfile import ParameterFileError
from ahis_rig_bridge.config import load_bridge_config
from ahis_rig_bridge.core.scaling import Conditioning, ScaledOutput, ScalingError

CONFIG = Path(__file__).resolve().parents[2] / "ros2_ws/src/ahis_rig_bridge/config/rig_bridge.yaml"


def test_lvdt_amplifier_maps_plus_minus_ten_volts_onto_the_adc_range():
    amp = Conditioning(gain=0.25, offset_v=2.5, vref_v=5.0)
    assert amp.volts_to_counts(-10.0) == (0, False)
    assert amp.volts_to_counts(10.0) == (4095, False)
    assert amp.volts_to_counts(12.0) == (4095, True)
    lo, hi = amp.signal_range_v()
    assert lo == pytest.approx(-10.0) and hi == pytest.approx(10.0)


def test_counts_to_volts_inverts_volts_to_counts_within_half_a_count():
    amp = Conditioning(gain=0.25, offset_v=2.5)
    for v in (-9.3, -1.0, 0.0, 0.37, 7.9):
        c, _ = amp.volts_to_counts(v)
        # tolerance: quantisation, half a count at the transducer
        assert abs(amp.counts_to_volts(c) - v) <= amp.volts_per_count / 2 + 1e-12


def test_pressure_transducer_passes_straight_through():
    amp = Conditioning(gain=1.0, offset_v=0.0)
    c, _ = amp.volts_to_counts(3.0)
    assert amp.counts_to_volts(c) == pytest.approx(3.0, abs=amp.volts_per_count / 2)


def test_drive_output_zero_is_mid_scale_and_sign_is_kept():
    drive = ScaledOutput(Conditioning(0.25, 2.5), si_per_volt=41.8879)
    assert drive.zero_counts() in (2047, 2048)
    assert drive.to_si(drive.to_counts(100.0)[0]) == pytest.approx(100.0, abs=drive.si_per_count)
    assert drive.to_si(drive.to_counts(-100.0)[0]) < 0


def test_non_finite_values_are_refused_with_a_clear_error():
    with pytest.raises(ScalingError, match="nan"):
        Conditioning(0.25, 2.5).volts_to_counts(math.nan)


def test_installed_config_file_is_valid():
    cfg = load_bridge_config(CONFIG)
    assert cfg.scaling.inputs.lvdt_left.gain == pytest.approx(5 / 12)  # ±6 V → 0–5 V (RIG.md §1)
    assert cfg.command_timeout_s > 0


def test_a_misspelt_key_is_rejected_with_file_and_line(tmp_path):
    text = CONFIG.read_text().replace("link_timeout_s:", "link_timout_s:")
    bad = tmp_path / "rig_bridge.yaml"
    bad.write_text(text)
    with pytest.raises(ParameterFileError, match=r"rig_bridge.yaml:\d+: unknown key 'link_timout_s'"):
        load_bridge_config(bad)


def test_a_zero_gain_is_rejected(tmp_path):
    text = CONFIG.read_text().replace("lvdt_right:     {gain: 0.4166666666666667", "lvdt_right:     {gain: 0")
    bad = tmp_path / "rig_bridge.yaml"
    bad.write_text(text)
    with pytest.raises(ParameterFileError, match="channels.lvdt_right.gain"):
        load_bridge_config(bad)
