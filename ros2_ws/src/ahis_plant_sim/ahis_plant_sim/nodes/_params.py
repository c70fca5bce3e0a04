"""Node-side configuration of the emulated rig's nodes (see :mod:`ahis_common.ros_parameters`)."""
from __future__ import annotations

from pathlib import Path
from typing import Any

from rclpy.node import Node

from ahis_common.ros_parameters import load_node_configuration
from ahis_plant_sim.core.parameters import package_config_dir


def load_node_config(node: Node, default_file: str, schema: dict) -> tuple[dict[str, Any], Path]:
    """The node's validated configuration (``config_file``, default: the package's
    config/``default_file``, with ``-p`` overrides), declared as its ROS parameters
    (:mod:`ahis_common.ros_parameters`; all read-only). Raises ParameterFileError naming
    the file:line:key, or 'ROS parameter' for a bad override."""
    conf = load_node_configuration(node, schema, package_config_dir() / default_file)
    return conf.values, Path(conf.source)


def relative_to(config_path: Path, file_name: str) -> Path:
    """A file named in a config file, relative to that file's folder."""
    p = Path(file_name)
    return p if p.is_absolute() else config_path.parent / p

