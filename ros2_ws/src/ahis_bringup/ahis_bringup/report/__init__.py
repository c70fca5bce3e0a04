"""Pure parts of ``ahis demo`` (no rclpy): experiment plan, model helpers, plots, report.md / report.html."""
