"""Thin rclpy helpers shared by every node (the only rclpy-importing module here)."""
from __future__ import annotations

import faulthandler
import gc
import os
import signal
import socket
import sys
import threading
import time
import traceback
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Sequence

import rclpy
from rclpy.executors import (ConditionReachedException, Executor, ExternalShutdownException, MultiThreadedExecutor,
                             ShutdownException, SingleThreadedExecutor, TimeoutException)
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from ahis_common.paramfile import ParameterFileError
from ahis_common.scheduling import fifo_process, fifo_thread, one_cpu_for_teardown
from ahis_common.topics import QosSpec, Topic, graph_namespace, namespace_remaps, relative, service, topic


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


# -- in-process delivery (the composed layout) ---------------------------------------------

class InProcessBus:
    """Synchronous in-process delivery between the nodes of one rclpy context.

    The composed layout (one process holding the loop's nodes, see
    :func:`run_container`) enables one bus per context. Then :func:`publisher` gives an
    :class:`InProcessPublisher`: ``publish(msg)`` calls every in-process subscriber of
    that topic with the same message object, in the publisher's thread, in registration
    order — what rclcpp's intra-process manager does — and then writes the message to DDS
    (outside readers see the same names, types and QoS as in the separate layout). So the
    node that owns the tick (the plant or the rig bridge) runs the whole chain plant →
    sensors → compensator → plant for tick k inside its own publish call, and the command
    reaches the plant before any of the tick's DDS writes (≈ 25-35 µs each with outside
    readers, benchmarks/composed_tick_profile.py): they are not in the measurement →
    command path.

    Rules that follow from this:

    - An in-process subscriber gets a topic ONLY in-process once the topic has an
      in-process publisher (no double delivery): its DDS subscription is not created, or
      is destroyed by :meth:`seal`. Outside publishers of such a topic (a stock
      ``ros2 topic pub /rig/motor_speed_command``, a test's fake compensator) do not reach
      the composed subscribers; to drive the loop from outside, run the separate layout.
    - The message object is shared and publishers reuse theirs: a subscriber must not keep
      it after its callback returns (copy what it needs).
    - Callbacks run in the publisher's thread, not the executor's: state they share with
      the node's executor callbacks (services, timers) needs a lock or an atomic hand-off.
    - An exception in an in-process callback is logged (with its node's name) and counted;
      it does not reach the publisher, so a broken consumer cannot kill the tick thread
      (its missing output is what the watchdogs are for).
    """

    def __init__(self) -> None:
        self.subscribers: dict[str, list[tuple[Node, Callable]]] = {}
        self.publishers: dict[str, list["InProcessPublisher"]] = {}
        self._dds_subs: list[tuple[Node, str, object]] = []
        self.callback_errors = 0

    def has_publisher(self, name: str) -> bool:
        return bool(self.publishers.get(name))

    def deliver(self, name: str, msg) -> None:
        for node, callback in self.subscribers.get(name, ()):
            try:
                callback(msg)
            except Exception:  # noqa: BLE001 - see the class docstring
                self.callback_errors += 1
                if self.callback_errors <= 10:
                    node.get_logger().error(f"in-process callback on {name} failed:\n{traceback.format_exc()}")

    def seal(self) -> None:
        """Drop the DDS subscriptions of in-process subscribers whose topic now has an in-process publisher."""
        keep = []
        for node, name, sub in self._dds_subs:
            if self.has_publisher(name):
                node.destroy_subscription(sub)
            else:
                keep.append((node, name, sub))
        self._dds_subs = keep

    def stream_publishers(self) -> list:
        """The rclpy publishers of the in-process topics (for :func:`wait_for_observers`)."""
        return [p.dds for pubs in self.publishers.values() for p in pubs]


class InProcessPublisher:
    """An rclpy publisher that also delivers in-process (see :class:`InProcessBus`)."""

    def __init__(self, dds, bus: InProcessBus) -> None:
        self.dds = dds
        self._bus = bus
        self._name = dds.topic_name
        self._subs = bus.subscribers.setdefault(self._name, [])

    def publish(self, msg) -> None:
        if self._subs:
            self._bus.deliver(self._name, msg)
        self.dds.publish(msg)

    def __getattr__(self, item):   # topic_name, wait_for_all_acked, get_subscription_count, ...
        return getattr(self.dds, item)


_BUSES: dict[int, InProcessBus] = {}
_BUSES_LOCK = threading.Lock()


def enable_in_process(context=None) -> InProcessBus:
    """Turn on in-process delivery for every node of ``context`` (default: rclpy's global one)."""
    from rclpy.utilities import get_default_context
    ctx = context if context is not None else get_default_context()
    with _BUSES_LOCK:
        return _BUSES.setdefault(id(ctx), InProcessBus())


def in_process_bus(node: Node) -> Optional[InProcessBus]:
    """The bus of ``node``'s context, or None in the separate layout."""
    return _BUSES.get(id(node.context)) if _BUSES else None


LOOP_DDS_PRIORITY_OFFSET = -5
"""The rig-loop container's DDS threads run this far below the tick thread's priority."""


def set_loop_thread_priority(node: Node, priority: int) -> bool:
    """SCHED_FIFO at ``priority`` for the calling thread — the tick owner's loop thread (the
    plant's tick thread, the rig bridge's I/O thread) — when ``node`` runs in the composed
    layout, where the whole loop runs in that one thread, as ros2_control's controller manager
    runs its loop. On a loaded machine a normal-priority loop thread is descheduled for tens of
    ms, and every publish that wakes the SCHED_FIFO safety monitor hands it the CPU.

    ``priority`` 0 is normal scheduling. In the separate layout the rest of the loop runs in
    other processes at normal priority, and one real-time process starves them on two cores
    (measured: the compensator 100 ms behind, stale sensor streams): normal scheduling, said
    once. Without CAP_SYS_NICE: a warning, normal scheduling. Returns whether the thread now
    runs at SCHED_FIFO.
    """
    if priority <= 0:
        return False
    if in_process_bus(node) is None:
        node.get_logger().info(f"tick_priority {priority} applies in the composed layout only; normal scheduling")
        return False
    try:
        fifo_thread(priority)
    except (AttributeError, OSError) as exc:
        node.get_logger().warning(f"tick_priority {priority}: SCHED_FIFO refused ({exc}); normal scheduling")
        return False
    return True


