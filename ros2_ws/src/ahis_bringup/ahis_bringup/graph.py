"""The rig graph's configurations: which nodes run, with which configuration files, in which processes.

One definition used by ``ahis up``, the demo, the benchmarks, the launch files (for
full ROS installs) and the tests, so all start the same nodes with the same files.

Two layouts (:data:`LAYOUTS`):

- ``composed`` (default): the nodes of the 1 kHz loop (:data:`LOOP_NODES`: the plant or the
  rig bridge, both sensors, the roll actuator, the compensator) run as separate rclpy nodes
  in ONE process, the rig-loop container (``ahis_bringup/rig_loop.py``), with in-process
  delivery between them (``ahis_common.ros.InProcessBus``); every other node (safety
  monitor, recorder, sweep manager) in its own process. The safety monitor stays outside
  on purpose: it must not share fate with what it guards.
- ``separate``: every node in its own process (each node's console script, as ``ros2 run``).

In a lockstep graph every process starts under :data:`LOCKSTEP_PREFIX`, and every process outside
the loop under :data:`OBSERVER_SCHEDULING` too.
"""
from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path

from ahis_common.paths import executable_path, share_dir
from ahis_common.ros import LOOP_TRANSPORT_ENV, NODE_EXECUTOR_ENV
from ahis_common.topics import namespace_remaps


@dataclass(frozen=True)
class NodeSpec:
    name: str                 # node name (also the log file name)
    package: str
    executable: str
    config: str | None = None  # its params file in the package's share/config/, passed as --params-file
    parameters: dict[str, object] = field(default_factory=dict)
    component: str | None = None  # "module:Class" of the node, for a container (loop nodes)

    def config_path(self) -> Path | None:
        return share_dir(self.package) / "config" / self.config if self.config else None

    def parameter_values(self, overrides: dict[str, object] | None = None) -> dict[str, object]:
        """The node's ``-p`` parameters: its own, then ``overrides`` (over its params file's)."""
        return {**self.parameters, **(overrides or {})}

    def ros_args(self, overrides: dict[str, object] | None = None, namespace: str = "/",
                 params_files: tuple[Path, ...] = ()) -> list[str]:
        """``--ros-args`` of this node: its name (in ``namespace``), its installed params file,
        then ``params_files`` (a later file wins) and :meth:`parameter_values`."""
        args = ["--ros-args", "-r", f"__node:={self.name}", *namespace_remaps(namespace)]
        cfg = self.config_path()
        for path in ([cfg] if cfg is not None else []) + list(params_files):
            args += ["--params-file", str(path)]
        for key, value in self.parameter_values(overrides).items():
            if isinstance(value, bool):
                value = "true" if value else "false"
            args += ["-p", f"{key}:={value}"]
        return args

    def argv(self, overrides: dict[str, object] | None = None, namespace: str = "/",
             params_files: tuple[Path, ...] = ()) -> list[str]:
        """Command line of this node, as ``ros2 run`` with ``--ros-args`` would give it."""
        return [str(executable_path(self.package, self.executable)),
                *self.ros_args(overrides, namespace, params_files)]


@dataclass(frozen=True)
class ProcessSpec:
    """One process of a layout: its name (also the log file's), command line and the nodes in it."""

    name: str
    argv: tuple[str, ...]
    nodes: tuple[str, ...]


CONTAINER_NAME = "rig_loop"
"""The composed layout's loop process (ahis_bringup's ``rig_loop`` executable)."""
NODE_FLAG = "--node"
"""Starts one node's section on the container's command line: ``--node module:Class --ros-args ...``."""
LAYOUTS = ("composed", "separate")
DEFAULT_LAYOUT = "composed"
LOOP_NODES = ("plant", "rig_bridge", "lvdt_sensor", "pressure_sensor", "roll_actuator", "compensator")
"""Nodes in the 1 kHz tick; the composed layout puts them into one process."""
TICK_OWNERS = ("plant", "rig_bridge")
"""Nodes that own the tick (publish AdcFrame k): built last in the container."""
OBSERVER_SCHEDULING = ("chrt", "--batch", "0")
"""Command prefix of the processes outside the loop (safety monitor, recorder, sweep manager, live
view) when the plant runs in lockstep: Linux's SCHED_BATCH, for the process and every thread it
starts. A lockstep loop computes its ticks back to back, and each of its writes wakes the DDS
receive thread of every reader process; a normal-priority thread woken so pre-empts the loop on
its core, a batch one waits for the scheduler's next tick or an idle core. Their fair share of
the CPU is unchanged, so a reader is never starved. ``ahis bench lockstep --seconds 20``,
composed, 4 alternating rounds (2026-12-25, slowed machine): 1.45x real time median [1.33, 1.55]
at normal scheduling, 1.83x [1.52, 1.93] with these readers batch. The loop thread at SCHED_FIFO
10 instead gave as much (1.81x [1.71, 2.11]) but would leave the readers nothing whenever two
lockstep loops share the two cores, as the tests' two workers do. In real time the loop and the
monitor run SCHED_FIFO and no reader pre-empts them: nothing changes there (a monitor whose
``scheduling_priority`` is set replaces the batch policy with its own). Without ``chrt``
(util-linux) the observers run at normal scheduling."""
LOCKSTEP_PREFIX = ("env", f"{LOOP_TRANSPORT_ENV}=shm", f"{NODE_EXECUTOR_ENV}=single")
"""Command prefix of every process of a lockstep graph: the 1 kHz streams over shared memory, and
the loop's nodes on their own spin the SingleThreadedExecutor (``ahis_common.ros``:
``LOOP_TRANSPORT_ENV``, ``NODE_EXECUTOR_ENV``, whose docstrings give the measurements)."""
COMPENSATOR_WITHOUT_MONITOR = {"safety_timeout_s": 0.0}
"""The compensator's overrides in a graph that runs no safety monitor on purpose (a test or a
benchmark of the loop alone): it then arms without one (compensator.yaml, ``safety_timeout_s``)."""


