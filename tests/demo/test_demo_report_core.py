"""Pure parts of ``ahis demo``: the eq 8.2 realisation, attenuation from tables, plan timing, report rendering."""
from __future__ import annotations

import numpy as np
import pytest

from ahis_bringup.report import analysis
from ahis_bringup.report.document import Section, referenced_files, to_html, to_markdown
from ahis_bringup.report.plan import DEFAULT_DISTURBANCE_GRID_HZ, DEFAULT_GRID_HZ, DemoPlan, parse_grid
from ahis_plant_sim.core.twin import CONTROLLER_MODEL_EQ_8_2

EQ_8_2_A, EQ_8_2_C = CONTROLLER_MODEL_EQ_8_2["A"], CONTROLLER_MODEL_EQ_8_2["C"]


def test_eq_8_2_form_of_the_eq_8_2_transfer_function_gives_back_its_realisation():
    # eq 8.2's own tf (RIG.md §7 note): −(73.42 s + 5842)/(s⁴ + 14.46 s³ + 197.3 s² + 2332 s)
    ss = analysis.eq_8_2_form([-73.42, -5842.0], [1.0, 14.46, 197.3, 2332.0, 0.0])
    # 1e-2 relative: the printed tf coefficients carry 4 significant figures
    np.testing.assert_allclose(np.array(ss["A"])[0, :3], np.array(EQ_8_2_A)[0, :3], rtol=1e-2)
    np.testing.assert_allclose(np.array(ss["A"])[1:], np.array(EQ_8_2_A)[1:])
    # 3e-2: eq 8.2 prints C₃ = −0.07 with 2 significant figures (−73.42/1024 = −0.0717)
    np.testing.assert_allclose(np.array(ss["C"]), np.array(EQ_8_2_C), rtol=3e-2, atol=1e-12)


def test_eq_8_2_form_has_the_transfer_function_it_was_given():
    num, den = [2.0, 30.0], [2.0, 20.0, 300.0, 2000.0, 10.0]
    ss = analysis.eq_8_2_form(num, den)
    A, B, C = (np.array(ss[k]) for k in ("A", "B", "C"))
    for f in (0.3, 2.0, 7.0):
        s = 2j * np.pi * f
        g = (C @ np.linalg.solve(s * np.eye(4) - A, B))[0, 0]
        assert g == pytest.approx(np.polyval(num, s) / np.polyval(den, s), rel=1e-9)


def test_measured_attenuation_compares_the_common_frequencies_only():
    f_ol = np.array([1.0, 2.0, 3.0])
    ol = np.array([1.0, 10.0, 1.0])
    f_cl = np.array([2.0, 3.0])
    cl = np.array([5.0, 1.0])
    peak, at_res, f_res = analysis.measured_attenuation(f_ol, ol, f_cl, cl)
    assert f_res == 2.0
    assert peak == pytest.approx(20 * np.log10(2.0))
    assert at_res == pytest.approx(20 * np.log10(2.0))


def test_the_default_plan_fits_the_time_budget_of_the_issue():
    plan = DemoPlan(grid_hz=DEFAULT_GRID_HZ, disturbance_grid_hz=DEFAULT_DISTURBANCE_GRID_HZ)
    # the issue: the whole demo under 10 minutes; ≈ 3.7 emulated minutes at ≈ 0.45× real time (README)
    assert plan.total_time_s() < 4 * 60
    assert any(2.0 <= f <= 2.3 for f in plan.grid_hz) and any(2.0 <= f <= 2.3 for f in plan.dist_grid_hz)


def test_a_bad_grid_is_refused_with_the_reason():
    with pytest.raises(ValueError, match="comma-separated"):
        parse_grid("1,x,3")
    with pytest.raises(ValueError, match="at least 3"):
        parse_grid("1,2")
    assert parse_grid("3, 1,2,2") == (1.0, 2.0, 3.0)


def test_report_renders_every_section_and_embeds_the_images(tmp_path):
    from ahis_bringup.report import plots
    plots.drop_png(tmp_path / "d.png", {"open loop": dict(t=np.linspace(-1, 2, 50), roll_mrad=np.ones(50),
                                                          t_pred=None, dp_bar=np.zeros(50))}, title="t")
    secs = [Section("A").text("x `c`").table(["h"], [["1"]]).image("d.png", "cap"), Section("B").files(["f.csv"])]
    md = to_markdown("T", secs)
    assert "## A" in md and "## B" in md and "![cap](d.png)" in md
    html = to_html("T", secs, tmp_path)
    assert "data:image/png;base64," in html and "<code>c</code>" in html
    assert referenced_files(secs) == ["d.png", "f.csv"]