def set_loop_process_priority(node: Node, priority: int) -> None:
    """For the tick owner's constructor, in the executor's thread, before it starts its loop
    thread (which then calls :func:`set_loop_thread_priority`): SCHED_FIFO ``priority`` - 1 for
    this thread and ``priority`` + :data:`LOOP_DDS_PRIORITY_OFFSET` for every other thread now
    at normal scheduling — DDS's receive and event threads — composed layout only.

    The executor thread shares the GIL with the loop thread, and a descheduled GIL holder
    would stall the loop just the same. The DDS threads take a writer's lock to match a new
    reader or answer its acknowledgements; at normal priority, a thread preempted while holding
    it stalled the loop thread's next write to that writer while a new reader's Python start-up
    had the CPU (``benchmarks/reader_join.py``, three runs of 8 joins, ticks late by over 30 ms:
    44, 14, 29 at normal priority; 1, 21, 1 real-time). Below the executor: the DDS threads'
    work never pre-empts the loop's. Above the safety monitor (``scheduling_priority`` 40): a burst of
    discovery work delays the monitor by milliseconds, and the monitor's own CPU must not delay
    the loop's writes (24 joins each: 19 ticks late by over 30 ms with the DDS threads at 30,
    6 at 45).
    """
    if priority <= 0 or in_process_bus(node) is None:
        return
    try:
        fifo_process(max(1, priority + LOOP_DDS_PRIORITY_OFFSET), keep_realtime=True)
        fifo_thread(max(1, priority - 1))
    except (AttributeError, OSError) as exc:
        node.get_logger().warning(f"tick_priority {priority}: SCHED_FIFO refused ({exc}); normal scheduling")


def publisher(node: Node, key: str):
    """Publisher for the topic ``key`` of ahis_common.topics (name, type, QoS from there).

    In the composed layout (:func:`enable_in_process`) the publisher also delivers to the
    in-process subscribers of the topic (:class:`InProcessBus`).
    """
    t: Topic = topic(key)
    pub = node.create_publisher(t.msg_class, t.ros_name, qos_profile(t.qos))
    bus = in_process_bus(node)
    if bus is None:
        return pub
    wrapped = InProcessPublisher(pub, bus)
    bus.publishers.setdefault(pub.topic_name, []).append(wrapped)
    return wrapped


FAST_HEARTBEAT_PROFILE = "fastdds_loop_writers.xml"
LOOPBACK_UDP_PROFILE = "fastdds_loop_transport.xml"
LOOP_TRANSPORT_ENV = "AHIS_LOOP_TRANSPORT"
"""``udp`` (unset: :func:`use_loopback_udp`'s profile) or ``shm`` (rmw_fastrtps's LOCALHOST set-up,
shared memory first): the transport of the processes that write and read the 1 kHz streams. A
lockstep graph sets ``shm`` for all of them (``ahis_bringup.graph.LOCKSTEP_PREFIX``)."""


def use_fast_heartbeats() -> None:
    """Make this process's DDS writers heartbeat every 10 ms (call before ``rclpy.init``).

    Reliable readers acknowledge, and ask for a lost sample again, only in answer to a
    heartbeat (Fast DDS default: every 3 s), and a writer heartbeats only while it holds
    unacknowledged samples. Two kinds of process want it:

    - the one that owns the tick in LOCKSTEP: :func:`wait_for_observers` returns when readers
      have acknowledged (measured: ~3 s per wait at the default);
    - the experiment processes (sweep manager, recorder), whose rare samples must arrive: a
      step marker, a record start/stop request or its reply that a busy reader dropped is
      resent after the next heartbeat, not seconds later (service request and reply writers
      take the default writer profile too, in rmw_fastrtps).

    Not for 1 kHz writers in real time: their samples are always unacknowledged, and the
    heartbeat work in Fast DDS's threads contends with the tick thread's writes (measured:
    16 % vs 6 % missed ticks on a loaded machine).
    """
    _add_profile(FAST_HEARTBEAT_PROFILE)


LOOP_PUBLICATION_MODE_ENV = "AHIS_LOOP_PUBLICATION_MODE"
"""SYNCHRONOUS gives the real-time container the rest of the graph's mode (to measure it)."""


def use_asynchronous_writes() -> None:
    """Let Fast DDS's own thread send this process's DDS writes (call before ``rclpy.init``).

    For the rig-loop container in real time: a write then queues the sample and returns, and
    the sends to the outside readers (one ``sendto`` per reader process on the loopback
    transport, :func:`use_loopback_udp`) run in Fast DDS's asynchronous thread, which
    :func:`set_loop_process_priority` puts below the tick thread. With the tick thread sending
    them itself, the tick period error p99 was 0.51-0.78 ms and the reading-to-command latency
    p99 0.7-2.4 ms; asynchronously 0.20-0.24 ms and 0.16-0.44 ms, no sample missed, 0 bag gaps
    in either (``ahis bench loop --seconds 20``, 4 runs each, alternating, 2026-12-24, slowed
    machine). The rest of the graph keeps ``bin/env.sh``'s synchronous writes, and so does a
    lockstep container: there the hand-off to Fast DDS's thread costs more than it frees
    (``ahis bench lockstep --seconds 20``, composed, 4 alternating rounds, 2026-12-25, slowed
    machine: synchronous 1.60 / 1.78 / 1.96 / 2.78x real time, asynchronous 1.14 / 1.26 / 1.55 /
    2.15x, every sample recorded in all eight).
    :data:`LOOP_PUBLICATION_MODE_ENV` overrides; a value other than SYNCHRONOUS or ASYNCHRONOUS
    raises ValueError.
    """
    mode = os.environ.get(LOOP_PUBLICATION_MODE_ENV) or "ASYNCHRONOUS"
    if mode not in ("SYNCHRONOUS", "ASYNCHRONOUS"):
        raise ValueError(f"{LOOP_PUBLICATION_MODE_ENV}={mode!r}: expected SYNCHRONOUS or ASYNCHRONOUS")
    os.environ["RMW_FASTRTPS_PUBLICATION_MODE"] = mode


