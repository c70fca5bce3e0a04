"""Wait on the ROS graph itself (not on sleeps): nodes, publishers, services."""
from __future__ import annotations

import time
from typing import Callable, Iterable, Optional

import rclpy
from rclpy.node import Node

from ahis_bringup.graph import qualified


def node_names(node: Node) -> set[str]:
    """Every node in the graph as ``ns/name`` (``name`` in the root namespace)."""
    return {qualified(name, ns) for name, ns in node.get_node_names_and_namespaces()}


def wait_for_nodes(node: Node, names: Iterable[str], timeout_s: float = 30.0,
                   give_up: Optional[Callable[[], bool]] = None) -> set[str]:
    """Spin until every name is in the graph; return the missing ones (empty = all there).
    ``give_up()`` true (a process that would bring them exited) ends the wait at once."""
    wanted = set(names)
    deadline = time.monotonic() + timeout_s
    while True:
        missing = wanted - node_names(node)
        if not missing or time.monotonic() > deadline or (give_up is not None and give_up()):
            return missing
        rclpy.spin_once(node, timeout_sec=0.05)


def _wait_for_count(node: Node, counter, topic: str, count: int, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while counter(topic) < count:
        if time.monotonic() > deadline:
            return False
        rclpy.spin_once(node, timeout_sec=0.05)
    return True


def wait_for_publishers(node: Node, topic: str, count: int = 1, timeout_s: float = 30.0) -> bool:
    """Spin until ``topic`` has ``count`` publishers; False when ``timeout_s`` passed first."""
    return _wait_for_count(node, node.count_publishers, topic, count, timeout_s)


def wait_for_subscribers(node: Node, topic: str, count: int = 1, timeout_s: float = 30.0) -> bool:
    """Spin until ``topic`` has ``count`` subscribers; False when ``timeout_s`` passed first."""
    return _wait_for_count(node, node.count_subscribers, topic, count, timeout_s)


def snapshot(node: Node, settle_s: float = 1.0) -> dict[str, list]:
    """Nodes, topics (with types) and services seen after ``settle_s`` of discovery."""
    deadline = time.monotonic() + settle_s
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    me = node.get_fully_qualified_name().lstrip("/")      # as node_names lists it
    return {
        "nodes": sorted(n for n in node_names(node) if n != me),
        "topics": sorted((name, ",".join(types)) for name, types in node.get_topic_names_and_types()),
        "services": sorted(name for name, _types in node.get_service_names_and_types()
                           if not name.startswith(f"/{me}/") and "/_" not in name
                           and not name.rsplit("/", 1)[-1].endswith(("_parameters", "_parameter_types", "parameter_events"))
                           and not name.endswith(("/describe_parameters", "/get_parameters", "/set_parameters",
                                                  "/list_parameters", "/get_parameter_types",
                                                  "/set_parameters_atomically", "/get_type_description"))),
    }
