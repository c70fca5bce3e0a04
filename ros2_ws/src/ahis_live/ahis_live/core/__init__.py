"""Pure-Python core of the live view (no rclpy): decimation, CDR stamps, origin policy, HTTP/WebSocket gate."""
