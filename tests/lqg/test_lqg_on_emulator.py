"""The compensator core in closed loop with the plant engineer's emulator core (no ROS).

Same tick order as lockstep (ARCHITECTURE.md): sample frame k → calibrate the LVDTs
→ compensator tick → command held over [t_k, t_k+1). Sensor noise on (30 dB SNR).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from ahis_lqg.core import compensator as core
from ahis_lqg.core import presets
from ahis_lqg.core.models import twin_channels
from ahis_lqg.core.predict import attenuation_at
from ahis_plant_sim.core.parameters import default_rig_parameters
from ahis_plant_sim.core.rig import RigEmulator
from ahis_plant_sim.core.sensors import SensorConfig

TS = 1e-3
F_RES_HZ = 2.1           # twin's roll resonance (RIG.md §8: 2.1–2.3 Hz)
MOMENT_NM = 30.0
N_TICKS = 9000           # 9 s: ≥ 5 s settle, then 4 s = 8.4 periods analysed


def roll_amplitude(name: str | None, seed: int = 3, mode: str = "lqg") -> float:
    """Amplitude [rad] of the roll at F_RES_HZ (least-squares sine fit of the measured roll)."""
    cfg = SensorConfig()
    emu = RigEmulator("identified", default_rig_parameters(), cfg, seed=seed)
    law = core.lqg_law_for(name or "moderate", TS)[0]
    comp = core.build({}, TS, law)
    if name is not None:
        comp.set_mode(mode)
        comp.arm(True)
    roll = np.empty(N_TICKS)
    for k in range(N_TICKS):
        v = emu.sample()
        roll[k], _ = cfg.roll_and_bounce(cfg.lvdt_displacement(v[0]), cfg.lvdt_displacement(v[1]))
        emu.set_motor_speed_command(comp.tick_si(roll[k]).motor_speed_rad_s)
        emu.set_roll_moment_command(MOMENT_NM * math.sin(2 * math.pi * F_RES_HZ * k * TS))
        emu.step()
    t = np.arange(N_TICKS)[5000:] * TS
    basis = np.column_stack([np.sin(2 * np.pi * F_RES_HZ * t), np.cos(2 * np.pi * F_RES_HZ * t), np.ones_like(t), t])
    coef, *_ = np.linalg.lstsq(basis, roll[5000:], rcond=None)
    return float(np.hypot(coef[0], coef[1]))


@pytest.fixture(scope="module")
def amplitudes():
    return {name: roll_amplitude(name) for name in (None, "moderate", "aggressive")}


def test_lqg_reduces_the_resonant_roll_and_aggressive_more_than_moderate(amplitudes):
    assert amplitudes["moderate"] < amplitudes[None]
    assert amplitudes["aggressive"] < amplitudes["moderate"]


@pytest.mark.parametrize("name", ["moderate", "aggressive"])
def test_measured_attenuation_is_within_1_db_of_the_prediction(amplitudes, name):
    measured = 20 * np.log10(amplitudes[None] / amplitudes[name])
    predicted = attenuation_at(twin_channels(), presets.preset_design(name).compensator_ss(), TS, F_RES_HZ)
    # 1 dB: the figure; covers noise, quantisation and the finite record
    assert measured == pytest.approx(predicted, abs=1.0), (measured, predicted)


def test_integral_baseline_has_the_right_feedback_sign_and_reduces_the_roll(amplitudes):
    assert roll_amplitude("moderate", mode="integral") < amplitudes[None]
