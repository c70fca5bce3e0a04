"""The rig bridge alone, in a full ROS 2 install: ``ros2 launch ahis_rig_bridge rig_bridge.launch.py device:=/dev/ttyACM0``.

The whole real-rig graph: ``ros2 launch ahis_bringup real.launch.py``.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    config = os.path.join(get_package_share_directory("ahis_rig_bridge"), "config", "rig_bridge.yaml")
    return LaunchDescription([
        DeclareLaunchArgument("device", default_value="/dev/ttyACM0", description="tty of the rig microcontroller"),
        Node(package="ahis_rig_bridge", executable="rig_bridge", name="rig_bridge", output="screen",
             emulate_tty=True, parameters=[config, {"device": LaunchConfiguration("device")}]),
    ])
