"""The stepping emulator: exact discretisation, determinism, limits, bad commands, stops."""
from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from ahis_common.limits import MAX_MOTOR_SPEED_RAD_S, MAX_ROLL_MOMENT_NM, limit_bit
from ahis_plant_sim.core.lti import zoh_matrices
from ahis_plant_sim.core.parameters import RigParameters
from ahis_plant_sim.core.rig import RigEmulator
from ahis_plant_sim.core.sensors import SensorConfig

P = RigParameters()


@pytest.mark.parametrize("model", ["identified", "physical"])
def test_zoh_step_equals_the_exact_continuous_solution_for_held_inputs(model):
    emu = RigEmulator(model, P, SensorConfig())
    A, B = emu.model.A, emu.model.B
    Phi, Gamma = zoh_matrices(A, B, 1e-3)
    np.testing.assert_allclose(Phi, scipy.linalg.expm(A * 1e-3), rtol=1e-12, atol=1e-14)
    # ten ZOH sub-steps of 0.1 ms with the same held input give the same tick (exactness)
    Phi10, Gamma10 = zoh_matrices(A, B, 1e-4)
    x, u = np.random.default_rng(0).standard_normal(A.shape[0]), np.array([3.0, 40.0])
    x_fine = x.copy()
    for _ in range(10):
        x_fine = Phi10 @ x_fine + Gamma10 @ u
    np.testing.assert_allclose(Phi @ x + Gamma @ u, x_fine, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("model", ["identified", "physical"])
def test_discretised_models_are_stable_apart_from_the_actuator_integrator(model):
    emu = RigEmulator(model, P, SensorConfig())
    mags = np.sort(np.abs(np.linalg.eigvals(emu.discrete.A)))
    assert mags[-1] == pytest.approx(1.0) and mags[-2] < 1.0


def _run(seed: int, n: int = 2000, model: str = "identified"):
    emu = RigEmulator(model, P, SensorConfig(), seed=seed)
    out = []
    for k in range(n):
        out.append(list(emu.sample()))
        emu.set_motor_speed_command(20 * math.sin(2 * math.pi * 1.3 * k * 1e-3))
        emu.set_roll_moment_command(100.0 * math.sin(2 * math.pi * 2.0 * k * 1e-3))
        emu.step()
    return np.array(out)


def test_same_seed_gives_identical_samples_and_another_seed_differs():
    a, b, c = _run(3), _run(3), _run(4)
    np.testing.assert_array_equal(a, b)
    assert np.any(a != c)


def test_non_finite_commands_are_ignored_and_counted():
    emu = RigEmulator("identified", P, SensorConfig())
    assert emu.set_motor_speed_command(5.0)
    assert not emu.set_motor_speed_command(float("nan"))
    assert not emu.set_roll_moment_command(float("inf"))
    assert emu.rejected_commands == 2 and emu.motor_speed_command_rad_s == 5.0


def test_a_roll_moment_command_past_the_actuator_limit_is_held_at_it():
    emu = RigEmulator("identified", P, SensorConfig())
    assert emu.set_roll_moment_command(1e6)
    assert emu.roll_moment_command_nm == MAX_ROLL_MOMENT_NM
    emu.set_roll_moment_command(-1e6)
    assert emu.roll_moment_command_nm == -MAX_ROLL_MOMENT_NM


def test_commands_past_the_speed_limit_are_saturated_and_flagged():
    emu = RigEmulator("identified", P, SensorConfig())
    emu.set_motor_speed_command(10 * MAX_MOTOR_SPEED_RAD_S)
    for _ in range(2000):
        emu.step()
    assert emu.truth.motor_speed_rad_s <= MAX_MOTOR_SPEED_RAD_S * (1 + 1e-12)
    assert emu.truth.limit_flags & limit_bit("volumetric_flow")
    assert emu.truth.motor_speed_command_rad_s == 10 * MAX_MOTOR_SPEED_RAD_S   # as received


@pytest.mark.parametrize("sign", [1, -1])
def test_actuator_stops_at_its_displacement_limit_and_is_never_integrated_past(sign):
    emu = RigEmulator("identified", P, SensorConfig())
    emu.set_motor_speed_command(sign * MAX_MOTOR_SPEED_RAD_S)
    peak = 0.0
    for _ in range(3000):   # 0.278 m/s reaches 100 mm in ≈ 0.45 s
        emu.step()
        peak = max(peak, abs(emu.truth.actuator_displacement_m))
    assert peak <= 0.1 + 1e-12
    assert emu.truth.limit_flags & limit_bit("actuator_displacement")
    emu.set_motor_speed_command(-sign * 10.0)   # backing off works at once
    emu.step()
    emu.step()
    assert abs(emu.truth.actuator_displacement_m) < 0.1


def test_a_stop_forces_zero_motor_speed_whatever_the_command():
    emu = RigEmulator("identified", P, SensorConfig())
    emu.set_motor_speed_command(100.0)
    for _ in range(500):
        emu.step()
    assert emu.truth.motor_speed_rad_s > 50
    emu.stop_reason = "safety: test"
    for _ in range(2000):   # drive filter τ = 91 ms: e^-22 after 2 s
        emu.step()
    assert abs(emu.truth.motor_speed_rad_s) < 1e-3


def test_physical_model_reads_the_working_pressure_at_rest():
    emu = RigEmulator("physical", P, SensorConfig(noise_enabled=False))
    v = emu.sample()
    cfg = emu.sensors.config
    assert cfg.pressure(v[2], "left") == pytest.approx(P.P, abs=25e5 * cfg.pressure_range.lsb_v)
    assert emu.sensors.saturated_channels == 0
