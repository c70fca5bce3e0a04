"""First-principles models against the equations of RIG.md §3–5."""
from __future__ import annotations

import numpy as np
import pytest

from ahis_plant_sim.core import physical
from ahis_plant_sim.core.lti import balanced_truncation, channel, frequency_response, hankel_singular_values
from ahis_plant_sim.core.parameters import RigParameters

P = RigParameters()


def test_half_car_mass_damping_stiffness_are_symmetric_positive_definite():
    hc = physical.half_car_matrices(P)
    for name in ("M", "C", "K"):
        mat = getattr(hc, name)
        np.testing.assert_array_equal(mat, mat.T, err_msg=name)
        assert np.all(np.linalg.eigvalsh(mat) > 0), name


def test_half_car_matrices_follow_eq_4_6_and_4_7_pattern():
    hc = physical.half_car_matrices(P)
    m_p, m_n = (P.m_s + P.I_s / P.b**2) / 4, (P.m_s - P.I_s / P.b**2) / 4
    np.testing.assert_allclose(hc.M, [[35, 0, 0, 0], [0, 35, 0, 0], [0, 0, m_p, m_n], [0, 0, m_n, m_p]])
    assert hc.K[0, 0] == P.k_s + P.k_t and hc.K[0, 2] == -P.k_s and hc.K[0, 1] == 0 and hc.K[2, 3] == 0
    # body kinetic energy: ½ m_s ẋ_s² + ½ I_s φ̇² in (x3, x4) coordinates (eq 4.6)
    v = np.array([0, 0, 0.3, -0.1])
    x_s_dot, phi_dot = (v[2] + v[3]) / 2, (v[3] - v[2]) / (2 * P.b)
    assert 0.5 * v @ hc.M @ v == pytest.approx(0.5 * P.m_s * x_s_dot**2 + 0.5 * P.I_s * phi_dot**2)


def test_his_coupling_is_symmetric_and_resists_roll_not_bounce():
    cp = physical.coupling_matrices(P)
    for name in ("M_h1", "C_h1", "K_h1"):
        mat = getattr(cp, name)
        np.testing.assert_allclose(mat, mat.T, rtol=1e-12, atol=1e-12 * abs(mat).max(), err_msg=name)
    bounce, roll = np.array([0, 0, 1, 1.0]), np.array([0, 0, -1, 1.0])
    # (K − K_h1): the HIS adds stiffness (a1+a2)²/c_h in roll, only (a1−a2)²/c_h in bounce
    assert -roll @ cp.K_h1 @ roll == pytest.approx(2 * (P.a1 + P.a2) ** 2 / P.c_h)
    assert -bounce @ cp.K_h1 @ bounce == pytest.approx(2 * (P.a1 - P.a2) ** 2 / P.c_h)


def test_hydraulic_matrices_have_eq_4_27_structure():
    hy = physical.hydraulic_matrices(P)
    assert hy.S_h.shape == hy.R_h.shape == hy.I_h.shape == (4, 3)
    np.testing.assert_allclose(hy.S_h[0], hy.S_h[3])      # upper-left ~ lower-right chamber
    np.testing.assert_allclose(hy.S_h[1], hy.S_h[2])
    np.testing.assert_array_equal(hy.I_h[:2], 0)           # no inertance term on p1, p2


def test_dc_gains_of_state_space_and_transfer_function_forms_agree():
    ss = physical.his_state_space(P, active=True)
    tf_dc = physical.his_transfer_function_response(P, 0.0)[0]
    # exact linear algebra on both sides: agreement to rounding (rtol 1e-9); entries that are zero in
    # exact arithmetic come out at the rounding level of the O(1) entries (~1e-14), hence atol 1e-12
    np.testing.assert_allclose(ss.dcgain(), tf_dc.real, rtol=1e-9, atol=1e-12)
    assert np.all(tf_dc.imag == 0)


def test_transfer_function_form_adds_fluid_inertia_only_away_from_dc():
    ss = physical.his_state_space(P, active=True)
    f = np.array([0.01, 10.0, 50.0])
    g_tf = physical.his_transfer_function_response(P, 2j * np.pi * f)[:, 3, 3]
    g_ss = frequency_response(ss, f)[:, 3, 3]
    assert abs(g_tf[0] / g_ss[0] - 1) < 1e-3            # R1, R2 vanish as s -> 0
    assert abs(g_tf[2] / g_ss[2] - 1) > 1e-3             # and matter at high frequency


def test_passive_and_active_his_differ_only_in_the_actuator_column():
    active, passive = physical.his_state_space(P, True), physical.his_state_space(P, False)
    np.testing.assert_array_equal(active.A, passive.A)
    np.testing.assert_array_equal(active.C, passive.C)
    np.testing.assert_array_equal(active.B[:, :3], passive.B)
    assert passive.B.shape[1] == 3 and np.abs(active.B[:, 3]).max() > 0
    # positive actuator displacement rolls the body to the right (φ_s > 0)
    assert active.dcgain()[3, 3] > 0


def _mode_near(poles: np.ndarray, omega: float) -> complex:
    upper = poles[poles.imag > 0]
    return upper[np.argmin(abs(upper.imag - omega))]


def test_bare_rig_bounce_mode_agrees_with_the_free_vibration_figure():
    # RIG.md §2: bounce decay 0.507 1/s at 8.726 rad/s (free vibration of the bare rig =
    # the conventional half-car). Model: σ = 0.427 1/s, ω_d = 8.669 rad/s. Frequency within
    # 1 % (springs and masses are measured); decay within 20 % (c_s is an "equivalent" estimate).
    pole = _mode_near(physical.conventional_half_car(P).poles(), 8.726)
    assert abs(pole.imag / 8.726 - 1) < 0.01
    assert abs(-pole.real / 0.507 - 1) < 0.20


def test_passive_his_roll_resonance_is_the_source_s_17_5_rad_s():
    # RIG.md §10: "a sine at the passive system's resonance (17.5 rad/s)"; 1 % tolerance
    pole = _mode_near(physical.his_state_space(P, False).poles(), 17.5)
    assert abs(pole.imag / 17.5 - 1) < 0.01


def test_actuator_to_roll_channel_has_two_dominant_hankel_states_and_reduces_to_order_2():
    chan = channel(physical.his_state_space(P), "phi_s", "dx_a")
    hsv = hankel_singular_values(chan)
    assert hsv[1] / hsv[2] > 100         # RIG.md §5: two dominant states
    red = balanced_truncation(chan, 2)
    f = np.logspace(-1, 1, 60)
    full, reduced = frequency_response(chan, f)[:, 0, 0], frequency_response(red, f)[:, 0, 0]
    # 0.1-10 Hz band of interest: the balanced-truncation bound ‖G − G_r‖∞ ≤ 2 Σ_{i>2} σ_i
    assert np.abs(reduced - full).max() <= 2 * hsv[2:].sum()
    peak = np.abs(full).max()
    assert np.abs(reduced - full).max() < 0.05 * peak   # i.e. a few % of the resonance peak
