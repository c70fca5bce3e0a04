"""Definitions shared by the whole rig graph: topics and QoS, rig limits, model
units, parameter-file validation (pure Python), and thin rclpy helpers (``ros``)."""
