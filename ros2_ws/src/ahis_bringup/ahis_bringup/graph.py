"""The rig graph's configurations: which nodes run, with which configuration files.

One definition used by ``ahis up``, the launch files (for full ROS installs)
and the tests, so all three start the same executables with the same files.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ahis_common.paths import executable_path, share_dir


@dataclass(frozen=True)
class NodeSpec:
    name: str                 # node name (also the log file name)
    package: str
    executable: str
    config: str | None = None  # file in the package's share/config/, passed as -p config_file:=
    parameters: dict[str, object] = field(default_factory=dict)

    def config_path(self) -> Path | None:
        return share_dir(self.package) / "config" / self.config if self.config else None

    def argv(self, overrides: dict[str, object] | None = None) -> list[str]:
        """Command line of this node, as ``ros2 run`` with ``--ros-args`` would give it."""
        params = dict(self.parameters)
        cfg = self.config_path()
        if cfg is not None:
            params.setdefault("config_file", str(cfg))
        params.update(overrides or {})
        argv = [str(executable_path(self.package, self.executable)), "--ros-args", "-r", f"__node:={self.name}"]
        for key, value in params.items():
            if isinstance(value, bool):
                value = "true" if value else "false"
            argv += ["-p", f"{key}:={value}"]
        return argv


EMULATED = (
    NodeSpec("plant", "ahis_plant_sim", "plant", "plant.yaml"),
    NodeSpec("lvdt_sensor", "ahis_plant_sim", "lvdt_sensor", "sensors.yaml"),
    NodeSpec("pressure_sensor", "ahis_plant_sim", "pressure_sensor", "sensors.yaml"),
    NodeSpec("roll_actuator", "ahis_plant_sim", "roll_actuator", "roll_actuator.yaml"),
    NodeSpec("compensator", "ahis_lqg", "compensator", "compensator.yaml"),
    NodeSpec("safety_monitor", "ahis_safety", "safety_monitor", "safety.yaml"),
    NodeSpec("recorder", "ahis_sysid", "recorder", "recorder.yaml"),
    NodeSpec("sweep_manager", "ahis_sysid", "sweep_manager", "sweep_manager.yaml"),
)
"""The emulated rig: the plant node stands in for the hardware."""

REAL = (NodeSpec("rig_bridge", "ahis_rig_bridge", "rig_bridge", "rig_bridge.yaml"),) + tuple(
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
