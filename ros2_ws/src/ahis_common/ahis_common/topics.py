"""Every topic of the rig graph: name, message type and QoS, defined once.

Nodes, the recorder, the CLI and the tests take names, types and QoS from here
and nowhere else. The QoS is described by the plain :class:`QosSpec` (no rclpy
import) so the recorder can write it into bags as rosbag2's
``offered_qos_profiles`` and pure code can reason about it;
:func:`ahis_common.ros.qos_profile` turns it into an rclpy ``QoSProfile``.

Streams at the 1 kHz tick are RELIABLE with a deep queue: the recorder must
record every sample (zero drops), and a lost command is a missed deadline.

Names: ``Topic.name`` and the service and action names here are the names in the root
namespace (what a graph started without a namespace has, what bags record and messages
quote). Nodes create their topics, services and actions under the *relative* name
(:func:`relative`), so a graph started in a namespace (``__ns:=/rig_a``, ``ahis up
--namespace rig_a``) has ``/rig_a/rig/adc`` and two rigs can share a DDS domain. The
graph-wide topics (/clock, /diagnostics, /ahis/node_ready) stay absolute, by ROS
convention; ``ahis up --namespace`` remaps /clock per graph.
"""
from __future__ import annotations

import importlib
import os
import re
from dataclasses import dataclass
from typing import Any

TICK_RATE_HZ = 1000.0
"""The rig's sample and control rate (RIG.md §1: 1 ms timer interrupt)."""
TICK_PERIOD_S = 1.0 / TICK_RATE_HZ
MAX_CATCH_UP_TICKS = 100
"""Real time: the most frames a late plant (or bridge) publishes at once to catch up; a tick later
than this skips the frames beyond (the physics still steps through them, the compensator steps
its estimator through the gap). 100 ms is the plant's command watchdog, past which the loop has
stopped anyway, and a longer burst would only delay every frame after it. So a frame of the
tick stream is at most this many periods late when it is published."""


@dataclass(frozen=True)
class QosSpec:
    """A QoS profile in rosbag2's vocabulary (values as in rmw's enums)."""

    history: str = "keep_last"          # keep_last | keep_all
    depth: int = 10
    reliability: str = "reliable"       # reliable | best_effort
    durability: str = "volatile"        # volatile | transient_local

    def as_rosbag2(self) -> dict[str, Any]:
        """The dict rosbag2 writes per profile into ``offered_qos_profiles``."""
        enum = {
            "history": {"keep_last": 1, "keep_all": 2},
            "reliability": {"reliable": 1, "best_effort": 2},
            "durability": {"transient_local": 1, "volatile": 2},
        }
        never = {"sec": 2147483647, "nsec": 4294967295}
        return {
            "history": enum["history"][self.history],
            "depth": self.depth,
            "reliability": enum["reliability"][self.reliability],
            "durability": enum["durability"][self.durability],
            "deadline": dict(never),
            "lifespan": dict(never),
            "liveliness": 1,
            "liveliness_lease_duration": dict(never),
            "avoid_ros_namespace_conventions": False,
        }


STREAM_QOS = QosSpec(depth=5000)
"""1 kHz rig streams: reliable, 5000 samples (5 s) of history.

Deep enough that a reader descheduled for a few seconds on a loaded machine
(or a lost datagram awaiting resend) gets every sample: with 200 the recorder
lost runs of ~23 samples over 60 s runs, and sensor nodes lagging a lockstep
plant skipped frames."""
STATUS_QOS = QosSpec(depth=20)
"""Status and progress topics (a few Hz to 100 Hz)."""
LATCHED_QOS = QosSpec(depth=1, durability="transient_local")
"""Last value kept for late joiners (safety status, step markers' consumers)."""
MARKER_QOS = QosSpec(depth=100, durability="transient_local")
"""Step markers: few, and every one matters to the analysis."""
CLOCK_QOS = QosSpec(depth=1, reliability="best_effort")
"""/clock as rclpy's time source subscribes to it."""
READY_QOS = QosSpec(depth=100, durability="transient_local")
"""Readiness announcements: each node publishes one, kept for late joiners; the depth lets one
reader hold the announcements of a whole graph (an unkeyed topic's reader history is shared
by all its writers)."""


