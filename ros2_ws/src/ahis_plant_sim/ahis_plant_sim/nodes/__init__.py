"""Thin ROS 2 nodes of the emulated rig: plant, lvdt_sensor, pressure_sensor, roll_actuator."""
