"""Pure-Python core of the simulation studies (no rclpy import)."""
