"""Node-side configuration: the project YAML file (ROS parameter ``config_file``) with
ROS parameters of the same names overriding it, all validated by one schema."""
from __future__ import annotations

from pathlib import Path
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from ahis_common.paramfile import ParameterFileError, load_parameters, validate
from ahis_plant_sim.core.parameters import package_config_dir


def load_node_config(node: Node, default_file: str, schema: dict, overridable: tuple[str, ...] = ()
                     ) -> tuple[dict[str, Any], Path]:
    """Read ``config_file`` (default: the package's config/``default_file``), then apply ROS
    parameter overrides for the keys in ``overridable`` and validate the result.

    Raises ParameterFileError naming the file:line:key (or 'ROS parameter' for overrides).
    """
    path = Path(node.declare_parameter("config_file", str(package_config_dir() / default_file)).value)
    cfg = load_parameters(path, schema)
    dynamic = ParameterDescriptor(dynamic_typing=True)
    overrides: dict[str, Any] = {}
    for key in overridable:
        default = cfg[key]
        param = node.declare_parameter(key, default if default not in ([], "") else None, dynamic)
        value = param.value
        if isinstance(default, list):
            if value is None:
                value = []
            elif isinstance(value, str):  # "a,b" or "none"
                value = [] if value.strip().lower() in ("", "none") else [v.strip() for v in value.split(",")]
            else:
                value = list(value)
        elif value is None:
            value = default
        if value != default:
            overrides[key] = value
    if overrides:
        merged = {**cfg, **overrides}
        try:
            cfg = validate(merged, schema, f"{path} (with ROS parameters {', '.join(overrides)})")
        except ParameterFileError:
            raise
    return cfg, path


def relative_to(config_path: Path, file_name: str) -> Path:
    """A file named in a config file, relative to that file's folder."""
    p = Path(file_name)
    return p if p.is_absolute() else config_path.parent / p

