"""Pure parts of ``ahis demo``: attenuation from tables, plan timing, report rendering."""
from __future__ import annotations

import numpy as np
import pytest

from ahis_bringup.report import analysis
from ahis_bringup.report.document import Section, referenced_files, to_html, to_markdown
from ahis_bringup.report.plan import DEFAULT_DISTURBANCE_GRID_HZ, DEFAULT_GRID_HZ, DemoPlan, parse_grid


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
