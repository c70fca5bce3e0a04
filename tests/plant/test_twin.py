"""The digital twin (RIG.md §8) discretised at 1 kHz against the identified transfer functions,
and its command sign against the eq 8.2 controller model (RIG.md §7 notes)."""
from __future__ import annotations

import numpy as np
import pytest

from ahis_common.model_units import MOTOR_RAD_S_PER_COMMAND_UNIT
from ahis_plant_sim.core import rig, twin
from ahis_plant_sim.core.lti import discretise, frequency_response, linear_model, num_den, siso_response

TS = 1e-3
FREQ_HZ = np.linspace(0.1, 10.0, 100)        # the band of interest, 0.1 Hz steps (RIG.md §10)
HOLD = np.exp(-1j * np.pi * FREQ_HZ * TS)    # the command's zero-order hold: half a sample of delay
O = {name: i for i, name in enumerate(rig.OUTPUTS)}


@pytest.fixture(scope="module")
def frf():
    """Discrete FRFs of the twin from (motor command, moment command) to every output (SI)."""
    G = frequency_response(discretise(rig.identified_model(), TS), FREQ_HZ)
    return G[:, :, 0], G[:, :, 1]


def _db_deg(measured: np.ndarray, reference: np.ndarray) -> tuple[float, float]:
    ratio = measured / reference
    return float(np.abs(20 * np.log10(np.abs(ratio))).max()), float(np.abs(np.degrees(np.angle(ratio))).max())


# 0.1 dB and 1° below 10 Hz (the criterion). Channels driven by the held command are
# compared with the hold's known half-sample delay e^{-jωTs/2} included (≤ 1.8° at 10 Hz, it is
# part of any sampled rig, not of the model); ratios of two sampled outputs need no correction.
def test_command_to_actuator_displacement_matches_the_identified_channel(frf):
    cmd, _ = frf
    research = cmd[:, O["actuator_displacement"]] * 1e3 * MOTOR_RAD_S_PER_COMMAND_UNIT  # mm per command unit
    db, deg = _db_deg(research, siso_response(twin.COMMAND_TO_DISPLACEMENT, FREQ_HZ) * HOLD)
    assert db < 0.1 and deg < 1.0


def test_actuator_displacement_to_roll_matches_the_identified_channel(frf):
    cmd, _ = frf
    ratio = (cmd[:, O["roll_angle"]] * 1e3) / (cmd[:, O["actuator_displacement"]] * 1e3)  # mrad/mm
    db, deg = _db_deg(ratio, siso_response(twin.DISPLACEMENT_TO_ROLL, FREQ_HZ))
    assert db < 0.1 and deg < 1.0


def test_roll_moment_to_roll_matches_the_identified_channel(frf):
    _, mom = frf
    ratio = (mom[:, O["roll_angle"]] * 1e3) / (mom[:, O["roll_moment"]] * 1e-3)  # mrad per kN·m achieved
    db, deg = _db_deg(ratio, siso_response(twin.MOMENT_TO_ROLL, FREQ_HZ))
    assert db < 0.1 and deg < 1.0


def test_command_to_roll_chain_matches_the_product_of_identified_channels(frf):
    cmd, _ = frf
    research = cmd[:, O["roll_angle"]] * 1e3 * MOTOR_RAD_S_PER_COMMAND_UNIT
    db, deg = _db_deg(research, siso_response(twin.command_to_roll_chain(), FREQ_HZ) * HOLD)
    assert db < 0.1 and deg < 1.0


def test_pressure_channel_auxiliary_poles_stay_within_tolerance_below_10_hz(frf):
    num, den = num_den(twin.pressure_channel_proper())
    assert len(num) <= len(den)   # proper after the auxiliary poles
    db, deg = _db_deg(siso_response(twin.pressure_channel_proper(), FREQ_HZ),
                      siso_response(twin.DISPLACEMENT_TO_PRESSURE, FREQ_HZ))
    assert db < 0.1 and deg < 1.0
    # Sampled Δp/u: Δp follows the held command directly through the s² (fluid inertia) term
    # while u lags half a sample, so the sampled ratio is off by up to ωTs/2 = 1.8° at 10 Hz.
    cmd, _ = frf
    ratio = (cmd[:, O["differential_pressure"]] * 1e-5) / (cmd[:, O["actuator_displacement"]] * 1e3)
    db, deg = _db_deg(ratio, siso_response(twin.DISPLACEMENT_TO_PRESSURE, FREQ_HZ))
    assert db < 0.1 and deg < 2.0


def test_twin_command_to_roll_has_the_sign_of_the_eq_8_2_controller_model():
    m = twin.CONTROLLER_MODEL_EQ_8_2
    eq82 = linear_model(m["A"], m["B"], m["C"], m["D"])
    num, den = num_den(twin.command_to_roll_chain())
    f = np.array([0.02, 0.1, 0.5, 1.0])
    chain = siso_response(twin.command_to_roll_chain(), f)
    model = frequency_response(eq82, f)[:, 0, 0]
    # same sign: the two responses are within 90° of each other (an inverted sign gives ≈ 180°)
    assert np.all(np.abs(np.angle(chain / model, deg=True)) < 90)
    # and the low-frequency integrator gains lim s·G(s) are both negative (research units)
    s0 = 2j * np.pi * 1e-4
    assert (s0 * np.polyval(num, s0) / np.polyval(den, s0)).real < 0
    assert (s0 * eq82(s0)).real < 0
    # the printed direct fit (eq 8.1) has the opposite sign, which is why the twin does not use it
    direct = siso_response(twin.COMMAND_TO_ROLL_DIRECT, f)
    assert np.all(np.abs(np.angle(direct / model, deg=True)) > 90)


def test_twin_in_si_extends_the_actuator_and_rolls_right_for_positive_motor_speed():
    m = rig.identified_model()
    f = np.array([0.05])
    g = frequency_response(m, f)[0]
    # below the drive pole an integrator: phase ≈ −90° for a positive gain
    assert -100 < np.angle(g[O["actuator_displacement"], 0], deg=True) < -80
    assert -100 < np.angle(g[O["roll_angle"], 0], deg=True) < -80
