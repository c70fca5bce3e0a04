"""Pure-Python core (no rclpy import)."""