def use_loopback_udp() -> bool:
    """Give this process's participant UDPv4 on 127.0.0.1 only (call before ``rclpy.init``).

    For the rig-loop container, whose tick thread writes the 1 kHz streams, and the processes
    of ours that read them: the safety monitor (which must receive them within its 100 ms
    stale timeout), the recorder (which must lose none), the live view and the sweep manager
    (its /rig/adc; at the default 212 KB receive buffer it lost datagrams under load). With rmw_fastrtps's
    LOCALHOST set-up a writer reaches a reader of another process on this host through shared
    memory, and its first write to a reader's participant opens that participant's
    shared-memory port in the writing thread, where Fast DDS's port health check can sleep a
    third of its 1 s timeout. So an observer that joined while the loop was armed (``ros2
    topic echo``, a recorder) stalled the tick by ~333 ms, or left the monitor's streams unread
    as long, and the monitor tripped on a stale stream (``benchmarks/reader_join.py``). A UDP
    write to a new locator is a ``sendto``. The profile's 4 MB receive buffer keeps a reader
    that is late to take its datagrams from losing them (the profile says why that matters).

    The profile (:data:`LOOPBACK_UDP_PROFILE`) also replaces what LOCALHOST gives: sockets on
    127.0.0.1 only (LOCALHOST's listen on every interface), no multicast, discovery by unicast
    to this host's participant ports. rmw_fastrtps applies its own transports under LOCALHOST
    and leaves them to the profile under SYSTEM_DEFAULT, so this process's range becomes
    SYSTEM_DEFAULT. Only LOCALHOST graphs without ``ROS_STATIC_PEERS`` change: a graph opened
    to the subnet or to named peers on purpose must stay reachable there. Returns whether the
    profile was applied.

    With :data:`LOOP_TRANSPORT_ENV` ``shm`` (a lockstep graph) the process keeps LOCALHOST's shared
    memory. A lockstep loop has no deadline for a joining reader to stall, and each write to a reader
    process costs less than a ``sendto`` on loopback: ``ahis bench lockstep --seconds 20``, composed,
    observers batch-scheduled, 3 alternating rounds (2026-12-25, slowed machine): UDP 1.94x real time
    median [1.76, 2.20], shared memory 2.43x [2.33, 2.52], every sample recorded in all six. A value
    other than udp or shm raises ValueError.
    """
    transport = os.environ.get(LOOP_TRANSPORT_ENV) or "udp"
    if transport not in ("udp", "shm"):
        raise ValueError(f"{LOOP_TRANSPORT_ENV}={transport!r}: expected udp or shm")
    if transport == "shm" or os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") != "LOCALHOST" \
            or os.environ.get("ROS_STATIC_PEERS"):
        return False
    _add_profile(LOOPBACK_UDP_PROFILE)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SYSTEM_DEFAULT"
    return True


def _add_profile(name: str) -> None:
    """Point Fast DDS at the profile file ``name`` of this package, merged into the one already set.

    Fast DDS reads one profile file: when one is set already (FASTDDS_/FASTRTPS_DEFAULT_PROFILES_FILE,
    e.g. the tests' short-lease profile) this process gets that file with ``name`` merged in
    (:func:`merged_profile`). Fast DDS 2.14 reads FASTRTPS_DEFAULT_PROFILES_FILE; both are set
    so that a later Fast DDS that reads the other one gets the same file.
    """
    own = Path(__file__).with_name(name)
    user = os.environ.get("FASTDDS_DEFAULT_PROFILES_FILE") or os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE")
    path = merged_profile(Path(user), own) if user else own
    os.environ["FASTDDS_DEFAULT_PROFILES_FILE"] = os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(path)


_FASTDDS_NS = "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"


def merged_profile(user: Path, addition: Path) -> Path:
    """``user``'s Fast DDS profile file with what ``addition`` sets and ``user`` leaves unset.

    ``addition`` may hold a default ``data_writer`` (added when ``user`` has no default
    writer), a default ``participant`` (added whole when ``user`` has none; else its
    ``rtps`` settings fill in the ones ``user``'s default participant leaves unset, so
    ``user``'s win) and ``transport_descriptors`` (added). Returns ``user`` itself when
    nothing is added or it cannot be read as a profile file; else a file in the temp
    directory named by its content.
    """
    import copy
    import hashlib
    import tempfile
    import xml.etree.ElementTree as ET
    ET.register_namespace("", _FASTDDS_NS)
    tag = lambda name: f"{{{_FASTDDS_NS}}}{name}"  # noqa: E731
    try:
        tree = ET.parse(user)
    except (OSError, ET.ParseError):
        return user
    root = tree.getroot()
    profiles = root if root.tag == tag("profiles") else root.find(tag("profiles"))
    if profiles is None:
        return user
    extra = ET.parse(addition).getroot()

    def default(kind: str, where) -> Optional[ET.Element]:
        return next((e for e in where.iter(tag(kind)) if e.get("is_default_profile") == "true"), None)

    def fill(into, add) -> None:
        # element by element; rtps and builtin are opened, anything else (a locator list, the
        # transport list) is one setting, taken whole or not at all
        for child in add:
            have = into.find(child.tag)
            if have is None:
                into.append(copy.deepcopy(child))
            elif child.tag in (tag("rtps"), tag("builtin")):
                fill(have, child)

    before = ET.tostring(root)
    writer = default("data_writer", extra)
    if writer is not None and default("data_writer", profiles) is None:
        profiles.append(writer)
    for descriptors in extra.iter(tag("transport_descriptors")):
        mine = profiles.find(tag("transport_descriptors"))
        if mine is None:
            mine = ET.Element(tag("transport_descriptors"))
            profiles.insert(0, mine)
        mine.extend(descriptors)
    participant = default("participant", extra)
    if participant is not None:
        theirs = default("participant", profiles)
        if theirs is None:
            profiles.append(participant)
        else:
            fill(theirs, participant)
    if ET.tostring(root) == before:
        return user
    # named by content, so every process of a graph shares one file instead of leaving one each
    data = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    out = Path(tempfile.gettempdir()) / f"ahis-fastdds-{hashlib.sha256(data).hexdigest()[:16]}.xml"
    if not out.exists():
        fd, tmp = tempfile.mkstemp(prefix="ahis-fastdds-", suffix=".tmp", dir=out.parent)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, out)   # atomic: a process starting beside this one never reads half a file
    return out


