"""rig_bridge.yaml: the bridge's configuration, validated with ahis_common.paramfile."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ahis_common.paramfile import Field, load_parameters

from ahis_rig_bridge.core.link import BAUD_RATES
from ahis_rig_bridge.core.scaling import SCALING_SCHEMA, RigScaling, scaling_from_config

SECTION = "rig_bridge"

SCHEMA = {
    "device": Field("str", doc="tty of the rig microcontroller, e.g. /dev/ttyACM0"),
    "baud": Field("int", choices=tuple(BAUD_RATES), doc="UART baud rate (ignored by USB CDC)"),
    "link_timeout_s": Field("float", check="positive", doc="no valid frame for this long = link lost"),
    "reconnect_period_s": Field("float", check="positive", doc="retry period for reopening the tty"),
    "command_timeout_s": Field("float", check="positive", doc="command watchdog: zero speed after this"),
    "status_period_s": Field("float", check="positive", doc="diagnostics publication period"),
    "stamp_resync_s": Field("float", check="positive",
                            doc="re-anchor device time to host time when they drift apart more than this"),
    **SCALING_SCHEMA,
}


@dataclass(frozen=True)
class BridgeConfig:
    device: str
    baud: int
    link_timeout_s: float
    reconnect_period_s: float
    command_timeout_s: float
    status_period_s: float
    stamp_resync_s: float
    scaling: RigScaling
    path: str


def load_bridge_config(path: str | Path) -> BridgeConfig:
    """Read and validate rig_bridge.yaml; ParameterFileError names file:line:key."""
    return bridge_config(load_parameters(path, SCHEMA, section=SECTION), path)


def bridge_config(cfg: dict, path: str | Path) -> BridgeConfig:
    """The BridgeConfig of values validated against SCHEMA (``path``: where they came from)."""
    return BridgeConfig(device=cfg["device"], baud=cfg["baud"], link_timeout_s=cfg["link_timeout_s"],
                        reconnect_period_s=cfg["reconnect_period_s"], command_timeout_s=cfg["command_timeout_s"],
                        status_period_s=cfg["status_period_s"], stamp_resync_s=cfg["stamp_resync_s"],
                        scaling=scaling_from_config(cfg), path=str(path))
