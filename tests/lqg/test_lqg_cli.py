"""``bin/ahis design lqg`` as a user runs it."""
from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ahis_lqg.core import compfile

REPO = Path(__file__).resolve().parents[2]
AHIS = REPO / "bin" / "ahis"
MODELS = REPO / "ros2_ws" / "src" / "ahis_lqg" / "config" / "models"


def ahis(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(AHIS), *args], capture_output=True, text=True, timeout=180)


def test_preset_design_prints_the_json_keys_and_writes_a_loadable_file(tmp_path):
    out = tmp_path / "comp.yaml"
    res = ahis("design", "lqg", "--model", str(MODELS / "eq_8_2.yaml"), "--preset", "moderate",
               "--out", str(out), "--json")
    assert res.returncode == 0, res.stderr
    d = json.loads(res.stdout)
    for key in ("K", "L", "Ad", "Bd", "closed_loop_poles", "gain_margin_db", "phase_margin_deg"):
        assert key in d
    assert len(d["K"]) == 4 and np.array(d["Ad"]).shape == (4, 4)
    loaded = compfile.load(out)
    np.testing.assert_allclose(loaded["K"].ravel(), d["K"], rtol=1e-15)


def test_q_and_r_weights_on_a_tf_model(tmp_path):
    model = tmp_path / "m.yaml"
    model.write_text("tf: {num: [-74.67, -3366], den: [1, 12.3, 180.4, 1817, 0]}\n")
    res = ahis("design", "lqg", "--model", str(model), "--q", "1,1,1e3,1e5", "--r", "1", "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["closed_loop_stable"]


def test_printed_h_model_is_reported_unstable_on_the_twin():
    res = ahis("design", "lqg", "--model", str(MODELS / "identified_h.yaml"), "--preset", "moderate")
    assert "UNSTABLE" in res.stdout  # RIG.md §7 sign note, made visible


@pytest.mark.parametrize("text,needle", [
    ("tf: {num: [1], den: [1, 2, .nan]}\n", "finite"),
    ("ss: {A: [[1, 2]], B: [[1]], C: [[1, 0]]}\n", "square"),
    ("nothing: 1\n", "unknown key"),
])
def test_bad_model_file_fails_with_the_reason(tmp_path, text, needle):
    model = tmp_path / "bad.yaml"
    model.write_text(text)
    res = ahis("design", "lqg", "--model", str(model), "--q", "1,1", "--r", "1")
    assert res.returncode == 2 and needle in res.stderr and "bad.yaml" in res.stderr


def test_q_of_the_wrong_length_is_an_error():
    res = ahis("design", "lqg", "--model", str(MODELS / "eq_8_2.yaml"), "--q", "1,1", "--r", "1")
    assert res.returncode == 2 and "4 diagonal weights" in res.stderr


def test_the_design_core_is_callable_without_the_command_line_and_gives_the_presets_gains():
    """What ``ahis design lqg`` runs, from Python with a typed request: the chapter-8 preset on the
    eq 8.2 model gives presets.preset_design's gains (same Riccati solutions: equal to rounding)."""
    from ahis_lqg.core import presets
    from ahis_lqg.core.from_model import ON_TWIN, DesignRequest, design_from_model
    outcome = design_from_model(DesignRequest(model=MODELS / "eq_8_2.yaml", preset="moderate"))
    np.testing.assert_allclose(outcome.design.K, presets.preset_design("moderate", ts=1e-3).K, rtol=1e-9)
    # the file has a disturbance channel, so the loop is predicted on it, and (research units) on the twin too
    assert outcome.predicted_on.startswith("model file") and outcome.predicted_on != ON_TWIN
    summary = outcome.summary()
    assert summary["peak_attenuation_db"] == outcome.prediction.peak_attenuation_db
    assert summary["twin_peak_attenuation_db"] == outcome.twin_prediction.peak_attenuation_db
    with pytest.raises(ValueError, match="--r goes with --q"):
        design_from_model(DesignRequest(model=MODELS / "eq_8_2.yaml", preset="moderate", r=2.0))
    with pytest.raises(ValueError, match="--r must be > 0"):
        design_from_model(DesignRequest(model=MODELS / "eq_8_2.yaml", q=(1, 1, 1, 1e5), r=0.0))
    with pytest.raises(ValueError, match="unknown preset 'moderat'; known: moderate, aggressive"):
        design_from_model(DesignRequest(model=MODELS / "eq_8_2.yaml", preset="moderat"))
    with pytest.raises(ValueError, match="--noise must be sensor or printed"):
        design_from_model(DesignRequest(model=MODELS / "eq_8_2.yaml", preset="moderate", noise="loud"))