@dataclass(frozen=True)
class Topic:
    """One topic of the graph."""

    key: str            # short name used in code and on the CLI
    name: str           # ROS name
    type_name: str      # ROS type, e.g. "ahis_msgs/msg/AdcFrame"
    qos: QosSpec
    recorded: bool = True   # recorded in every experiment bag
    description: str = ""
    graph_wide: bool = False  # absolute in every namespace (/clock, /diagnostics)

    @property
    def ros_name(self) -> str:
        """The name a node creates the topic under: relative (resolved in the node's namespace),
        absolute for a graph-wide topic."""
        return self.name if self.graph_wide else relative(self.name)

    @property
    def tick_stream(self) -> bool:
        """A 1 kHz rig stream: one message per tick, carrying the tick's ``sequence``."""
        return self.qos == STREAM_QOS

    @property
    def msg_class(self) -> type:
        """The generated Python message class (imported on first use)."""
        pkg, _, cls = self.type_name.split("/")
        return getattr(importlib.import_module(f"{pkg}.msg"), cls)


_TOPICS = [
    Topic("adc", "/rig/adc", "ahis_msgs/msg/AdcFrame", STREAM_QOS,
          description="raw ADC frame (volts) from the plant or the rig bridge, every tick"),
    Topic("motor_command", "/rig/motor_speed_command", "ahis_msgs/msg/MotorSpeedCommand", STREAM_QOS,
          description="servomotor speed command from the compensator"),
    Topic("disturbance_command", "/rig/disturbance_command", "ahis_msgs/msg/DisturbanceCommand", STREAM_QOS,
          description="roll-moment command from the roll actuator node"),
    Topic("truth", "/rig/truth", "ahis_msgs/msg/PlantTruth", STREAM_QOS,
          description="emulator ground truth (emulated plant only)"),
    Topic("lvdt", "/sensors/lvdt", "ahis_msgs/msg/LvdtReading", STREAM_QOS,
          description="calibrated displacements, roll angle and bounce"),
    Topic("pressure", "/sensors/pressure", "ahis_msgs/msg/PressureReading", STREAM_QOS,
          description="calibrated circuit pressures and the differential pressure"),
    Topic("controller_status", "/compensator/status", "ahis_msgs/msg/ControllerStatus", STATUS_QOS,
          description="compensator mode, armed state, estimate, timing"),
    Topic("sweep_progress", "/experiment/progress", "ahis_msgs/msg/SweepProgress", STATUS_QOS,
          description="experiment progress"),
    Topic("step_marker", "/experiment/step_marker", "ahis_msgs/msg/StepMarker", MARKER_QOS,
          description="one per recorded step: the window and its excitation"),
    Topic("safety_status", "/safety/status", "ahis_msgs/msg/SafetyStatus", LATCHED_QOS,
          description="monitored quantities, limits, trip state"),
    Topic("diagnostics", "/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", STATUS_QOS, graph_wide=True,
          description="ROS-convention diagnostics from the safety monitor"),
    Topic("clock", "/clock", "rosgraph_msgs/msg/Clock", CLOCK_QOS, recorded=False, graph_wide=True,
          description="emulated time in lockstep mode"),
    Topic("node_ready", "/ahis/node_ready", "diagnostic_msgs/msg/DiagnosticStatus", READY_QOS, recorded=False,
          graph_wide=True,
          description="one per node once its publishers, subscriptions and services exist "
                      "(name = node, values: pid, process token, process start time); "
                      "ahis_common.ros.announce_ready"),
]


def relative(name: str) -> str:
    """A root-namespace name (``/rig/adc``) as the relative name nodes create it under (``rig/adc``)."""
    return name.lstrip("/")


NAMESPACE_ENV = "AHIS_NAMESPACE"
"""The rig graph's namespace for the ``ahis`` commands when they are not given ``--namespace``."""
_NAMESPACE_SEGMENT = re.compile(r"[A-Za-z][A-Za-z0-9_]*")


