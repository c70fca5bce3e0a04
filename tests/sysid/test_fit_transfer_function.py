"""Transfer-function fitting to FRF points: reference tables (RIG.md §11), Monte Carlo, bad input."""
from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ahis_plant_sim.core.lti import num_den, siso_response, transfer_function
from ahis_sysid.core.errors import FitError
from ahis_sysid.core.frf import FrfTable, read_frf_csv
from ahis_sysid.core.tf_fit import fit_statistics, fit_transfer_function, point_weights, select_order


@pytest.fixture(scope="module")
def speed_to_displacement(shared_dir):
    return read_frf_csv(shared_dir / "spec" / "data" / "actuator_speed_to_displacement.csv")


@pytest.fixture(scope="module")
def displacement_to_roll(shared_dir):
    return read_frf_csv(shared_dir / "spec" / "data" / "actuator_displacement_to_roll.csv")


class TestReferenceTables:
    """RIG.md §11. The tables are rounded to 0.1 dB / 0.1° and the reported models to 4 digits,
    so coefficients and statistics are compared at 1 % (the rounding alone moves the reported
    model's own MSE on these tables by 0.6 %)."""

    def test_statistics_definition_reproduces_the_reported_mse_of_the_reported_models(
            self, speed_to_displacement, displacement_to_roll):
        for table, num, den, d, mse, fpe in (
                (speed_to_displacement, [-5.95], [1, 10.96, 5.859e-11], 3, 0.0002849, 0.0003111),
                (displacement_to_roll, [12.55, 565.8], [1, 1.336, 165.8], 4, 4.293, 4.885)):
            model = transfer_function(num, den)
            stats = fit_statistics(table.response, model(1j * table.omega_rad_s), d)
            assert stats.mse == pytest.approx(mse, rel=0.01)
            assert stats.fpe == pytest.approx(fpe, rel=0.01)

    def test_displacement_to_roll_lands_on_the_reported_model(self, displacement_to_roll):
        fit = fit_transfer_function(displacement_to_roll, 2, 1)
        assert_allclose(fit.num, [12.55, 565.8], rtol=0.01)
        assert_allclose(fit.den, [1, 1.336, 165.8], rtol=0.01)
        assert fit.statistics.mse == pytest.approx(4.293, rel=0.01)
        assert fit.statistics.fpe == pytest.approx(4.885, rel=0.01)
        # RIG's fit % formula is "≈" MATLAB's; ours gives 81.67 against the reported 81.05
        assert fit.statistics.fit_percent == pytest.approx(81.05, abs=1.0)
        assert fit.stable and not fit.marginal and fit.unconstrained is None

    def test_speed_to_displacement_unconstrained_optimum_has_the_small_unstable_pole(self, speed_to_displacement):
        fit = fit_transfer_function(speed_to_displacement, 2, 0, enforce_stability=False)
        poles = np.sort(fit.poles.real)
        assert 0.01 < poles[-1] < 0.04          # RIG.md §11: "a slightly unstable pole near +0.02"
        assert poles[0] == pytest.approx(-10.96, rel=0.01)
        assert fit.num[0] == pytest.approx(-5.95, rel=0.01)
        assert not fit.stable

    def test_speed_to_displacement_stable_fit_is_the_best_stable_one(self, speed_to_displacement):
        fit = fit_transfer_function(speed_to_displacement, 2, 0)
        reported = transfer_function([-5.95], [1, 10.96, 5.859e-11])
        reported_mse = fit_statistics(speed_to_displacement.response,
                                      reported(1j * speed_to_displacement.omega_rad_s), 3).mse
        assert fit.stable and fit.marginal                 # the bound is active: a pole at s = 0
        assert abs(fit.den[-1]) < 1e-9
        assert fit.statistics.mse < reported_mse            # "slightly better" than the reported model
        assert fit.statistics.mse == pytest.approx(0.0002849, rel=0.05)
        assert fit.unconstrained is not None and fit.unconstrained.statistics.mse < fit.statistics.mse


def _noisy_table(model, freq_hz: np.ndarray, sigma: float, rng) -> FrfTable:
    G = siso_response(model, freq_hz)
    noise = rng.normal(0, sigma / math.sqrt(2), G.size) + 1j * rng.normal(0, sigma / math.sqrt(2), G.size)
    return FrfTable(freq_hz, G + noise)


class TestMonteCarlo:
    def test_coefficients_fall_within_their_standard_errors_at_the_expected_rate(self):
        """200 noisy FRFs of a known roll-like model: |θ̂ − θ| ≤ 1 SE in ≈68 % of runs,
        ≤ 2 SE in ≈95 %. With 200 runs the binomial spread of a 68 % rate is 3.3 %, so the
        accepted band 0.55–0.80 is about ±4σ; ≥ 0.88 for the 2-SE rate likewise."""
        rng = np.random.default_rng(20261213)
        true = transfer_function([12.55, 565.8], [1, 1.336, 165.8])
        freq = np.arange(1, 32) * 0.1
        theta = np.concatenate([num_den(true)[0], num_den(true)[1][1:]])
        within1 = np.zeros(theta.size)
        within2 = np.zeros(theta.size)
        runs = 200
        for _ in range(runs):
            fit = fit_transfer_function(_noisy_table(true, freq, 2.0, rng), 2, 1)
            est = np.concatenate([fit.num, fit.den[1:]])
            se = np.concatenate([fit.num_std, fit.den_std])
            within1 += np.abs(est - theta) <= se
            within2 += np.abs(est - theta) <= 2 * se
        rate1, rate2 = within1 / runs, within2 / runs
        assert np.all((rate1 > 0.55) & (rate1 < 0.80)), rate1
        assert np.all(rate2 > 0.88), rate2


