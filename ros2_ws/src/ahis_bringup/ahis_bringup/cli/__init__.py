"""The ``ahis`` command-line tool: the project's stand-in for ros2cli and launch."""