EMULATED = (
    NodeSpec("plant", "ahis_plant_sim", "plant", "plant.yaml",
             component="ahis_plant_sim.nodes.plant:PlantNode"),
    NodeSpec("lvdt_sensor", "ahis_plant_sim", "lvdt_sensor", "sensors.yaml",
             component="ahis_plant_sim.nodes.lvdt_sensor:LvdtSensorNode"),
    NodeSpec("pressure_sensor", "ahis_plant_sim", "pressure_sensor", "sensors.yaml",
             component="ahis_plant_sim.nodes.pressure_sensor:PressureSensorNode"),
    NodeSpec("roll_actuator", "ahis_plant_sim", "roll_actuator", "roll_actuator.yaml",
             component="ahis_plant_sim.nodes.roll_actuator:RollActuatorNode"),
    NodeSpec("compensator", "ahis_lqg", "compensator", "compensator.yaml",
             component="ahis_lqg.nodes.compensator:CompensatorNode"),
    NodeSpec("safety_monitor", "ahis_safety", "safety_monitor", "safety.yaml"),
    NodeSpec("recorder", "ahis_sysid", "recorder", "recorder.yaml"),
    NodeSpec("sweep_manager", "ahis_sysid", "sweep_manager", "sweep_manager.yaml"),
)
"""The emulated rig: the plant node stands in for the hardware."""

REAL = (NodeSpec("rig_bridge", "ahis_rig_bridge", "rig_bridge", "rig_bridge.yaml",
                 component="ahis_rig_bridge.nodes.rig_bridge:RigBridge"),) + tuple(
    s for s in EMULATED if s.name != "plant")
"""The physical rig: the rig bridge (serial link to the microcontroller) replaces the plant node."""

GRAPHS: dict[str, tuple[NodeSpec, ...]] = {"emulated": EMULATED, "real": REAL}

LIVE_VIEW = NodeSpec("live_view", "ahis_live", "live_view", "live_view.yaml")
"""The live view (Foxglove WebSocket + browser scope): an observer added to either graph on request
(``ahis up --live``, ``ahis live``), not part of the loop."""


def graph(name: str) -> tuple[NodeSpec, ...]:
    try:
        return GRAPHS[name]
    except KeyError:
        raise KeyError(f"unknown graph {name!r}; known: {', '.join(GRAPHS)}") from None


@dataclass(frozen=True)
class LaunchArgument:
    """A launch argument of a graph's launch file that sets one node's parameter."""

    name: str
    default: str
    description: str
    node: str
    parameter: str


def launch_description(graph_name: str, arguments: tuple[LaunchArgument, ...] = ()):
    """The ``LaunchDescription`` of a graph (a full ROS 2 install's ``ros2 launch``): every node of
    :func:`graph` in its own process, with the parameters ``ahis up`` gives it, the argument
    ``namespace`` (the whole graph's; /clock follows it, as :func:`namespace_remaps`) and
    ``arguments``. ``launch``/``launch_ros`` are imported here, so the rest of this module works
    without them."""
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import Node

    namespace = LaunchConfiguration("namespace")
    actions = [DeclareLaunchArgument("namespace", default_value="",
                                     description="ROS namespace of the whole graph (empty: the root)")]
    actions += [DeclareLaunchArgument(a.name, default_value=a.default, description=a.description)
                for a in arguments]
    for spec in graph(graph_name):
        overrides = {a.parameter: LaunchConfiguration(a.name) for a in arguments if a.node == spec.name}
        actions.append(Node(package=spec.package, executable=spec.executable, name=spec.name, namespace=namespace,
                            remappings=[("/clock", [namespace, "/clock"])],
                            parameters=[*([str(spec.config_path())] if spec.config else []),
                                        spec.parameter_values(overrides)], output="screen", emulate_tty=True))
    return LaunchDescription(actions)


def qualified(node: str, namespace: str = "/") -> str:
    """A node's name as the graph lists it (ahis_bringup.graphcheck.node_names): ``ns/name``, or
    ``name`` in the root namespace."""
    return f"{namespace.strip('/')}/{node}".lstrip("/")


