"""The host-built firmware's simulated analog front end (ahis_rig_bridge.analog_front_end), without the firmware."""
from __future__ import annotations

import pytest

from ahis_rig_bridge.analog_front_end import SPARE_CHANNEL_COUNTS, AnalogFrontEnd, FrontEndError, main
from ahis_rig_bridge.config import load_bridge_config
from ahis_rig_bridge.core.model import make_model
from ahis_rig_bridge.fake_device import default_config_path


@pytest.fixture
def front_end() -> AnalogFrontEnd:
    cfg = load_bridge_config(default_config_path())
    return AnalogFrontEnd(cfg.scaling, make_model("identified", noise=False))


def test_conversions_repeat_each_sample_per_sequence_with_spare_channels_mid_scale(front_end):
    front_end.configure(6, 4, 1000)
    words = front_end.conversions()
    assert len(words) == 24
    assert words[:6] * 4 == words                 # the same voltages converted four times, sequence by sequence
    assert words[4:6] == [SPARE_CHANNEL_COUNTS] * 2
    assert all(0 <= w <= 4095 for w in words)


def test_dac_codes_become_the_drive_and_servo_commands_through_the_amplifiers(front_end):
    sc = front_end.scaling
    front_end.apply_dac(sc.motor_drive.zero_counts(), sc.disturbance.zero_counts())
    assert (front_end.motor_speed_rad_s, front_end.roll_moment_nm) == (0.0, 0.0)   # the zero codes are zero
    code, _ = sc.disturbance.to_counts(400.0)
    front_end.apply_dac(sc.motor_drive.zero_counts(), code)
    # one DAC count of the servo command is 0.98 N·m (RIG_BRIDGE_PROTOCOL.md §3)
    assert front_end.roll_moment_nm == pytest.approx(400.0, abs=sc.disturbance.si_per_count)


def test_front_end_refuses_a_channel_layout_it_cannot_serve(front_end):
    with pytest.raises(FrontEndError, match="3 channels"):
        front_end.configure(3, 4, 1000)
    with pytest.raises(FrontEndError):
        front_end.configure(4, 0, 1000)


def test_missing_firmware_binary_is_a_clear_error(tmp_path, capsys):
    assert main(["--firmware", str(tmp_path / "nope"), "--", "--link", str(tmp_path / "tty")]) == 2
    assert "not found" in capsys.readouterr().err