def graph_namespace(given: str | None = None) -> str:
    """The namespace of the rig graph a command works on, as a ROS namespace (``/`` = the root):
    ``given`` (a ``--namespace`` option) or else ``$AHIS_NAMESPACE``. ValueError for a name ROS
    refuses, saying which rule it breaks."""
    text = (given if given is not None else os.environ.get(NAMESPACE_ENV, "")).strip().strip("/")
    if not text:
        return "/"
    bad = next((seg for seg in text.split("/") if not _NAMESPACE_SEGMENT.fullmatch(seg)), None)
    if bad is not None:
        raise ValueError(f"namespace {text!r}: segment {bad!r} must start with a letter and hold only "
                         "letters, digits and underscores")
    return "/" + text


def namespace_remaps(namespace: str) -> list[str]:
    """``--ros-args`` remapping rules that move a node into ``namespace`` (from :func:`graph_namespace`):
    its node namespace, and /clock (graph-wide by convention) to the namespace's own clock, so two
    graphs in lockstep on one domain keep their emulated times apart."""
    if namespace == "/":
        return []
    return ["-r", f"__ns:={namespace}", "-r", f"/clock:={namespace}/clock"]


TOPICS: dict[str, Topic] = {t.key: t for t in _TOPICS}
"""Every topic by key."""


def topic(key: str) -> Topic:
    """The topic with this key; a clear error naming the known keys otherwise."""
    try:
        return TOPICS[key]
    except KeyError:
        raise KeyError(f"unknown topic key {key!r}; known: {', '.join(TOPICS)}") from None


def by_name(name: str) -> Topic:
    """The topic with this ROS name (e.g. ``/sensors/lvdt``)."""
    for t in _TOPICS:
        if t.name == name:
            return t
    raise KeyError(f"unknown topic {name!r}; known: {', '.join(t.name for t in _TOPICS)}")


def recorded_topics() -> list[Topic]:
    """The topics every experiment bag records."""
    return [t for t in _TOPICS if t.recorded]


# Services: name -> type, also defined once.
SERVICES: dict[str, tuple[str, str]] = {
    "sweep_start": ("/experiment/start", "ahis_msgs/srv/StartSweep"),
    "sweep_stop": ("/experiment/stop", "ahis_msgs/srv/StopSweep"),
    "sweep_status": ("/experiment/status", "ahis_msgs/srv/GetSweepStatus"),
    "drop_test": ("/experiment/drop_test", "ahis_msgs/srv/RunDropTest"),
    "set_mode": ("/compensator/set_mode", "ahis_msgs/srv/SetControllerMode"),
    "arm": ("/compensator/arm", "std_srvs/srv/SetBool"),
    "set_disturbance": ("/roll_actuator/set_profile", "ahis_msgs/srv/SetProfile"),
    "set_excitation": ("/compensator/set_excitation", "ahis_msgs/srv/SetProfile"),
    "safety_reset": ("/safety/reset", "std_srvs/srv/Trigger"),
    "record_start": ("/recorder/start", "ahis_msgs/srv/StartRecording"),
    "record_stop": ("/recorder/stop", "ahis_msgs/srv/StopRecording"),
    "bridge_reset": ("/rig_bridge/reset_link_stop", "std_srvs/srv/Trigger"),
}


# Actions: name -> type, the long-running experiments (progress as feedback, cancel).
ACTIONS: dict[str, tuple[str, str]] = {
    "sweep": ("/experiment/sweep", "ahis_msgs/action/Sweep"),
    "drop_test": ("/experiment/drop", "ahis_msgs/action/DropTest"),
}


def _lookup(table: dict[str, tuple[str, str]], key: str, kind: str, submodule: str) -> tuple[str, type]:
    try:
        name, type_name = table[key]
    except KeyError:
        raise KeyError(f"unknown {kind} key {key!r}; known: {', '.join(table)}") from None
    pkg, _, cls = type_name.split("/")
    return name, getattr(importlib.import_module(f"{pkg}.{submodule}"), cls)


def action(key: str) -> tuple[str, type]:
    """(ROS name, generated action class) of an action by key."""
    return _lookup(ACTIONS, key, "action", "action")


def service(key: str) -> tuple[str, type]:
    """(ROS name, generated service class) of a service by key."""
    return _lookup(SERVICES, key, "service", "srv")
