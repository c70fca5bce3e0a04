"""The rig bridge alone, in a full ROS 2 install: ``ros2 launch ahis_rig_bridge rig_bridge.launch.py device:=/dev/ttyACM0``.

The whole real-rig graph: ``ros2 launch ahis_bringup real.launch.py``.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from ahis_bringup.graph import graph


def generate_launch_description() -> LaunchDescription:
    spec = next(s for s in graph("real") if s.name == "rig_bridge")
    return LaunchDescription([
        DeclareLaunchArgument("device", default_value="", description="tty of the rig microcontroller "
                                                                       "(empty: the one in rig_bridge.yaml)"),
        Node(package=spec.package, executable=spec.executable, name=spec.name, output="screen", emulate_tty=True,
             parameters=[{"config_file": str(spec.config_path()), "device": LaunchConfiguration("device")}]),
    ])
