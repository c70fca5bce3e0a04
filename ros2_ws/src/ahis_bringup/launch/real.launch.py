"""Launch the real rig graph in a full ROS 2 install (``ros2 launch ahis_bringup real.launch.py``).

The node list and configuration files come from ``ahis_bringup.graph`` — the
same definition ``bin/ahis up --graph real`` uses: the emulated graph with the
rig bridge in place of the plant. Arguments: ``device:=/dev/ttyACM0`` (the
microcontroller's tty; default: the one in rig_bridge.yaml), ``namespace:=rig_a`` (see
emulated.launch.py).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from ahis_bringup.graph import graph


def generate_launch_description() -> LaunchDescription:
    actions = [DeclareLaunchArgument("namespace", default_value="",
                                     description="ROS namespace of the whole graph (empty: the root)"),
               DeclareLaunchArgument("device", default_value="",
                                     description="tty of the rig microcontroller (empty: rig_bridge.yaml's)")]
    for spec in graph("real"):
        params = dict(spec.parameters)
        cfg = spec.config_path()
        if cfg is not None:
            params["config_file"] = str(cfg)
        if spec.name == "rig_bridge":
            params["device"] = LaunchConfiguration("device")
        actions.append(Node(package=spec.package, executable=spec.executable, name=spec.name,
                            namespace=LaunchConfiguration("namespace"),
                            # graph-wide /clock -> the namespace's own (ahis_common.topics.namespace_remaps)
                            remappings=[("/clock", [LaunchConfiguration("namespace"), "/clock"])],
                            parameters=[params], output="screen", emulate_tty=True))
    return LaunchDescription(actions)
