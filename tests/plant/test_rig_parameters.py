"""Rig parameter files (RIG.md §2): the shipped file loads; bad files are rejected naming key and file:line."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from ahis_common.paramfile import ParameterFileError
from ahis_plant_sim.core.parameters import RigParameters, load_rig_parameters, package_config_dir

SHIPPED = package_config_dir() / "rig_parameters.yaml"


def test_shipped_file_holds_the_rig_md_table():
    assert load_rig_parameters(SHIPPED) == RigParameters()


def test_derived_accumulator_capacitance_follows_eq_4_21():
    p = RigParameters()
    assert p.V == pytest.approx(0.32e-3 * 250e3 / 14e5)
    assert p.c_h == pytest.approx(p.V / (1.4 * 14e5))


def _variant(tmp_path: Path, old: str, new: str) -> Path:
    text = SHIPPED.read_text()
    assert old in text
    out = tmp_path / "rig.yaml"
    out.write_text(text.replace(old, new, 1))
    return out


@pytest.mark.parametrize("old,new,reason", [
    ("k_s: 20.0e3", "k_s: -20.0e3", "must be > 0"),
    ("c_s: 240.0", "c_s: .nan", "must be finite"),
    ("m_u: 35.0", "m_u: heavy", "expected a number"),
    ("b: 0.7 ", "bee: 0.7 ", "unknown key 'bee'"),
    ("i_h: 1.0e4", "", "missing key 'i_h'"),
])
def test_bad_rig_parameter_file_is_rejected_naming_key_and_line(tmp_path, old, new, reason):
    path = _variant(tmp_path, old, new)
    with pytest.raises(ParameterFileError) as err:
        load_rig_parameters(path)
    text = str(err.value)
    assert reason in text
    assert re.match(rf"{re.escape(str(path))}:\d+: ", text), text
    if new:  # the error points at the edited line
        line = next(i for i, ln in enumerate(path.read_text().splitlines(), 1) if ln.startswith(new.split(":")[0] + ":"))
        assert f":{line}:" in text
