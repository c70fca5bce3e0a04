"""Order selection with known answers (issue 17): FRFs of known 1–4-pole models measured through
the emulated sensor chain, the per-point uncertainty they carry, the χ² rule, rejections, CLI/JSON."""
from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ahis_plant_sim.core.lti import siso_response, transfer_function
from ahis_sysid.core.frf import FrfTable, extract_step, read_frf_csv, write_frf_csv
from ahis_sysid.core.synthetic_bag import lvdt_roll_chain, synthetic_frf
from ahis_sysid.core.tf_fit import (CHI2_SIGNIFICANCE, assess, fit_transfer_function,
                                    select_order)

TS = 1e-3
REPO = Path(__file__).resolve().parents[2]

# the true models (output in mrad, as the demo's roll channels), each with its measured band
MODELS = {
    (1, 0): ([20.0], [1.0, 5.0], (0.2, 5.0)),
    (2, 1): ([-97.64, 1.063e4], [1.0, 1.547, 176.7], (0.5, 5.0)),           # the twin's w → y (RIG.md §8)
    (3, 1): (list(30 * np.array([12.55, 565.8])), list(np.polymul([1, 30.0], [1, 1.336, 165.8])), (0.3, 8.0)),
    (4, 1): (list(3e4 * np.array([1.0, 20.0])), list(np.polymul([1, 2.0, 150.0], [1, 6.0, 900.0])), (0.3, 8.0)),
}
POINTS = (8, 16, 30)
SEEDS = (0, 1)
MIN_CORRECT = 0.85
"""Stated majority: at least 85 % of the 24 seeded cases must get both orders right. Where a case
misses, it is a model the data cannot tell apart from the truth at that point count (e.g. a zero at
the band's edge with 8 points) — the chosen model then still passes the χ² test."""


@pytest.fixture(scope="module")
def selections():
    out = {}
    for orders, (num, den, band) in MODELS.items():
        for k in POINTS:
            for seed in SEEDS:
                table = synthetic_frf(num, den, np.geomspace(*band, k), seed=seed)
                out[orders, k, seed] = (table, select_order(table, range(1, 5),
                                                             weights=1.0 / table.sigma_complex() ** 2))
    return out


class TestUncertainty:
    def test_point_std_matches_the_scatter_of_points_over_noise_seeds(self):
        """σ estimated from one record must predict the spread of the point over independent records:
        the χ² test relies on it. 200 records: the empirical σ is known to ±5 %; stated ±25 %."""
        g = 4.0 * np.exp(-0.7j)
        f = 1.3                      # 769.2 samples per period: segments are not whole samples
        n = int(round(4 / (f * TS)))
        t = np.arange(n) * TS
        rng = np.random.default_rng(5)
        points, sig = [], []
        for _ in range(200):
            u = np.sin(2 * math.pi * f * t)
            y = lvdt_roll_chain(abs(g) * np.sin(2 * math.pi * f * t + np.angle(g)) * 1e-3, rng) * 1e3
            p = extract_step(y, u, TS, frequencies_hz=[f])
            tab = FrfTable(p.freq_hz, p.response, p.std_magnitude_db, p.std_phase_deg)
            points.append(p.response[0])
            sig.append(tab.sigma_complex()[0])
        empirical = math.sqrt(np.mean(np.abs(np.array(points) - g) ** 2))
        assert float(np.median(sig)) == pytest.approx(empirical, rel=0.25)

    def test_every_multi_period_point_has_std_and_one_period_has_none(self):
        f = 2.3
        n = int(round(3 / (f * TS)))
        u = np.sin(2 * math.pi * f * np.arange(n) * TS)
        y = 0.5 * u + np.random.default_rng(0).normal(0, 0.01, n)
        assert extract_step(y, u, TS, frequencies_hz=[f]).std_magnitude_db is not None
        m = int(round(1 / (f * TS)))
        assert extract_step(y[:m], u[:m], TS, frequencies_hz=[f]).std_magnitude_db is None

    def test_csv_keeps_std_and_reads_the_issue_column_names(self, tmp_path):
        table = synthetic_frf(*MODELS[2, 1][:2], np.geomspace(0.5, 5, 8), seed=0)
        back = read_frf_csv(write_frf_csv(table, tmp_path / "frf.csv"))
        assert back.sigma_complex() == pytest.approx(table.sigma_complex(), rel=1e-6)
        alias = tmp_path / "alias.csv"
        alias.write_text("freq_hz,magnitude_db,phase_deg,magnitude_std_db,phase_std_deg\n1,0,0,0.1,1\n2,0,-10,0.2,2\n")
        assert read_frf_csv(alias).std_phase_deg.tolist() == [1.0, 2.0]


