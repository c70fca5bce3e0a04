"""Parameter files are rejected with the file, line and key that is wrong."""
from __future__ import annotations

import pytest

from ahis_common.paramfile import Field, ParameterFileError, load_parameters

SCHEMA = {
    "rig": {
        "m_s": Field("float", check="positive", doc="body mass [kg]"),
        "seed": Field("int", required=False, default=0),
        "mode": Field("str", required=False, default="physical", choices=("physical", "identified")),
    }
}


def write(tmp_path, text):
    path = tmp_path / "rig.yaml"
    path.write_text(text)
    return path


def test_valid_file_fills_defaults(tmp_path):
    path = write(tmp_path, "rig:\n  m_s: 475\n")
    assert load_parameters(path, SCHEMA) == {"rig": {"m_s": 475.0, "seed": 0, "mode": "physical"}}


def test_scientific_notation_without_dot_is_a_number(tmp_path):
    path = write(tmp_path, "rig:\n  m_s: 1e3\n")
    assert load_parameters(path, SCHEMA)["rig"]["m_s"] == 1000.0


@pytest.mark.parametrize("text, line, words", [
    ("rig:\n  m_s: -475\n", 2, "'rig.m_s': must be > 0"),
    ("rig:\n  m_s: .nan\n", 2, "must be finite"),
    ("rig:\n  m_s: 475\n  mystery: 3\n", 3, "unknown key 'rig.mystery'"),
    ("rig:\n  seed: 1\n", 1, "missing key 'rig.m_s' (body mass [kg])"),
    ("rig:\n  m_s: 475\n  mode: quantum\n", 3, "must be one of physical, identified"),
    ("rig:\n  m_s: heavy\n", 2, "expected a number"),
    ("rig:\n  m_s: [1\n", 3, "not valid YAML"),
])
def test_bad_file_names_line_and_key(tmp_path, text, line, words):
    path = write(tmp_path, text)
    with pytest.raises(ParameterFileError) as err:
        load_parameters(path, SCHEMA)
    assert err.value.line == line
    assert words in str(err.value)
    assert str(err.value).startswith(f"{path}:{line}: ")


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(ParameterFileError, match="cannot read"):
        load_parameters(tmp_path / "nope.yaml", SCHEMA)


def test_ros_params_layout_is_accepted(tmp_path):
    path = write(tmp_path, "plant:\n  ros__parameters:\n    m_s: 10\n")
    assert load_parameters(path, SCHEMA["rig"], section="plant")["m_s"] == 10.0
