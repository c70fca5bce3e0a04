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


def test_each_default_is_defined_once_in_the_installed_params_file_or_the_schema():
    """A key the installed params file sets has no schema default beside it: two defaults drift
    apart, and a node started without the file would run with the other one."""
    from ahis_common.paramfile import read_yaml
    from ahis_common.ros_parameters import leaves
    twice = []
    for spec in parameter_table.NODES:
        schema, _writable = parameter_table.node_schema(spec.name)
        data = read_yaml(spec.config_path())[0][parameter_table.installed_section(spec)]["ros__parameters"]
        given = set(dict(leaves(data)))       # the file's keys, nested ones as section.key
        missing = [k for k, f in leaves(schema) if f.required and k not in given]
        assert not missing, f"{spec.name}: required but not in {spec.config}: {missing}"
        twice += [f"{spec.name}.{k}" for k, f in leaves(schema) if k in given and not f.required]
    assert not twice, f"a default in both the installed params file and the schema: {twice}"
