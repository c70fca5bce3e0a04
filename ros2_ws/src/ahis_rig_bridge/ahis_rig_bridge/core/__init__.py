"""Pure cores of the rig bridge (no rclpy): framing, CRC, scaling, serial link, command gate."""