@pytest.mark.slow       # the 24 seeded order selections of the fixture: ~40 s
class TestKnownOrders:
    def test_chosen_orders_equal_the_true_orders_in_a_large_majority(self, selections):
        right = [key for key, (_, sel) in selections.items() if (sel.best.n_poles, sel.best.n_zeros) == key[0]]
        wrong = {key: (sel.best.n_poles, sel.best.n_zeros) for key, (_, sel) in selections.items()
                 if key not in right}
        assert len(right) >= MIN_CORRECT * len(selections), wrong

    def test_no_chosen_model_has_a_marginal_or_unstable_pole(self, selections):
        for key, (_, sel) in selections.items():
            b = sel.best
            zeta = -b.poles.real / np.abs(b.poles)
            assert b.stable and not b.marginal and not b.integrator and zeta.min() > 0.01, (key, b.poles)

    def test_chosen_model_passes_the_chi2_test_and_every_lower_order_fails_it(self, selections):
        for key, (_, sel) in selections.items():
            assert sel.criterion == "chi2"
            assert sel.best.statistics.chi2_p >= CHI2_SIGNIFICANCE
            d = sel.best.statistics.n_parameters
            lower = [c for c in sel.candidates if c.statistics.n_parameters < d and not c.rejected]
            assert all(c.statistics.chi2_p < CHI2_SIGNIFICANCE for c in lower), key

    def test_weighted_and_unweighted_fit_are_both_reported(self, selections):
        _, sel = selections[(2, 1), 16, 0]
        s = sel.best.statistics
        assert s.weighted_fit_percent is not None and 0 < s.weighted_fit_percent <= 100
        # the unweighted one stays RIG.md §10's definition
        err = np.linalg.norm(sel.best.model(1j * selections[(2, 1), 16, 0][0].omega_rad_s)
                             - selections[(2, 1), 16, 0][0].response)
        assert s.fit_percent == pytest.approx(100 * (1 - err / np.linalg.norm(selections[(2, 1), 16, 0][0].response)))


class TestRejections:
    def test_a_pole_pair_on_the_jw_axis_is_rejected(self):
        table = FrfTable(np.geomspace(0.5, 5, 10), np.ones(10) + 0j)
        fit = fit_transfer_function(table, 1, 0)
        fit.model = transfer_function([1.0, 1.0], [1.0, 1e-12, 157.0, 1.0])
        assert any("jω axis" in r for r in assess(fit, table))

    def test_a_near_cancellation_and_an_out_of_band_pole_are_rejected(self):
        table = FrfTable(np.geomspace(0.5, 5, 10), np.ones(10) + 0j)
        fit = fit_transfer_function(table, 1, 0)
        fit.n_zeros = 1
        fit.model = transfer_function(np.polymul([1, 10.2], [5.0]), np.polymul([1, 10.0], [1, 3.0]))
        assert any("cancellation" in r for r in assess(fit, table))
        fit.model = transfer_function([5.0], np.polymul([1, 1e6], [1, 3.0]))
        assert any("beyond" in r for r in assess(fit, table))

    def test_one_integrator_is_accepted_and_marked(self):
        """The actuator's speed → displacement integrates (RIG.md §8): a real pole at s = 0 is not an overfit."""
        table = FrfTable(np.geomspace(0.5, 5, 10), np.ones(10) + 0j)
        fit = fit_transfer_function(table, 1, 0)
        fit.model = transfer_function([-5.95], [1.0, 10.96, 0.0])
        assert assess(fit, table) == [] and fit.integrator

    def test_without_uncertainty_the_rule_is_the_stated_fpe_margin(self):
        num, den, band = MODELS[2, 1]
        f = np.geomspace(*band, 30)
        rng = np.random.default_rng(3)
        G = siso_response(transfer_function(num, den), f)
        table = FrfTable(f, G * (1 + 0.01 * (rng.normal(size=30) + 1j * rng.normal(size=30))))
        sel = select_order(table, range(1, 4))
        assert sel.criterion == "fpe" and "5 %" in sel.rule
        ok = [c for c in sel.candidates if not c.rejected]
        best = min(c.statistics.fpe for c in ok)
        assert sel.best.statistics.fpe <= 1.05 * best
        assert all(c.statistics.fpe > 1.05 * best for c in ok if c.statistics.n_parameters < sel.best.statistics.n_parameters)


class TestCli:
    def test_fit_orders_auto_json_has_candidates_and_chosen(self, tmp_path):
        table = synthetic_frf(*MODELS[2, 1][:2], np.geomspace(0.5, 5, 12), seed=2)
        csv = write_frf_csv(table, tmp_path / "frf.csv")
        r = subprocess.run([str(REPO / "bin" / "ahis"), "fit", str(csv), "--orders", "auto", "--max-poles", "3",
                            "--json"], capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr
        out = json.loads(r.stdout)
        assert {"candidates", "chosen", "selection"} <= set(out)
        assert (out["chosen"]["poles"], out["chosen"]["zeros"]) == (2, 1)
        row = out["candidates"][0]
        assert {"poles", "zeros", "fit_percent", "weighted_fit_percent", "mse", "fpe", "aic", "chi2_per_dof",
                "stable", "rejected"} <= set(row)
        assert out["weighted"] is True and out["chi2_p"] >= CHI2_SIGNIFICANCE