class TestFitBehaviour:
    def test_exact_data_gives_the_model_back(self):
        true = transfer_function([100.5, 6330], [1, 14.58, 190.3, 2280, 24.69])
        table = FrfTable(np.geomspace(0.05, 20, 60), siso_response(true, np.geomspace(0.05, 20, 60)))
        fit = fit_transfer_function(table, 4, 1)
        assert_allclose(fit.den, num_den(true)[1], rtol=1e-5)   # noise-free: only solver tolerance
        assert_allclose(fit.num, num_den(true)[0], rtol=1e-5)
        assert fit.statistics.fit_percent > 99.999

    def test_order_selection_by_fpe_finds_the_true_orders(self):
        rng = np.random.default_rng(1)
        true = transfer_function([-97.64, 1.063e4], [1, 1.547, 176.7])
        table = _noisy_table(true, np.geomspace(0.1, 10, 40), 0.5, rng)
        sel = select_order(table, range(1, 4))
        assert (sel.best.n_poles, sel.best.n_zeros) == (2, 1)
        sel_aic = select_order(table, range(1, 4), criterion="aic")
        assert (sel_aic.best.n_poles, sel_aic.best.n_zeros) == (2, 1)

    def test_weights_downweight_a_corrupted_point(self):
        true = transfer_function([12.55, 565.8], [1, 1.336, 165.8])
        freq = np.arange(1, 32) * 0.1
        G = siso_response(true, freq)
        G[5] *= 3.0
        w = np.ones(freq.size)
        w[5] = 1e-8
        fit_w = fit_transfer_function(FrfTable(freq, G), 2, 1, weights=w)
        fit_u = fit_transfer_function(FrfTable(freq, G), 2, 1)
        err = lambda f: np.max(np.abs(f.den - num_den(true)[1]) / num_den(true)[1])  # noqa: E731
        assert err(fit_w) < 1e-4 < err(fit_u)

    def test_more_parameters_than_data_is_an_error_naming_the_counts(self):
        table = FrfTable([1.0, 2.0], [1.0 + 0j, 0.5j])
        with pytest.raises(FitError, match=r"need 5 coefficients but 2 FRF points give only 4 real values"):
            fit_transfer_function(table, 3, 1)

    def test_bad_orders_and_weights_are_errors(self):
        table = FrfTable(np.arange(1, 11) * 1.0, np.ones(10) + 0j)
        with pytest.raises(FitError, match="orders"):
            fit_transfer_function(table, -1, 0)
        with pytest.raises(FitError, match="weights"):
            fit_transfer_function(table, 1, 0, weights=np.full(10, np.nan))

    def test_point_weights_are_inverse_variances_floored_and_need_std_only_when_asked(self):
        f = np.array([1.0, 2.0, 3.0])
        table = FrfTable(f, np.array([1.0, 2.0, 4.0]) + 0j, std_magnitude_db=np.array([0.1, 0.2, 0.0]),
                         std_phase_deg=np.zeros(3))
        sigma = table.sigma_complex()
        w = point_weights(table)
        # exact up to rounding: the first two are 1/σ², the exact third point gets the 1e-3·median floor
        assert_allclose(w[:2], 1.0 / sigma[:2] ** 2, rtol=1e-12)
        assert_allclose(w[2], 1.0 / (1e-3 * np.median(sigma)) ** 2, rtol=1e-12)
        assert point_weights(table, "none") is None
        bare = FrfTable(f, np.ones(3) + 0j)
        assert point_weights(bare) is None and point_weights(bare, "none") is None
        with pytest.raises(FitError, match="std columns"):
            point_weights(bare, "std")
        with pytest.raises(FitError, match="weights must be one of"):
            point_weights(table, "sigma")


def test_tf_text_writes_a_python_control_model_as_it_writes_a_fit():
    """The report states the twins beside the fits, in the same form (numpy scalars' reprs
    must not leak into the text)."""
    import control
    from ahis_sysid.core.report import tf_text
    model = control.tf(np.array([-97.64, 10630.0]), np.array([1.0, 1.547, 176.7]))
    assert tf_text(model) == "(-97.64 s + 1.063e+04) / (s^2 + 1.547 s + 176.7)"
    # what a conversion leaves of an exact zero (the twin's integrator) is not a term
    integrator = control.tf([-74.67, -3367.0], [1.0, 12.3, 180.4, 1817.0, 9.714e-09])
    assert tf_text(integrator) == "(-74.67 s - 3367) / (s^4 + 12.3 s^3 + 180.4 s^2 + 1817 s)"
