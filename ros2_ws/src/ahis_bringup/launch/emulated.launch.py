"""Launch the emulated rig graph in a full ROS 2 install (``ros2 launch ahis_bringup emulated.launch.py``).

The node list and configuration files come from ``ahis_bringup.graph`` — the
same definition ``bin/ahis up --layout separate`` uses — so both start the same executables
with the same files. Arguments: ``clock_mode:=realtime|lockstep``, ``namespace:=rig_a`` (a second
rig beside the first on one domain: every node's names are relative; /clock follows the namespace).
"""
from ahis_bringup.graph import LaunchArgument, launch_description


def generate_launch_description():
    return launch_description("emulated", (
        LaunchArgument("clock_mode", "realtime", "plant clock: realtime (1 kHz wall clock) or lockstep",
                       node="plant", parameter="clock_mode"),))
