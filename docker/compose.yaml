# The emulated rig graph in one container, and a sweep run against it.
#   docker compose -f docker/compose.yaml up rig
#   docker compose -f docker/compose.yaml run --rm cli ahis sweep start --wait
services:
  rig:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: ahis-rig:latest
    command: ["ros2", "launch", "ahis_bringup", "emulated.launch.py", "clock_mode:=realtime"]
    network_mode: host          # DDS discovery stays on localhost (ROS_AUTOMATIC_DISCOVERY_RANGE)
    ipc: host                   # Fast DDS shared-memory transport between containers
    environment:
      - ROS_DOMAIN_ID=42
      - ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
    volumes:
      - ../runs:/ws/runs
  cli:
    image: ahis-rig:latest
    depends_on: [rig]
    network_mode: host
    ipc: host
    environment:
      - ROS_DOMAIN_ID=42
      - ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
    entrypoint: ["/entrypoint.sh"]
    command: ["ros2", "run", "ahis_bringup", "ahis", "status"]
    volumes:
      - ../runs:/ws/runs
