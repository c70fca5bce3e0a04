"""Design core: Riccati residuals, Kalman gain, presets, reduction, placement, predictions (no ROS)."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from ahis_lqg.core import design as dz
from ahis_lqg.core import presets
from ahis_lqg.core.models import eq_8_2, identified_h, twin_channels
from ahis_lqg.core.predict import attenuation_at, predict, step_response

TS = 1e-3
RICCATI_TOL = 1e-8  # issue's acceptance figure (relative residual)


class TestRiccati:
    @pytest.mark.parametrize("q44", [1e5, 1e7])
    def test_continuous_lqr_residual_is_below_1e_8_relative(self, q44):
        res = dz.lqr(eq_8_2(), np.diag([1, 1, 1e3, q44]), [[1.0]])
        assert res.residual < RICCATI_TOL
        assert np.all(np.real(res.poles) < 0)

    def test_discrete_lqr_residual_is_below_1e_8_relative(self):
        d = dz.c2d_zoh(eq_8_2(), TS)
        res = dz.dlqr(d, np.diag([1, 1, 1, 1e5]), [[1.0]])
        assert res.residual < RICCATI_TOL
        assert np.max(np.abs(res.poles)) < 1

    def test_lqr_with_cross_term_matches_scipy_solution(self):
        m = eq_8_2()
        N = np.array([[0.1], [0.0], [0.0], [0.0]])
        res = dz.lqr(m, np.eye(4), [[1.0]], N)
        S = sla.solve_continuous_are(m.A, m.B, np.eye(4), [[1.0]], s=N)
        np.testing.assert_allclose(res.K, (m.B.T @ S + N.T), rtol=1e-10)  # R = 1

    def test_fourth_gain_is_sqrt_q44_either_q33(self):
        # RIG.md §7 note: "The fourth gain is √q44 either way" (the exact integrator state)
        for q33 in (1.0, 1e3):
            for q44 in (1e5, 1e7):
                K = dz.lqr(eq_8_2(), np.diag([1, 1, q33, q44]), [[1]]).K
                assert K[0, 3] == pytest.approx(np.sqrt(q44), rel=1e-6)

    def test_printed_q33_gives_larger_first_three_gains(self):
        k1 = dz.lqr(eq_8_2(), np.diag([1, 1, 1, 1e5]), [[1]]).K
        k3 = dz.lqr(eq_8_2(), np.diag([1, 1, 1e3, 1e5]), [[1]]).K
        assert np.all(k3[0, :3] > k1[0, :3] * 1.1)

    def test_unstabilisable_model_raises_design_error(self):
        m = dz.as_state_space([[1.0, 0], [0, 2.0]], [[1.0], [0.0]], [[1.0, 1.0]])
        with pytest.raises(dz.DesignError):
            dz.lqr(m, np.eye(2), [[1.0]])


class TestKalman:
    @pytest.mark.parametrize("qn,rn", [(1.0, 1e5), presets.sensor_noise()])
    def test_discrete_kalman_gain_satisfies_its_riccati_equation(self, qn, rn):
        d = dz.c2d_zoh(eq_8_2(), TS)
        k = dz.dkalman(d, [[qn]], [[rn]])
        A, C, G = d.A, d.C, d.B
        P = k.P
        S = C @ P @ C.T + rn
        lhs = A @ P @ A.T - A @ P @ C.T @ np.linalg.solve(S, C @ P @ A.T) + qn * G @ G.T
        assert np.linalg.norm(lhs - P) / np.linalg.norm(P) < RICCATI_TOL
        np.testing.assert_allclose(k.M, P @ C.T / S, rtol=1e-12)
        np.testing.assert_allclose(k.L, A @ k.M, rtol=1e-10)   # Nn = 0: predictor gain = Ad M
        assert np.max(np.abs(k.estimator_poles)) < 1

    def test_predictor_gain_matches_python_control_dlqe(self):
        import control
        d = dz.c2d_zoh(eq_8_2(), TS)
        qn, rn = presets.sensor_noise()
        k = dz.dkalman(d, [[qn]], [[rn]])
        L, P, _ = control.dlqe(d.A, d.B, d.C, [[qn]], [[rn]])
        np.testing.assert_allclose(k.L, L, rtol=1e-6)   # solvers differ; 1e-6 is far below any design effect

    def test_printed_noise_gives_order_1e_6_gain(self):
        # RIG.md §7 note: with Qn = 1, Rn = 1e5 the gain is of order 1e-6
        d = presets.preset_design("moderate", noise="printed")
        assert 1e-7 < np.max(np.abs(d.M)) < 1e-5

    def test_cross_correlation_changes_the_predictor_but_not_the_measurement_form(self):
        d = dz.c2d_zoh(eq_8_2(), TS)
        k0 = dz.dkalman(d, [[100.0]], [[0.1]])
        k1 = dz.dkalman(d, [[100.0]], [[0.1]], Nn=[[1.0]])
        assert not np.allclose(k0.L, k1.L)
        assert k1.residual < RICCATI_TOL


class TestRealisations:
    def test_zoh_matches_scipy_cont2discrete(self):
        import scipy.signal as sig
        m = eq_8_2()
        d = dz.c2d_zoh(m, TS)
        Ad, Bd, *_ = sig.cont2discrete((m.A, m.B, m.C, m.D), TS, method="zoh")
        np.testing.assert_allclose(d.A, Ad, atol=1e-14)
        np.testing.assert_allclose(d.B, Bd, atol=1e-14)

    def test_eq_8_2_has_the_opposite_sign_of_the_printed_h(self):
        num82, _ = dz.siso_tf(eq_8_2())
        numh, _ = dz.siso_tf(identified_h())
        assert np.trim_zeros(np.round(num82, 9), "f")[-1] < 0 < np.trim_zeros(numh, "f")[-1]

    def test_canonical_and_balanced_realisations_keep_the_transfer_function(self):
        m = identified_h()   # stable
        bal, hsv = dz.balanced(m)
        can = dz.canonical(m)
        w = 1j * np.array([1.0, 14.0, 60.0])
        def frf(s):
            return np.array([(s.C @ np.linalg.solve(x * np.eye(s.nstates) - s.A, s.B) + s.D)[0, 0] for x in w])
        np.testing.assert_allclose(frf(bal), frf(m), rtol=1e-8)
        np.testing.assert_allclose(frf(can), frf(m), rtol=1e-8)
        assert np.all(np.diff(hsv) <= 0)

    def test_balanced_truncation_of_physical_channel_keeps_two_dominant_states(self):
        full = presets.physical_actuator_to_roll()
        red, hsv = dz.balanced_truncation(full, 2)
        assert hsv[1] > 100 * hsv[2]    # RIG.md §5: two dominant states
        # reduced and full agree over the 0.1–10 Hz band of interest within 1 dB except near zeros
        w = 2j * np.pi * np.array([0.1, 1.0, 2.8])
        for x in w:
            g_full = (full.C @ np.linalg.solve(x * np.eye(full.nstates) - full.A, full.B))[0, 0]
            g_red = (red.C @ np.linalg.solve(x * np.eye(2) - red.A, red.B) + red.D)[0, 0]
            assert abs(20 * np.log10(abs(g_red / g_full))) < 1.0


class TestPlacement:
    def test_ackermann_places_the_requested_poles(self):
        m = eq_8_2()
        poles = [-5, -6, -7, -8]
        K = dz.acker(m.A, m.B, poles)
        np.testing.assert_allclose(np.sort(np.linalg.eigvals(m.A - m.B @ K).real), np.sort(poles), rtol=1e-6)

    def test_mimo_place_uses_scipy(self):
        A = np.diag([1.0, 2.0, 3.0])
        B = np.eye(3)[:, :2]
        B[2, 1] = 1.0
        K = dz.place(A, B, [-1, -2, -3])
        np.testing.assert_allclose(np.sort(np.linalg.eigvals(A - B @ K).real), [-3, -2, -1], atol=1e-8)

    def test_physical_lqr_has_real_closed_loop_poles_and_observer_at_200(self):
        d = presets.physical_lqr_design()
        assert d.lqr_residual < RICCATI_TOL
        assert np.all(np.abs(np.imag(d.closed_loop_poles)) < 1e-9)  # RIG.md §7: no overshoot
        assert np.all(np.real(d.closed_loop_poles) < 0)
        np.testing.assert_allclose(np.sort(np.real(d.observer_poles)), [-201, -200], rtol=1e-8)
        assert np.max(np.abs(np.imag(np.linalg.eigvals(d.reduced.A)))) > 10  # open loop lightly damped


class TestPresets:
    @pytest.mark.parametrize("name", ["moderate", "aggressive"])
    @pytest.mark.parametrize("noise", ["sensor", "printed"])
    def test_presets_give_stable_closed_loops_on_their_model_and_on_the_twin(self, name, noise):
        d = presets.preset_design(name, noise=noise)
        assert d.lqr_residual < RICCATI_TOL and d.kalman_residual < RICCATI_TOL
        assert predict(twin_channels(), d.compensator_ss(), TS).closed_loop_stable

    def test_feedback_sign_on_the_twin_attenuates_and_the_flipped_sign_does_not(self):
        d = presets.preset_design("moderate")
        Ac, Bc, Cc, Dc = d.compensator_ss()
        f = twin_channels()
        p = predict(f, (Ac, Bc, Cc, Dc), TS)
        assert p.peak_attenuation_db > 1.0
        flipped = predict(f, (Ac, Bc, -Cc, -Dc), TS)
        assert not flipped.closed_loop_stable or flipped.peak_attenuation_db < 0

    def test_aggressive_attenuates_more_than_moderate_on_the_twin(self):
        f = twin_channels()
        am = predict(f, presets.preset_design("moderate").compensator_ss(), TS)
        aa = predict(f, presets.preset_design("aggressive").compensator_ss(), TS)
        assert aa.peak_attenuation_db > am.peak_attenuation_db > 0

    def test_printed_noise_predicts_almost_no_attenuation(self):
        a = predict(twin_channels(), presets.preset_design("aggressive", noise="printed").compensator_ss(), TS)
        assert abs(a.peak_attenuation_db) < 0.1

    def test_unknown_preset_is_an_error_naming_the_known_ones(self):
        with pytest.raises(presets.UnknownPresetError, match="moderate"):
            presets.preset_design("wild")

    def test_attenuation_at_matches_the_frf_point(self):
        d = presets.preset_design("moderate")
        p = predict(twin_channels(), d.compensator_ss(), TS, freq_hz=np.array([2.1]))
        assert attenuation_at(twin_channels(), d.compensator_ss(), TS, 2.1) == pytest.approx(
            p.attenuation_db[0], abs=1e-9)

    def test_closed_loop_step_response_settles_lower_than_open_loop(self):
        d = presets.preset_design("aggressive")
        _, y_open = step_response(twin_channels(), None, TS, 3.0)
        _, y_closed = step_response(twin_channels(), d.compensator_ss(), TS, 3.0)
        assert np.max(np.abs(y_closed)) < np.max(np.abs(y_open))
