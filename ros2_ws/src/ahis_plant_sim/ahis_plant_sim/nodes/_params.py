"""Node-side configuration of the emulated rig's nodes (see :mod:`ahis_common.ros_parameters`)."""
from __future__ import annotations

from pathlib import Path
from typing import Any

from rclpy.node import Node

from ahis_common.ros_parameters import load_node_configuration
from ahis_plant_sim.core.parameters import package_config_dir


def load_node_config(node: Node, defaults_file: str, section: str, schema: dict) -> dict[str, Any]:
    """The node's validated configuration (the package's config/``defaults_file``, its
    ``section``, under the params files and ``-p`` overrides of the node's ``--ros-args``),
    declared as its ROS parameters (:mod:`ahis_common.ros_parameters`; all read-only).
    Raises ParameterFileError naming the file:line:key, or 'ROS parameter' for a bad override."""
    return load_node_configuration(node, schema, package_config_dir() / defaults_file, section).values


def data_file(file_name: str) -> Path:
    """A data file named by a parameter: a relative name is in the package's config folder
    (where the installed rig_parameters.yaml and sensors.yaml are)."""
    p = Path(file_name)
    return p if p.is_absolute() else package_config_dir() / p

