"""Fixtures of the ahis_common tests."""
from __future__ import annotations

import pytest


@pytest.fixture
def two_contexts(ros_env):
    """Two initialised rclpy contexts on the test's domain: one process standing in for two."""
    import rclpy
    from rclpy.context import Context
    first, second = Context(), Context()
    rclpy.init(args=[], context=first)
    rclpy.init(args=[], context=second)
    yield first, second
    rclpy.try_shutdown(context=first)
    rclpy.try_shutdown(context=second)
