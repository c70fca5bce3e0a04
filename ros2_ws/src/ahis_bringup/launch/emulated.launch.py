"""Launch the emulated rig graph in a full ROS 2 install (``ros2 launch ahis_bringup emulated.launch.py``).

The node list and configuration files come from ``ahis_bringup.graph`` — the
same definition ``bin/ahis up`` uses — so both start the same executables
with the same files. Arguments: ``clock_mode:=realtime|lockstep``, ``namespace:=rig_a`` (a second
rig beside the first on one domain: every node's names are relative; /clock follows the namespace).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from ahis_bringup.graph import graph


def generate_launch_description() -> LaunchDescription:
    actions = [DeclareLaunchArgument("namespace", default_value="",
                                     description="ROS namespace of the whole graph (empty: the root)"),
               DeclareLaunchArgument("clock_mode", default_value="realtime",
                                     description="plant clock: realtime (1 kHz wall clock) or lockstep")]
    for spec in graph("emulated"):
        params = dict(spec.parameters)
        cfg = spec.config_path()
        if cfg is not None:
            params["config_file"] = str(cfg)
        if spec.name == "plant":
            params["clock_mode"] = LaunchConfiguration("clock_mode")
        actions.append(Node(package=spec.package, executable=spec.executable, name=spec.name,
                            namespace=LaunchConfiguration("namespace"),
                            # graph-wide /clock -> the namespace's own (ahis_common.topics.namespace_remaps)
                            remappings=[("/clock", [LaunchConfiguration("namespace"), "/clock"])],
                            parameters=[params], output="screen", emulate_tty=True))
    return LaunchDescription(actions)
