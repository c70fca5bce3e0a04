"""Launch the real rig graph in a full ROS 2 install (``ros2 launch ahis_bringup real.launch.py``).

The node list and configuration files come from ``ahis_bringup.graph`` — the
same definition ``bin/ahis up --graph real --layout separate`` uses: the emulated graph with the
rig bridge in place of the plant. Arguments: ``device:=/dev/ttyACM0`` (the
microcontroller's tty; default: the one in rig_bridge.yaml), ``namespace:=rig_a`` (see
emulated.launch.py).
"""
from ahis_bringup.graph import LaunchArgument, launch_description


def generate_launch_description():
    return launch_description("real", (
        LaunchArgument("device", "", "tty of the rig microcontroller (empty: rig_bridge.yaml's)",
                       node="rig_bridge", parameter="device"),))
