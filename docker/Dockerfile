# The rig graph on the official ROS 2 Jazzy image (a full ROS install: ros2cli,
# launch and rosbag2 available). See docker/README.md: this cannot be built on
# the project's development machines (no Docker engine there).
FROM ros:jazzy-ros-base

SHELL ["/bin/bash", "-o", "pipefail", "-c"]
ENV DEBIAN_FRONTEND=noninteractive \
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
    ROS_DOMAIN_ID=42 \
    MPLBACKEND=Agg

# Python dependencies that rosdep keys do not cover at the pinned versions.
COPY requirements.txt /tmp/requirements.txt
RUN apt-get update \
 && apt-get install -y --no-install-recommends python3-pip python3-venv python3-numpy python3-scipy python3-yaml python3-matplotlib \
 && grep -E '^(control|slycot|mcap|mcap-ros2-support|rosbags)==' /tmp/requirements.txt > /tmp/py-extra.txt \
 && pip3 install --break-system-packages --no-cache-dir -r /tmp/py-extra.txt \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /ws
COPY ros2_ws/src ./src
RUN apt-get update \
 && rosdep update --rosdistro jazzy \
 && rosdep install --from-paths src --ignore-src -y --rosdistro jazzy \
 && rm -rf /var/lib/apt/lists/*
RUN source /opt/ros/jazzy/setup.bash && colcon build --event-handlers console_direct+

COPY docker/entrypoint.sh /entrypoint.sh
ENTRYPOINT ["/entrypoint.sh"]
CMD ["ros2", "launch", "ahis_bringup", "emulated.launch.py"]