def count_subscribers(node: Node, key: str) -> int:
    """Subscribers of the topic ``key``: DDS ones plus, in the composed layout, in-process ones."""
    t = topic(key)
    bus = in_process_bus(node)
    local = len(bus.subscribers.get(node.resolve_topic_name(t.ros_name), ())) if bus is not None else 0
    return node.count_subscribers(t.ros_name) + local


def wait_for_observers(node: Node, timeout_s: float) -> bool:
    """Block until every matched reader acknowledged what the loop published (lockstep back-pressure).

    Reliable KEEP_LAST writers overwrite samples a reader has not acknowledged once it lags
    by more than the history depth; a lockstep plant that runs faster than an outside
    observer (the recorder) calls this every N ticks, N well below the depth of
    ``topics.STREAM_QOS``, so the observer can lag but loses nothing. Composed layout: the
    stream publishers of every node on the bus; separate layout: ``node``'s own.
    Returns False when some reader did not acknowledge within ``timeout_s`` (one deadline
    for all publishers: the loop must not stall longer than that, or the sweep manager
    declares the plant lost).
    """
    from rclpy.duration import Duration
    bus = in_process_bus(node)
    pubs = bus.stream_publishers() if bus is not None else list(node.publishers)
    deadline = time.monotonic() + timeout_s
    for pub in pubs:
        if pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE and pub.get_subscription_count() > 0:
            left = deadline - time.monotonic()
            if left <= 0 or not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                return False
    return True


def subscription(node: Node, key: str, callback: Callable, raw: bool = False, drain: int = 0,
                 pace_s: float = 0.0, batched: bool = False, **kwargs):
    """Subscription to the topic ``key`` with its defined type and QoS (``drain``, ``pace_s``,
    ``batched``: see :func:`drained_subscription`).

    Composed layout: a plain (not raw, no message info) subscription is also registered on
    the in-process bus; once the topic has an in-process publisher it gets the topic only
    from there (its DDS subscription is not created, or is removed by
    :meth:`InProcessBus.seal`). Returns the DDS subscription, or None when there is none.
    """
    t = topic(key)
    bus = in_process_bus(node)
    if bus is not None and not raw and not kwargs and len(_parameters(callback)) < 2:
        if batched:   # in-process delivery is synchronous: every batch is one message
            callback = (lambda cb: lambda msg: cb((msg,)))(callback)
        name = node.resolve_topic_name(t.ros_name)   # the bus's key: the DDS topic it stands in for
        bus.subscribers.setdefault(name, []).append((node, callback))
        if bus.has_publisher(name):
            return None
        sub = node.create_subscription(t.msg_class, t.ros_name, callback, qos_profile(t.qos))
        bus._dds_subs.append((node, name, sub))
        return sub
    if drain:
        return drained_subscription(node, t.msg_class, t.ros_name, callback, qos_profile(t.qos), raw=raw,
                                    batch=drain, pace_s=pace_s, batched=batched, **kwargs)
    return node.create_subscription(t.msg_class, t.ros_name, callback, qos_profile(t.qos), raw=raw, **kwargs)


def take_next(sub, raw: bool = False):
    """The oldest message queued on the subscription ``sub``, taken outside the executor:
    ``(message, info)``, or None when nothing is queued. rclpy has no public call for it; a node
    uses it to be up to date before it judges a stream (or its silence) itself."""
    with sub.handle:
        return sub.handle.take_message(sub.msg_type, raw)


