"""``ahis demo`` end to end on a very coarse grid: the report is complete and the numbers make sense.

Real processes (the whole emulated graph in lockstep, started and stopped by the demo itself).
The grid is the smallest that still checks both results: four points give the 4-pole/1-zero
fit (6 coefficients) 8 equations, and two of them sit on the roll resonance (≈ 2.05 Hz, RIG.md
§8), where the attenuation is read. Each point costs four stepped-sine steps (one per sweep).
"""
from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

GRID = "0.8,2.05,2.3,3.5"
SECTIONS = ("Summary", "1. Motor-speed command → roll", "2. LQG compensators", "3–4. Closed loop",
            "5. Drop tests", "Safety", "Files")


@pytest.fixture(scope="module")
def demo_report(tmp_path_factory, ros_env):
    out = tmp_path_factory.mktemp("demo") / "report"
    proc = subprocess.run([sys.executable, "-m", "ahis_bringup.cli.main", "demo", "--grid", GRID,
                           "--settle-time", "4", "--settle-cycles", "2", "--periods", "3", "--out", str(out)],
                          env=ros_env, capture_output=True, text=True, timeout=3600)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return out, proc


def test_demo_shows_its_progress_on_stderr(demo_report):
    _out, proc = demo_report
    assert re.search(r"\[stage \d+/\d+\]", proc.stderr)
    assert re.search(r"\d+\.\d+ Hz .*ETA", proc.stderr)


def test_report_has_every_section_and_every_referenced_file_exists(demo_report):
    out, _ = demo_report
    md = (out / "report.md").read_text()
    for title in SECTIONS:
        assert f"## {title}" in md, title
    refs = re.findall(r"\]\(([^)]+)\)", md)
    assert refs
    for ref in refs:
        assert (out / ref).exists(), ref
    # models as the reader writes them (the twins once came out as [np.float64(-97.64), ...] lists)
    assert "np.float64" not in md and "G(s) = (" in md
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 3     # command Bode, closed loop, drop tests
    assert "src='plots/" not in html                      # self-contained
    for name in ("command_roll_open", "disturbance_roll_open", "disturbance_roll_moderate",
                 "disturbance_roll_aggressive", "drop_open_loop", "drop_moderate", "drop_aggressive"):
        assert (out / "bags" / name / "metadata.yaml").exists(), name


def test_identified_command_to_roll_model_matches_the_twin_within_1_db(demo_report):
    from ahis_plant_sim.core.lti import num_den
    from ahis_plant_sim.core.twin import command_to_roll_chain
    out, _ = demo_report
    res = json.loads((out / "results.json").read_text())
    fit = res["command_fit"]
    num, den = num_den(command_to_roll_chain())
    f = np.array([float(x) for x in GRID.split(",")])
    s = 2j * np.pi * f
    err = 20 * np.log10(np.abs(np.polyval(fit["num"], s) / np.polyval(fit["den"], s))
                        / np.abs(np.polyval(num, s) / np.polyval(den, s)))
    # 1 dB: the figure over the band the grid covers
    assert np.max(np.abs(err)) < 1.0, err


def test_closed_loop_attenuates_the_resonance_aggressive_more_than_moderate(demo_report):
    out, _ = demo_report
    res = json.loads((out / "results.json").read_text())
    att = {a["setting"]: a["measured_peak_db"] for a in res["attenuation"]}
    assert att["aggressive"] > att["moderate"] > 0, att
    assert res["safety"]["received"] and not res["safety"]["tripped"], res["safety"]


def test_the_workflow_stages_rerun_on_the_recorded_bags_give_the_reports_numbers(demo_report, tmp_path):
    """The stages work on bags alone (no graph): identification and the drop-test analysis of the
    demo's own bags reproduce results.json (the same code on the same data: equal to rounding)."""
    from ahis_bringup import workflow as wf
    out, _ = demo_report
    res = json.loads((out / "results.json").read_text())
    command = wf.identify(str(out / res["runs"]["command_roll_open"]["bag"]), wf.MOTOR, wf.LVDT,
                          tmp_path / "command", 4, 1, "rerun")
    np.testing.assert_allclose(command.fit.num, res["command_fit"]["num"], rtol=1e-9)
    np.testing.assert_allclose(command.fit.den, res["command_fit"]["den"], rtol=1e-9)
    assert (tmp_path / "command" / "MODEL.yaml").exists() and (tmp_path / "command" / "frf.csv").exists()
    rec = wf.drop_record(str(out / res["runs"]["drop_open_loop"]["bag"]))
    assert rec.t.size == rec.roll_mrad.size == rec.moment_knm.size and rec.pre_hold_samples > 0
    from dataclasses import fields
    from ahis_bringup.report.plan import DemoPlan
    hold_s = next(f.default for f in fields(DemoPlan) if f.name == "drop_hold_s")   # the demo ran with it
    measured = wf.compare_drop(rec, np.full(rec.t.size, rec.baseline_mrad), hold_s).summary
    for key in ("hold_moment_nm", "roll_before_hold_mrad", "roll_before_release_mrad",
                "peak_abs_roll_after_release_mrad", "peak_abs_dp_bar"):
        assert measured[key] == pytest.approx(res["drops"]["open loop"][key], rel=1e-12), key
