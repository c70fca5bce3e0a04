"""The README's parameter table: every node's declared ROS parameters, from the descriptors.

Each row is built with ``ahis_common.ros_parameters.descriptor``, the function the nodes declare
their parameters with, from the node's schema and its installed params file, so the table
says what ``ros2 param describe`` and ``ros2 param get`` answer on a freshly started node.
``bin/ahis params`` prints it; a test keeps the README's copy equal to it.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass

from ahis_bringup.graph import EMULATED, LIVE_VIEW, REAL
from ahis_common.paramfile import load_parameters, read_yaml
from ahis_common.ros_parameters import declared, descriptor

SCHEMAS = {
    "plant": "ahis_plant_sim.nodes.plant:SCHEMA",
    "roll_actuator": "ahis_plant_sim.nodes.roll_actuator:SCHEMA",
    "lvdt_sensor": "ahis_plant_sim.core.sensors:SENSORS_SCHEMA",
    "pressure_sensor": "ahis_plant_sim.core.sensors:SENSORS_SCHEMA",
    "compensator": "ahis_lqg.nodes.compensator:SCHEMA",
    "safety_monitor": "ahis_safety.core.monitor:SCHEMA",
    "recorder": "ahis_sysid.nodes.recorder:SCHEMA",
    "sweep_manager": "ahis_sysid.nodes.sweep_manager:SCHEMA",
    "live_view": "ahis_live.nodes.live_view:SCHEMA",
    "rig_bridge": "ahis_rig_bridge.nodes.rig_bridge:PARAMETERS",
}
"""Node name -> its parameter schema (module:attribute)."""

NODES = EMULATED + REAL[:1] + (LIVE_VIEW,)
"""Every node with a params file: the emulated graph, the rig bridge, the live view."""

BEGIN, END = "<!-- parameter-table:begin (bin/ahis params) -->", "<!-- parameter-table:end -->"


@dataclass(frozen=True)
class Row:
    node: str
    name: str
    type: str
    constraints: str
    read_only: bool
    value: str
    description: str


def node_schema(node: str):
    """The schema of ``node``'s parameters and its writable keys."""
    module, _, attr = SCHEMAS[node].partition(":")
    mod = importlib.import_module(module)
    return getattr(mod, attr), tuple(getattr(mod, "WRITABLE", ()))


def installed_section(spec) -> str:
    """The section of the node's installed params file that ROS applies to it: its name's, else ``/**``."""
    return spec.name if spec.name in read_yaml(spec.config_path())[0] else "/**"


def _type(d) -> str:
    from rcl_interfaces.msg import ParameterType as T
    return {T.PARAMETER_DOUBLE: "float", T.PARAMETER_INTEGER: "int", T.PARAMETER_BOOL: "bool",
            T.PARAMETER_STRING: "string", T.PARAMETER_DOUBLE_ARRAY: "float[]"}.get(d.type, "any")


def _constraints(d) -> str:
    parts = [f"[{r.from_value:g}, {r.to_value:g}]" for r in list(d.floating_point_range) + list(d.integer_range)]
    if d.additional_constraints:
        parts.append(d.additional_constraints)
    return "; ".join(parts)


def rows() -> list[Row]:
    out = []
    for spec in NODES:
        schema, writable = node_schema(spec.name)
        values = load_parameters(spec.config_path(), schema, section=installed_section(spec))
        for key, field, value in declared(schema, values):
            d = descriptor(key, field, read_only=key not in writable)
            out.append(Row(spec.name, key, _type(d), _constraints(d), d.read_only, repr(value), d.description))
    return out


def markdown() -> str:
    lines = [BEGIN, "| node | parameter | type | range / constraints | read-only | default | description |",
             "|---|---|---|---|---|---|---|"]
    esc = lambda t: str(t).replace("|", "\\|")  # noqa: E731
    for r in rows():
        lines.append(f"| {r.node} | `{r.name}` | {r.type} | {esc(r.constraints)} | {'yes' if r.read_only else 'no'} | "
                     f"`{esc(r.value)}` | {esc(r.description)} |")
    lines.append(END)
    return "\n".join(lines)


def register(sub) -> None:
    p = sub.add_parser("params", help="the table of every node's declared ROS parameters (Markdown)")
    p.set_defaults(func=lambda _args: (print(markdown()), 0)[1])