def drained_subscription(node: Node, msg_class, name: str, callback: Callable, qos: QoSProfile,
                         raw: bool = False, batch: int = 1000, pace_s: float = 0.0, batched: bool = False,
                         **kwargs):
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
    up to ``pace_s`` per paced subscription. ``sub.take_queued()`` handles what is queued now
    (up to ``batch`` messages), outside the executor, and returns how many it took (the
    recorder calls it until it returns 0 before closing).

    ``batched``: ``callback`` takes the tuple of messages of one wake-up instead (oldest
    first, no info), so a node in the loop can answer only the newest of a backlog.
    """
    holder: list = []
    if batched:
        def take_batch(first=None) -> int:
            sub = holder[0]
            msgs = [] if first is None else [first]
            while len(msgs) < batch:
                taken = take_next(sub, raw)
                if taken is None:
                    break
                msgs.append(taken[0])
            if msgs:
                callback(tuple(msgs))
            return len(msgs)

        sub = node.create_subscription(msg_class, name, take_batch, qos, raw=raw, **kwargs)
        holder.append(sub)
        sub.take_queued = take_batch
        return sub
    with_info = len(_parameters(callback)) >= 2

    def take_queued() -> int:
        sub = holder[0]
        for count in range(batch):
            taken = take_next(sub, raw)
            if taken is None:
                return count
            callback(*taken) if with_info else callback(taken[0])
        return batch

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
    sub.take_queued = take_queued   # for a node that must be up to date first (the recorder closing)
    return sub


class PolledStreams:
    """Subscriptions that a thread of their own takes every ``period_s``, outside any executor.

    For a node that reads a 1 kHz stream it can take in batches while its executor serves many
    other entities. Every executor wake-up rebuilds the wait set over all of the node's entities
    (parameter services, timers, clients, action servers, QoS event handlers) before it
    dispatches: the sweep manager (a MultiThreadedExecutor over two action servers and their
    services), idle beside the real-time loop, took 23.4 % of a core with /rig/adc as a paced
    subscription of its executor, 13.8 % with /rig/adc taken here and 8.7 % without it
    (``bin/ahis up``, one run each, 2026-12-24, slowed machine); the safety monitor, its three
    streams and its watchdog here and read raw, 31 % → 18 % (docs/ARCHITECTURE.md, "Executor
    cost"). Here the subscriptions live on a private node,
    ``<node name>_streams`` in the node's namespace, that no executor spins; the thread takes
    what each holds (the topic's history must hold ``period_s`` of it) and calls its callback
    once per message, oldest first.

    Callbacks run in the polling thread, not the executor's: state they share with the node's
    executor callbacks needs a lock. ``after_poll()``, if given, runs in the thread after every
    round (a watchdog that judges the streams just taken). The thread starts with :meth:`start`
    (after the node is built, so that it inherits the node's scheduling) and ends with
    :meth:`close`. An exception in it is logged and stops the process with a failure
    (:func:`request_shutdown`): a node must not run on without the streams it judges.
    """

    def __init__(self, node: Node, period_s: float, after_poll: Optional[Callable[[], None]] = None) -> None:
        if not period_s > 0:
            raise ValueError(f"PolledStreams period must be > 0 s, got {period_s}")
        self.period_s = period_s
        self.owner = node
        self.node = Node(f"{node.get_name()}_streams", namespace=node.get_namespace(), context=node.context,
                         use_global_arguments=False, start_parameter_services=False)
        self._subs: list[tuple[object, Callable, bool]] = []
        self._after_poll = after_poll
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"{node.get_name()}-streams", daemon=True)

    def subscribe(self, key: str, callback: Callable, raw: bool = False) -> None:
        """Take the topic ``key`` (its defined type and QoS); ``callback(msg)`` per message, or
        ``callback(bytes)`` (the serialized CDR message) with ``raw``."""
        t = topic(key)
        self._subs.append((self.node.create_subscription(t.msg_class, t.ros_name, lambda _m: None,
                                                         qos_profile(t.qos), raw=raw), callback, raw))

    def start(self) -> "PolledStreams":
        self._thread.start()
        return self

    def poll(self) -> int:
        """Take and handle what every subscription holds now (what the thread does every
        ``period_s``; call it yourself only while the thread is not started). Returns how many
        messages."""
        taken = 0
        for sub, callback, raw in self._subs:
            while True:
                got = take_next(sub, raw)
                if got is None:
                    break
                taken += 1
                callback(got[0])
        return taken

    def _run(self) -> None:
        next_poll = time.monotonic()
        while not self._stop.is_set():
            try:
                self.poll()
                if self._after_poll is not None:
                    self._after_poll()
            except Exception as exc:  # noqa: BLE001 - reported, and the process stops
                if self._stop.is_set() or not self.node.context.ok():
                    return   # closing: the node or its context destroyed meanwhile
                name = self._thread.name
                self.owner.get_logger().fatal(f"{name} failed, stopping the process:\n{traceback.format_exc()}")
                request_shutdown(self.owner, f"{name} failed: {exc!r}", failed=True)
                return
            next_poll += self.period_s
            delay = next_poll - time.monotonic()
            if delay < 0:
                next_poll, delay = time.monotonic(), 0.0   # behind: poll again at once, no burst of catch-ups
            self._stop.wait(delay)

    def close(self) -> None:
        """Stop the thread (after its current round) and destroy the private node."""
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self.node.destroy_node()


def _parameters(callback: Callable) -> list:
    import inspect
    return list(inspect.signature(callback).parameters)


def service_server(node: Node, key: str, callback: Callable, **kwargs):
    name, srv_type = service(key)
    return node.create_service(srv_type, relative(name), callback, **kwargs)


def service_client(node: Node, key: str, **kwargs):
    name, srv_type = service(key)
    return node.create_client(srv_type, relative(name), **kwargs)


def client_node(name: str, namespace: str | None = None) -> Node:
    """An rclpy node (after ``rclpy.init``) for a command-line client of the graph, in the graph's
    namespace (:func:`graph_namespace`) with the graph's remapping rules, so names resolve as for
    the graph's own nodes (/clock included)."""
    remaps = namespace_remaps(graph_namespace(namespace))
    return rclpy.create_node(name, cli_args=["--ros-args", *remaps] if remaps else None)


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
            raise TimeoutError(f"service {node.resolve_service_name(client.srv_name)} is not available "
                               "(is the graph up? 'bin/ahis status')")
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=timeout_s)
        if not future.done():
            client.remove_pending_request(future)
            raise TimeoutError(f"service {node.resolve_service_name(client.srv_name)} did not answer within {timeout_s} s")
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


SHUTDOWN_SIGNALS = (signal.SIGINT, signal.SIGTERM)
WIND_DOWN_S = 4.0
"""How long the executor keeps spinning after a stop request for nodes that wind down
(:func:`run_node`, ``wind_down``): below the 5 s that ``ahis down`` and the test harness
allow between SIGINT and SIGKILL."""
LINGER_S = 0.5
"""After every close(): how long the nodes' writers stay for their readers to acknowledge the
last samples (a zero command, a final status) before they are destroyed. A sample published
just before its writer goes can miss a reader that is still taking the stream; with Fast DDS's
default heartbeat period (3 s) an acknowledgement often takes longer than this, so the wait
is mostly a bounded grace for the readers, not a guarantee."""
EXECUTOR_STOP_S = 2.0
"""How long to wait for executor callbacks still running (a multi-threaded executor's) to end."""
EVENTS_SPIN_S = 0.05
"""The timeout of each ``spin_once`` of an :func:`events_executor`: how soon its spin loop sees
a stop request (it takes no guard condition to be woken by one)."""
HUNG_STOP_S = 3.0
"""A process still running this long after a stop request while spinning, after its spin loop
ended, or after its nodes' wind-down, writes every thread's stack to stderr, its log
(``faulthandler``). Each step takes well under a second; 3 s is below the 5 s after which
``ahis down`` and the test harness SIGKILL, so a shutdown that hangs leaves where it hung in
the log."""


class StopRequest:
    """The one stop request of a process's nodes: SIGINT, SIGTERM, or a node's own
    (:func:`request_shutdown`). Setting it wakes the executor (a guard condition of the
    first node), so the spin loop sees it at once even when no callback is due."""

    def __init__(self) -> None:
        self.reason = ""
        self.failed = False
        """A node asked to stop because part of it failed: the process exits with status 1."""
        self._event = threading.Event()
        self._lock = threading.Lock()
        self._guard = None

    def attach(self, node: Node) -> None:
        with self._lock:
            self._guard = node.create_guard_condition(lambda: None)
            if self._event.is_set():
                self._guard.trigger()

    def detach(self) -> None:
        """Before the nodes are destroyed: later requests only set the flag."""
        with self._lock:
            self._guard = None

    def set(self, reason: str, failed: bool = False) -> None:
        with self._lock:
            if not self._event.is_set():
                self.reason = reason
                self.failed = failed
                self._event.set()
                if self._guard is not None:   # spinning (a node still being built is not hung)
                    faulthandler.dump_traceback_later(HUNG_STOP_S)
            if self._guard is not None:
                self._guard.trigger()

    def is_set(self) -> bool:
        return self._event.is_set()


class _SignalWatcher:
    """SIGINT and SIGTERM become a :class:`StopRequest`, while rclpy's context stays valid.

    rclpy's own handlers shut the context down inside the signal handler, under the nodes'
    running callbacks and threads (their next publish fails). Here the process's Python
    handler does nothing itself: the main thread may be blocked in the executor's wait
    (C code, where Python handlers do not run), so the signal number also goes to a wake-up
    socket (``signal.set_wakeup_fd``) that a thread reads and turns into the stop request.
    """

    def __init__(self, stop: StopRequest) -> None:
        self._stop = stop
        self._read, self._write = socket.socketpair()
        self._write.setblocking(False)
        self._previous = {sig: signal.signal(sig, self._on_signal) for sig in SHUTDOWN_SIGNALS}
        self._previous_fd = signal.set_wakeup_fd(self._write.fileno(), warn_on_full_buffer=False)
        self._thread = threading.Thread(target=self._watch, name="ahis-stop-signals", daemon=True)
        self._thread.start()

    @staticmethod
    def _on_signal(_signum, _frame) -> None:
        pass   # the watcher thread acts on it (see the class docstring)

    def _watch(self) -> None:
        while True:
            try:
                data = self._read.recv(16)
            except OSError:
                return
            if not data:
                return
            for signum in data:
                if signum in SHUTDOWN_SIGNALS:
                    self._stop.set(signal.Signals(signum).name)

    def restore(self) -> None:
        signal.set_wakeup_fd(self._previous_fd)
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._write.close()      # the watcher's recv returns b""
        self._thread.join(timeout=1.0)
        self._read.close()


_STOPS: dict[int, StopRequest] = {}


def request_shutdown(node: Node, reason: str, failed: bool = False) -> None:
    """End the process's spin as a signal would (close() runs, then the context goes).

    For a node that decides to stop by itself (the plant after ``duration_s``), or that cannot
    go on (``failed``: the process then exits with status 1). A node not run by
    :func:`run_node` / :func:`run_container` gets its context shut down instead.
    """
    stop = _STOPS.get(id(node.context))
    if stop is not None:
        stop.set(reason, failed)
    else:
        node.context.try_shutdown()


def events_executor():
    """rclpy's EventsExecutor (C++): its wake-ups dispatch what is ready without rebuilding a
    wait set over every entity of every node in Python, as the SingleThreadedExecutor does
    (~1 ms of CPU per wake-up in a node with ~40 entities).

    For the real-time rig-loop container (``ahis_bringup.rig_loop``), whose executor thread
    shares the GIL with the tick thread, and for the safety monitor's own process, whose
    executor thread (SCHED_FIFO, above every reader) woke ~100 times a second for statuses and
    timers. Not for a node that waits on a service call inside a callback (the sweep manager:
    it needs its callback groups and threads). In rclpy 7.1.5 it takes no guard condition
    ("Guard conditions not supported") and ``spin_once()`` without a timeout, once woken,
    spins at 100 % of a core: :func:`run_node` and :func:`run_container` spin it with :data:`EVENTS_SPIN_S`
    timeouts instead, and a stop request is seen within that.
    """
    from rclpy.experimental import EventsExecutor
    return EventsExecutor()


class PooledExecutor(MultiThreadedExecutor):
    """rclpy's MultiThreadedExecutor, less its busy wait: for a node whose callbacks block
    (the sweep manager's run waits on service calls, its action holds a thread for a run).

    In rclpy 7.1 (Jazzy) the executor yields a callback's task again on every pass of its wait
    loop until a pool thread has started it, and MultiThreadedExecutor submits it to the pool
    each time; meanwhile the pool thread that should start it waits for the GIL that this loop
    holds. An idle node with a 10 Hz timer and a 20 Hz subscription took a whole core (86–112 %)
    and ran a third of its callbacks (benchmarks/multithreaded_executor_spin.py); the sweep manager
    took half a core in ``ahis bench lockstep``, ~2 000 dispatches a second for a 20 Hz
    subscription. Later rclpy fixed it (discussed in ros2/rclpy#1547). Here a task goes to the
    pool once; yielded again before a pool thread started it, the executor waits for that start
    (at most :attr:`START_WAIT_S`) instead of looping. A coroutine task that awaits is handed
    to the pool again each time it is yielded, as in rclpy.
    """

    START_WAIT_S = 0.05
    """Longest wait for a queued task to start (all pool threads busy) before the loop goes on."""

    def __init__(self, num_threads: Optional[int] = None, context=None) -> None:
        super().__init__(num_threads=num_threads, context=context)
        self._starts: dict[object, threading.Event] = {}   # tasks in the pool, not finished

    def _spin_once_impl(self, timeout_sec=None, wait_condition: Callable[[], bool] = lambda: False) -> None:
        try:
            handler, _entity, _node = self.wait_for_ready_callbacks(timeout_sec, None, wait_condition)
        except (ExternalShutdownException, ShutdownException, TimeoutException, ConditionReachedException):
            return
        started = self._starts.get(handler)
        if started is not None:
            started.wait(self.START_WAIT_S)
            return
        started = self._starts[handler] = threading.Event()

        def run() -> None:
            started.set()
            try:
                handler()
            finally:
                self._starts.pop(handler, None)
        self._executor.submit(run)
        self._futures.append(handler)
        for future in self._futures[:]:
            if future.done():
                self._futures.remove(future)
                future.result()   # a callback's exception ends the spin, as in MultiThreadedExecutor


EXECUTORS = {"events": events_executor, "single": SingleThreadedExecutor}
"""What :func:`executor_from_env` chooses from."""


def executor_from_env(env_name: str, default: str = "events") -> Callable[[], object]:
    """The executor factory the environment variable ``env_name`` names (a key of
    :data:`EXECUTORS`; unset or empty: ``default``), so that a process can be run with the
    other one to compare, or to fall back. ValueError naming the variable and the value."""
    choice = os.environ.get(env_name) or default
    if choice not in EXECUTORS:
        raise ValueError(f"{env_name} must be {' or '.join(map(repr, EXECUTORS))}, got {choice!r}")
    return EXECUTORS[choice]


NODE_EXECUTOR_ENV = "AHIS_NODE_EXECUTOR"
"""``events`` (unset: the default) or ``single``: the executor of a loop node that runs in its own
process (the separate layout, ``ros2 run``): lvdt_sensor, pressure_sensor, roll_actuator,
compensator, and the plant in real time (in lockstep its zero-period timers need the
SingleThreadedExecutor), through :func:`run_loop_node`. There every reading crosses a process and
wakes the receiver's executor, and the SingleThreadedExecutor's wait-set rebuilds in Python cost
more than the tick. ``ahis bench loop --seconds 20 --layout separate`` (2026-12-25, slowed machine,
two sittings of 3 alternating rounds): missed 3.4–29 % → 0–2.7 %, latency p50 177–252 ms →
2.6–26 ms; the plant on it as well: latency p50 10–25 → 3–8 ms. Better in every pair, but the
layout still does not hold real time on two cores (the composed one does). A lockstep graph sets
``single`` (``ahis_bringup.graph.LOCKSTEP_PREFIX``): with events one of two separate lockstep runs
missed 2 deadlines, and a missed deadline makes a lockstep run's results depend on the machine.
benchmarks/README.md's measurement history has every figure."""


def run_loop_node(factory: Callable[[], Node], args: Optional[list[str]] = None) -> int:
    """``main()`` of a loop node in its own process: :func:`run_node` with the executor
    :data:`NODE_EXECUTOR_ENV` names."""
    return run_node(factory, args, executor_env=NODE_EXECUTOR_ENV)


def run_node(factory: Callable[[], Node], args: Optional[list[str]] = None,
             executor_factory: Callable[[], object] = SingleThreadedExecutor, loopback_udp: bool = False,
             executor_env: Optional[str] = None) -> int:
    """The whole ``main()`` of a node: init, build, announce readiness, spin, clean shutdown.

    The process's choices from the environment, each made before ``rclpy.init``; a bad value is
    one line naming the variable and the value, exit status 2, no node built:

    - ``executor_env``: the variable that chooses the executor instead of ``executor_factory``
      (:func:`executor_from_env`, ``events`` when unset);
    - ``loopback_udp``: a reader of the loop's 1 kHz streams; :func:`use_loopback_udp` (its
      docstring says why), which reads :data:`LOOP_TRANSPORT_ENV`.

    Once built, every object made so far is frozen out of the garbage collector's walks
    (``gc.freeze``), so a full collection cannot stall a real-time thread for tens of ms.

    Shutdown, on SIGINT, SIGTERM or :func:`request_shutdown`, in this order, with rclpy's
    context valid throughout (rclpy's own signal handlers are not installed):

    1. the spin loop ends (the executor is woken at once; no callback is cut short);
    2. a node's optional ``wind_down()`` is called (the executor still spins, so its services
       and clients work) and returns None or a callable that says when it is done; the executor
       spins until then, at most :data:`WIND_DOWN_S`;
    3. the executor stops (running callbacks end); each node's optional ``close()`` runs — it
       stops the node's own threads and may still publish (outputs zeroed, bags finalised);
    4. the writers linger (:data:`LINGER_S`) for their readers' acknowledgements; every thread
       moves to one CPU at normal scheduling (:func:`ahis_common.scheduling.one_cpu_for_teardown`);
       nodes are destroyed, the context is shut down. Exit status 0, or 1 when a node
       asked to stop because part of it failed (``request_shutdown(..., failed=True)``).

    A :class:`ParameterFileError` or ``ValueError`` raised while building the node is printed
    as one line and gives exit status 2.
    """
    try:
        if executor_env is not None:
            executor_factory = executor_from_env(executor_env)
        if loopback_udp:
            use_loopback_udp()
    except ValueError as exc:
        print(f"[node] configuration error: {exc}", file=sys.stderr, flush=True)
        return 2
    return _run([factory], args if args is not None else sys.argv, executor_factory, composed=False)


def run_container(factories: Sequence[Callable[[], Node]], args: Optional[list[str]] = None,
                  executor_factory: Callable[[], object] = SingleThreadedExecutor) -> int:
    """``main()`` of a composed process: several nodes, one context, in-process delivery.

    ``factories`` build the nodes in order (each with its own name, parameters, services
    and topics, e.g. ``lambda: PlantNode(cli_args=[...], use_global_arguments=False)``).
    Build the node that owns the tick LAST: its subscriptions then find their in-process
    publishers already there, and nothing is published before the others subscribe. One
    executor spins every node (services, parameters, timers, outside subscriptions); the
    loop itself runs in the tick owner's publish calls (:class:`InProcessBus`). Errors and
    shutdown as :func:`run_node`; ``close()`` runs for every built node, last built first
    (the tick owner stops its tick before the nodes it calls are closed).
    """
    return _run(list(factories), args if args is not None else sys.argv[:1], executor_factory, composed=True)


def _run(factories: list[Callable[[], Node]], args: list[str], executor_factory: Callable[[], object],
         composed: bool) -> int:
    stop = StopRequest()
    signals = _SignalWatcher(stop)   # before init: a signal during start-up also ends cleanly
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    from rclpy.utilities import get_default_context
    _STOPS[id(get_default_context())] = stop
    bus = enable_in_process() if composed else None
    nodes: list[Node] = []
    executor = None
    try:
        try:
            for factory in factories:
                nodes.append(factory())
        except (ParameterFileError, ValueError) as exc:
            if composed:
                where = f"container, nodes built: {', '.join(n.get_name() for n in nodes) or 'none'}"
            else:
                where = "node"
            print(f"[{where}] configuration error: {exc}", file=sys.stderr, flush=True)
            return 2
        if bus is not None:
            bus.seal()
        # What imports and construction made lives as long as the process. Frozen, it is out of
        # the cyclic collector's walks: a full collection holds the GIL in whichever thread
        # triggers it, the real-time tick thread included. Over the ~90 000 objects of the
        # composed loop one takes ~30 ms (a 40 ms late tick every ~20 s, measured); over what
        # the running nodes allocate, under 1 ms.
        gc.freeze()
        executor = executor_factory()
        for node in nodes:
            executor.add_node(node)
        # rclpy's Python executors are woken by the stop request's guard condition; its C++
        # EventsExecutor takes none (events_executor)
        python_executor = isinstance(executor, Executor)
        if python_executor:
            stop.attach(nodes[0])
        for node in nodes:
            announce_ready(node)
        while not stop.is_set():
            executor.spin_once() if python_executor else executor.spin_once(timeout_sec=EVENTS_SPIN_S)
        faulthandler.dump_traceback_later(HUNG_STOP_S)
        for node in nodes:
            node.get_logger().info(f"{stop.reason}: stopping")
        _wind_down(executor, nodes)
    except ExternalShutdownException:
        pass   # the context was shut down from outside this runner: close() cannot publish
    finally:
        stop.detach()
        if executor is not None:
            _stop_executor(executor)
        for node in reversed(nodes):
            _close(node)
        _linger(nodes)
        one_cpu_for_teardown()   # the last destroy_node deletes the DDS participant
        for node in reversed(nodes):
            node.destroy_node()
        if composed:
            with _BUSES_LOCK:
                _BUSES.clear()
        _STOPS.clear()
        rclpy.try_shutdown()
        signals.restore()
        faulthandler.cancel_dump_traceback_later()
    return 1 if stop.failed else 0


def _stop_executor(executor) -> None:
    """No callback starts any more and those still running have ended (for close()).

    rclpy Jazzy's ``Executor.shutdown`` does not wait for running callbacks (its wait is
    skipped) and leaves a MultiThreadedExecutor's queued callbacks to run; both are done
    here through the executor's thread pool and work tracker.
    """
    pool = getattr(executor, "_executor", None)
    if pool is not None:
        pool.shutdown(wait=False, cancel_futures=True)
    tracker = getattr(executor, "_work_tracker", None)
    if tracker is not None:
        tracker.wait(EXECUTOR_STOP_S)
    executor.shutdown(timeout_sec=0)


def _wind_down(executor, nodes: Sequence[Node]) -> None:
    pending = []
    for node in nodes:
        wind_down = getattr(node, "wind_down", None)
        done = wind_down() if callable(wind_down) else None
        if done is not None:
            pending.append(done)
    if not pending:
        return
    faulthandler.cancel_dump_traceback_later()      # a wind-down may take WIND_DOWN_S
    deadline = time.monotonic() + WIND_DOWN_S
    while pending and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        pending = [done for done in pending if not done()]
    faulthandler.dump_traceback_later(HUNG_STOP_S)   # the teardown's own time starts now


def _linger(nodes: Sequence[Node]) -> None:
    """Wait (at most :data:`LINGER_S` in all) until every matched reliable reader acknowledged."""
    from rclpy.duration import Duration
    deadline = time.monotonic() + LINGER_S
    for node in nodes:
        for pub in node.publishers:
            left = deadline - time.monotonic()
            if left <= 0:
                return
            if pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE and pub.get_subscription_count() > 0:
                try:
                    pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
                except Exception:  # noqa: BLE001 - a publisher destroyed by its node's close()
                    pass


def _close(node: Node) -> None:
    close = getattr(node, "close", None)
    if callable(close):
        try:
            close()
        except Exception as exc:  # noqa: BLE001 - report, still shut down
            print(f"error while closing {node.get_name()}: {exc}", file=sys.stderr, flush=True)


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
