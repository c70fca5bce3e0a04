"""The README's parameter table is the one the nodes' descriptors give (issue 16)."""
from __future__ import annotations

from pathlib import Path

from ahis_bringup import parameter_table

README = Path(__file__).resolve().parents[2] / "README.md"


def test_the_readme_parameter_table_is_the_generated_one():
    text = README.read_text()
    begin, end = text.index(parameter_table.BEGIN), text.index(parameter_table.END) + len(parameter_table.END)
    assert text[begin:end] == parameter_table.markdown(), "README parameter table is stale: paste `bin/ahis params`"


def test_the_table_lists_every_declared_key_with_its_read_only_flag():
    rows = {(r.node, r.name): r for r in parameter_table.rows()}
    assert not rows[("compensator", "watchdog_s")].read_only and not rows[("safety_monitor", "trip_fraction")].read_only
    assert rows[("plant", "seed")].read_only and rows[("plant", "seed")].type == "int"
    assert rows[("live_view", "port")].constraints.startswith("[0, 65535]")
    assert rows[("rig_bridge", "pair_commands")].value == "False"
    assert all(r.description for r in rows.values())
