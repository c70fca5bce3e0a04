"""Thin rclpy helpers shared by every node (the only rclpy-importing module here)."""
from __future__ import annotations

import os
import sys
import time
import uuid
from dataclasses import dataclass
from typing import Callable, Optional

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ahis_common.paramfile import ParameterFileError
from ahis_common.topics import QosSpec, Topic, service, topic


def qos_profile(spec: QosSpec) -> QoSProfile:
    """rclpy QoSProfile for a :class:`QosSpec`."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST if spec.history == "keep_last" else HistoryPolicy.KEEP_ALL,
        depth=spec.depth,
        reliability=(ReliabilityPolicy.RELIABLE if spec.reliability == "reliable"
                     else ReliabilityPolicy.BEST_EFFORT),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if spec.durability == "transient_local"
                    else DurabilityPolicy.VOLATILE),
    )


def publisher(node: Node, key: str):
    """Publisher for the topic ``key`` of ahis_common.topics (name, type, QoS from there)."""
    t: Topic = topic(key)
    return node.create_publisher(t.msg_class, t.name, qos_profile(t.qos))


def subscription(node: Node, key: str, callback: Callable, raw: bool = False, drain: int = 0,
                 pace_s: float = 0.0, **kwargs):
    """Subscription to the topic ``key`` with its defined type and QoS (``drain``, ``pace_s``: see below)."""
    t = topic(key)
    if drain:
        return drained_subscription(node, t.msg_class, t.name, callback, qos_profile(t.qos), raw=raw,
                                    batch=drain, pace_s=pace_s, **kwargs)
    return node.create_subscription(t.msg_class, t.name, callback, qos_profile(t.qos), raw=raw, **kwargs)


def drained_subscription(node: Node, msg_class, name: str, callback: Callable, qos: QoSProfile,
                         raw: bool = False, batch: int = 1000, pace_s: float = 0.0, **kwargs):
    """A subscription whose executor callback also handles what is already queued on it.

    One executor wake-up (wait-set rebuild, wait, dispatch) costs far more in rclpy than
    one ``take_message``, and more than a 1 kHz callback's own work; taking up to
    ``batch`` queued messages per wake-up lets a node that fell behind catch up at the
    cost of the takes alone. Messages of the topic are handled in order. ``callback``
    takes the message, or the message and its info dict (as rclpy's own callbacks).

    ``pace_s`` > 0 (observers only, never a node in the control loop or the safety
    path): sleep that long after each drain, so the next wake-up finds a batch instead
    of one message — an observer of six 1 kHz streams then wakes ~100 times a second
    instead of 6000 (benchmarks/demo_graph_lockstep.py). The topic's history depth
    (ahis_common.topics) must hold what arrives meanwhile; services of the node wait
    up to ``pace_s`` per paced subscription. ``sub.take_queued()`` handles what is queued now,
    outside the executor (a watchdog calls it before deciding a stream is silent).
    """
    import inspect
    with_info = len(inspect.signature(callback).parameters) >= 2
    holder: list = []

    def take_queued() -> None:
        sub = holder[0]
        for _ in range(batch):
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, raw)
            if taken is None:
                return
            callback(*taken) if with_info else callback(taken[0])

    if with_info:
        def on_message(msg, info) -> None:
            callback(msg, info)
            take_queued()
            if pace_s:
                time.sleep(pace_s)
    else:
        def on_message(msg) -> None:
            callback(msg)
            take_queued()
            if pace_s:
                time.sleep(pace_s)
    sub = node.create_subscription(msg_class, name, on_message, qos, raw=raw, **kwargs)
    holder.append(sub)
    sub.take_queued = take_queued   # for a node that must be up to date before it judges (a watchdog)
    return sub


def service_server(node: Node, key: str, callback: Callable, **kwargs):
    name, srv_type = service(key)
    return node.create_service(srv_type, name, callback, **kwargs)


def service_client(node: Node, key: str, **kwargs):
    name, srv_type = service(key)
    return node.create_client(srv_type, name, **kwargs)


def stamp_from_ns(ns: int):
    """builtin_interfaces/Time from integer nanoseconds."""
    from builtin_interfaces.msg import Time
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def stamp_to_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def call_service(node: Node, key: str, request, timeout_s: float = 10.0, client=None):
    """Call a service synchronously from outside a spinning executor (CLI, tests).

    A new client per call by default (a server that restarted, e.g. after SIGKILL, leaves a
    matched ghost that a kept client may keep sending to: seen in the tests); a caller that
    polls one long-lived graph passes its own ``client`` (the demo, see cli/demo.py).
    Raises TimeoutError with the service name when it is not there or does not answer.
    """
    own = client is None
    if own:
        client = service_client(node, key)
    try:
        if not client.wait_for_service(timeout_sec=timeout_s):
            raise TimeoutError(f"service {client.srv_name} is not available (is the graph up? 'bin/ahis status')")
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=timeout_s)
        if not future.done():
            client.remove_pending_request(future)
            raise TimeoutError(f"service {client.srv_name} did not answer within {timeout_s} s")
        return future.result()
    finally:
        if own:
            node.destroy_client(client)


PROCESS_TOKEN_ENV = "AHIS_PROCESS_TOKEN"
"""Environment variable by which whoever starts a process (the test harness) names that start;
a random token when unset. Together with the PID it tells this process's announcements from
those of an earlier process (a ghost in the graph) that had the same node name."""
_PROCESS_TOKEN = os.environ.get(PROCESS_TOKEN_ENV) or uuid.uuid4().hex
_PROCESS_STARTED_NS = time.time_ns()   # wall clock, ns: this module is imported at process start


@dataclass(frozen=True)
class ReadyAnnouncement:
    """What one node's readiness message says (topic ``node_ready``)."""

    node: str            # fully qualified node name, e.g. "/plant"
    pid: int
    token: str           # the process's PROCESS_TOKEN_ENV, or a random one
    started_ns: int      # the process's start, wall clock, ns

    @classmethod
    def from_msg(cls, msg) -> "ReadyAnnouncement":
        """Parse a ``diagnostic_msgs/DiagnosticStatus`` published by :func:`announce_ready`."""
        values = {kv.key: kv.value for kv in msg.values}
        try:
            return cls(msg.name, int(values["pid"]), values["token"], int(values["started_ns"]))
        except (KeyError, ValueError) as exc:
            raise ValueError(f"not a readiness announcement (name {msg.name!r}, values {values}): {exc}") from None


def announce_ready(node: Node):
    """Publish, latched (transient local), that ``node`` is built and about to spin.

    Call once the node's publishers, subscriptions, services and timers exist (``run_node``
    does; a process composing several nodes calls it for each). Waiters match the node name
    with the PID and token of the process they started, which a ghost participant of an
    earlier process cannot give. Returns the publisher (kept by the node for its lifetime).
    """
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
    pub = publisher(node, "node_ready")
    pub.publish(DiagnosticStatus(
        level=DiagnosticStatus.OK, name=node.get_fully_qualified_name(), message="ready",
        hardware_id=os.uname().nodename,
        values=[KeyValue(key="pid", value=str(os.getpid())), KeyValue(key="token", value=_PROCESS_TOKEN),
                KeyValue(key="started_ns", value=str(_PROCESS_STARTED_NS))]))
    return pub


def run_node(factory: Callable[[], Node], args: Optional[list[str]] = None,
             executor_factory: Callable[[], object] = SingleThreadedExecutor) -> int:
    """The whole ``main()`` of a node: init, build, announce readiness, spin, clean shutdown.

    SIGINT and SIGTERM end the spin (rclpy's handlers); the node's optional
    ``close()`` runs before it is destroyed, so files are finalised and
    outputs zeroed. A :class:`ParameterFileError` or ``ValueError`` raised while
    building the node is printed as one line and gives exit status 2.
    """
    rclpy.init(args=args if args is not None else sys.argv)
    node = None
    status = 0
    try:
        node = factory()
        executor = executor_factory()
        executor.add_node(node)
        announce_ready(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ParameterFileError, ValueError) as exc:
        print(f"[{getattr(node, 'get_name', lambda: 'node')()}] configuration error: {exc}", file=sys.stderr, flush=True)
        status = 2
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if callable(close):
                try:
                    close()
                except Exception as exc:  # noqa: BLE001 - report, still shut down
                    print(f"error while closing {node.get_name()}: {exc}", file=sys.stderr, flush=True)
            node.destroy_node()
        rclpy.try_shutdown()
    return status


def wait_for(predicate: Callable[[], bool], timeout_s: float, node: Optional[Node] = None,
             poll_s: float = 0.02) -> bool:
    """Spin ``node`` (if given) until ``predicate()`` holds or the time is up."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        if node is not None:
            rclpy.spin_once(node, timeout_sec=poll_s)
        else:
            time.sleep(poll_s)
    return predicate()