def check_params_file_sections(path: Path, specs: tuple[NodeSpec, ...], namespace: str = "/") -> None:
    """Every section of the params file ``path`` names a node of ``specs`` by its full name in
    ``namespace``, with or without the leading slash (``plant`` / ``/plant`` in the root,
    ``ns/plant`` / ``/ns/plant`` in ``ns``), or is ``/**``: rclpy applies a section to the node of
    that full name only, so any other section would be ignored. Raises ParameterFileError naming
    the line; the keys of each section are the node's to check when it starts."""
    from ahis_common.paramfile import ParameterFileError, read_yaml
    data, located = read_yaml(path)
    if not isinstance(data, dict):
        raise ParameterFileError(path, located.line, "a params file maps node names to {ros__parameters: ...}")
    names = {"/**", "**"}
    for s in specs:
        q = qualified(s.name, namespace)
        names |= {q, "/" + q}
    for section in data:
        if section not in names:
            raise ParameterFileError(path, located.children[section].line,
                                     f"section '{section}' names no node of the graph "
                                     f"(nodes: {', '.join(qualified(s.name, namespace) for s in specs)}; or /**)")


def layout_check(layout: str) -> str:
    if layout not in LAYOUTS:
        raise KeyError(f"unknown layout {layout!r}; known: {', '.join(LAYOUTS)}")
    return layout


def processes(specs: tuple[NodeSpec, ...], layout: str = DEFAULT_LAYOUT,
              overrides: dict[str, dict[str, object]] | None = None,
              own_process: tuple[str, ...] = (), namespace: str = "/",
              params_files: tuple[Path, ...] = ()) -> list[ProcessSpec]:
    """The processes that run ``specs`` in ``layout``, with per-node parameter ``overrides``.

    Composed: one :data:`CONTAINER_NAME` process for the loop nodes among ``specs`` (the
    tick owner built last), then one process per other node. Each node keeps its own
    ``--ros-args`` (name, params file, parameters) in both layouts. ``own_process``: loop
    nodes that run in a process of their own even when composed (the compensator on its own,
    as on a separate controller computer: it can then fail alone). ``namespace``: the graph's ROS
    namespace (``ahis_common.topics.graph_namespace``), given to every node; a process's node
    names are then ``ns/name``. ``params_files``: given to every node after its installed one
    (each node applies its own section and ``/**``; :func:`check_params_file_sections` first).
    With the plant in lockstep every process starts under :data:`LOCKSTEP_PREFIX`, and those of the
    non-loop nodes under :data:`OBSERVER_SCHEDULING` too.
    """
    overrides = overrides or {}
    layout_check(layout)
    from ahis_plant_sim.nodes.plant import lockstep_requested
    lockstep = any(s.name == "plant" and lockstep_requested(s.ros_args(overrides.get(s.name), namespace, params_files))
                   for s in specs)
    loop_prefix = LOCKSTEP_PREFIX if lockstep else ()
    observer_prefix = (*loop_prefix, *OBSERVER_SCHEDULING) if lockstep and shutil.which(OBSERVER_SCHEDULING[0]) \
        else loop_prefix
    loop = [s for s in specs if s.name in LOOP_NODES and s.component and s.name not in own_process] \
        if layout == "composed" else []
    out: list[ProcessSpec] = []
    if loop:
        loop.sort(key=lambda s: s.name in TICK_OWNERS)   # stable: the tick owner last
        argv = [*loop_prefix, str(executable_path("ahis_bringup", CONTAINER_NAME))]
        for s in loop:
            argv += [NODE_FLAG, s.component, *s.ros_args(overrides.get(s.name), namespace, params_files)]
        out.append(ProcessSpec(CONTAINER_NAME, tuple(argv), tuple(qualified(s.name, namespace) for s in loop)))
    for s in specs:
        if s not in loop:
            prefix = loop_prefix if s.name in LOOP_NODES else observer_prefix
            out.append(ProcessSpec(s.name, (*prefix, *s.argv(overrides.get(s.name), namespace, params_files)),
                                   (qualified(s.name, namespace),)))
    return out


def available(specs: tuple[NodeSpec, ...]) -> tuple[NodeSpec, ...]:
    """The specs whose executables are installed and importable (for partial graphs)."""
    out = []
    for spec in specs:
        try:
            executable_path(spec.package, spec.executable)
        except FileNotFoundError:
            continue
        module = _entry_module(spec)
        if module is None or _module_exists(module):
            out.append(spec)
    return tuple(out)


def _entry_module(spec: NodeSpec) -> str | None:
    """Module named by the console script's entry point."""
    from importlib.metadata import PackageNotFoundError, distribution
    try:
        dist = distribution(spec.package.replace("_", "-"))
    except PackageNotFoundError:
        return None
    for ep in dist.entry_points:
        if ep.group == "console_scripts" and ep.name == spec.executable:
            return ep.value.split(":")[0]
    return None


def _module_exists(module: str) -> bool:
    import importlib.util
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False
