"""The eq 8.2 realisation (RIG.md §7) that identified models are designed in (ahis_lqg.core.modelfile)."""
from __future__ import annotations

import numpy as np
import pytest

from ahis_lqg.core.modelfile import eq_8_2_form
from ahis_plant_sim.core.twin import CONTROLLER_MODEL_EQ_8_2

EQ_8_2_A, EQ_8_2_C = CONTROLLER_MODEL_EQ_8_2["A"], CONTROLLER_MODEL_EQ_8_2["C"]


def test_eq_8_2_form_of_the_eq_8_2_transfer_function_gives_back_its_realisation():
    # eq 8.2's own tf (RIG.md §7 note): −(73.42 s + 5842)/(s⁴ + 14.46 s³ + 197.3 s² + 2332 s)
    ss = eq_8_2_form([-73.42, -5842.0], [1.0, 14.46, 197.3, 2332.0, 0.0])
    # 1e-2 relative: the printed tf coefficients carry 4 significant figures
    np.testing.assert_allclose(np.array(ss["A"])[0, :3], np.array(EQ_8_2_A)[0, :3], rtol=1e-2)
    np.testing.assert_allclose(np.array(ss["A"])[1:], np.array(EQ_8_2_A)[1:])
    # 3e-2: eq 8.2 prints C₃ = −0.07 with 2 significant figures (−73.42/1024 = −0.0717)
    np.testing.assert_allclose(np.array(ss["C"]), np.array(EQ_8_2_C), rtol=3e-2, atol=1e-12)


def test_eq_8_2_form_has_the_transfer_function_it_was_given():
    num, den = [2.0, 30.0], [2.0, 20.0, 300.0, 2000.0, 10.0]
    ss = eq_8_2_form(num, den)
    A, B, C = (np.array(ss[k]) for k in ("A", "B", "C"))
    for f in (0.3, 2.0, 7.0):
        s = 2j * np.pi * f
        g = (C @ np.linalg.solve(s * np.eye(4) - A, B))[0, 0]
        assert g == pytest.approx(np.polyval(num, s) / np.polyval(den, s), rel=1e-9)
