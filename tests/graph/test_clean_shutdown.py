"""Clean shutdown (issue 16): SIGINT or SIGTERM to any node process of the graph stops it cleanly.

The whole emulated graph and the live view run in one layout; then every process gets the
signal, one at a time, while the rest keep running. Each must exit with 0 within ``EXIT_S``,
and its log must hold no traceback nor one of rclpy's shut-down-too-early messages
(``harness.SHUTDOWN_FAULTS``). The plant (or the rig-loop container holding it) gets the
compensator's excitation as its motor-speed command (checked in lockstep, where the plant
waits for every command): the last PlantTruth it publishes says motor-speed command 0,
stopped for shutdown. The recorder is recording when its signal
comes: the bag is finalised (metadata.yaml written, no repair needed) with what it got.

Variants: each layout with each signal; the tick owner signalled first (SIGINT) or last
(SIGTERM), so that every node meets its signal both with the streams flowing and without;
the plant's clock in real time (its tick thread) or lockstep (its tick in executor
callbacks), each once per layout. The rig bridge on its fake device is checked on its own:
the last command frame the device receives is zero motor speed with the STOP flag.
"""
from __future__ import annotations

import json
import signal

import pytest
import rclpy

from ahis_bringup.graph import LIVE_VIEW, graph
from ahis_bringup.procs import ManagedProcess, executable_path
from ahis_common.ros import call_service, publisher, subscription
from ahis_common.topics import service
from harness import call_until_answered, shutdown_faults, wait_until
from timeouts import DISCOVERY_S, NODE_READY_S, SERVICE_CALL_S

pytestmark = [pytest.mark.ros, pytest.mark.solo]
plant_node = pytest.importorskip("ahis_plant_sim.nodes.plant")

EXIT_S = 20.0
"""A signalled process has exited: its close() (bag finalisation, thread joins) and rclpy's
teardown take well under a second on a quiet machine; 20 s is for the loaded CI machine, and
still well below anything a user would read as a hang."""
EXCITATION_RAD_S = 5.0
"""The compensator's step excitation (passive mode: it alone reaches the plant); any clearly
non-zero value within the compensator's clamp would do."""

NODES = tuple(s.name for s in graph("emulated")) + (LIVE_VIEW.name,)
TICK_OWNER_FIRST = ("plant", "pressure_sensor", "roll_actuator", "recorder", "sweep_manager", "live_view",
                    "safety_monitor", "lvdt_sensor", "compensator")
TICK_OWNER_LAST = ("lvdt_sensor", "compensator", "pressure_sensor", "roll_actuator", "recorder",
                   "sweep_manager", "live_view", "safety_monitor", "plant")


def _spin(node, seconds: float = 0.02) -> None:
    rclpy.spin_once(node, timeout_sec=seconds)


def _excited(truth: list) -> bool:
    """The excitation reached the plant within the last 1000 PlantTruth samples. Not in every
    sample: in real time on a loaded machine the compensator misses readings and its watchdog
    publishes zero in between (in lockstep the plant waits for every command)."""
    return any(t.motor_speed_command_rad_s == EXCITATION_RAD_S for t in truth[-1000:])


def _start_graph(launcher, layout: str, clock: str, tmp_path) -> dict[str, ManagedProcess]:
    procs = launcher.graph(NODES, layout, overrides={"plant": {"clock_mode": clock},
                                                     "recorder": {"bag_root": str(tmp_path / "bags")}})
    procs[LIVE_VIEW.name] = launcher.start(LIVE_VIEW.name, LIVE_VIEW.argv(
        {"port": 0, "url_file": str(tmp_path / "live_view.json")}))
    launcher.wait_ready(list(NODES), timeout_s=NODE_READY_S)
    return procs


@pytest.mark.parametrize("layout, sig, order, clock", [
    ("separate", signal.SIGINT, TICK_OWNER_FIRST, "realtime"),
    ("separate", signal.SIGTERM, TICK_OWNER_LAST, "lockstep"),
    ("composed", signal.SIGINT, TICK_OWNER_FIRST, "lockstep"),
    ("composed", signal.SIGTERM, TICK_OWNER_LAST, "realtime"),
], ids=["separate-SIGINT-realtime", "separate-SIGTERM-lockstep", "composed-SIGINT-lockstep",
        "composed-SIGTERM-realtime"])
def test_every_node_process_exits_cleanly_on_a_signal(launcher, ros_node, tmp_path, layout, sig, order, clock):
    procs = _start_graph(launcher, layout, clock, tmp_path)
    truth: list = []
    sub = subscription(ros_node, "truth", truth.append, drain=5000)   # all that is queued, per wake-up
    try:
        spin = lambda: _spin(ros_node)  # noqa: E731
        wait_until(lambda: len(truth) > 100, DISCOVERY_S, spin, "PlantTruth from the plant")
        srv = service("set_excitation")[1]
        r = call_until_answered(ros_node, "set_excitation", srv.Request(profile="step", amplitude=EXCITATION_RAD_S))
        assert r.success, r.message
        if clock == "lockstep":
            wait_until(lambda: _excited(truth), DISCOVERY_S, spin, "the excitation in the plant's motor-speed command")
        rec = call_service(ros_node, "record_start", service("record_start")[1].Request(name="shutdown"),
                           timeout_s=SERVICE_CALL_S)
        assert rec.success, rec.message
        _spin(ros_node, 0.5)

        results: dict[str, tuple[int | None, list[str]]] = {}
        excited_until_signal = None
        for name in order:
            proc = procs[name]
            if proc.name in results:
                continue              # composed: the container went with its first node
            if proc is procs["plant"]:
                excited_until_signal = _excited(truth)
            proc.send(sig)
            wait_until(lambda: not proc.alive(), EXIT_S, spin, f"{proc.name} to exit after {sig.name}")
            if proc is procs["plant"]:
                wait_until(lambda: truth[-1].stop_reason == plant_node.SHUTDOWN_STOP_REASON, EXIT_S, spin,
                           "the plant's last PlantTruth")
            results[proc.name] = (proc.popen.returncode, shutdown_faults(proc.output()))
    finally:
        ros_node.destroy_subscription(sub)

    print(f"\n{sig.name} ({layout}, {clock}): " + ", ".join(f"{n} {code}" for n, (code, _f) in results.items()))
    bad = {n: r for n, r in results.items() if r[0] != 0 or r[1]}
    assert not bad, f"{sig.name} ({layout}): " + "; ".join(
        f"{n} exited with {code}, log: {faults[:3]}" for n, (code, faults) in bad.items())
    if order is TICK_OWNER_FIRST and clock == "lockstep":
        assert excited_until_signal, "the plant's motor-speed command was not the excitation before its signal"
    last = truth[-1]
    assert last.motor_speed_command_rad_s == 0.0 and last.safety_stop, \
        f"the plant's last PlantTruth: command {last.motor_speed_command_rad_s}, stop reason {last.stop_reason!r}"
    from ahis_sysid.bag import bag_info
    info = bag_info(rec.bag_path)
    assert info.complete and info.message_count > 0


def test_the_rig_bridge_writes_zero_motor_speed_and_stop_to_its_device_on_sigint(launcher, ros_node, tmp_path):
    from ahis_msgs.msg import MotorSpeedCommand
    from ahis_rig_bridge.core import framing as fr
    link, stats = tmp_path / "rig_tty", tmp_path / "device.json"
    launcher.start("fake_device", [str(executable_path("ahis_rig_bridge", "fake_device")),
                                   "--link", str(link), "--stats", str(stats)], nodes=())
    wait_until(link.exists, DISCOVERY_S, what="the fake device's pty link")
    bridge = launcher.node(next(s for s in graph("real") if s.name == "rig_bridge"), device=str(link))
    launcher.wait_ready(["rig_bridge"])

    def device() -> dict:
        try:
            return json.loads(stats.read_text())
        except (OSError, ValueError):
            return {}

    pub = publisher(ros_node, "motor_command")
    cmd = MotorSpeedCommand(motor_speed_rad_s=30.0)
    timer = ros_node.create_timer(0.01, lambda: pub.publish(cmd))   # within the bridge's command watchdog
    try:
        spin = lambda: _spin(ros_node, 0.01)  # noqa: E731
        wait_until(lambda: abs(device().get("motor_speed_rad_s", 0.0) - 30.0) < 0.5, DISCOVERY_S, spin,
                   "the device applying the commanded motor speed")
        bridge.send(signal.SIGINT)
        wait_until(lambda: not bridge.alive(), EXIT_S, spin, "rig_bridge to exit after SIGINT")
        wait_until(lambda: device().get("commands_applied", 0) > 0 and
                   device().get("last_command_flags", 0) & fr.CMD_FLAG_STOP, EXIT_S, spin,
                   "the device's statistics (written every 0.1 s) after the bridge's last command")
    finally:
        ros_node.destroy_timer(timer)
        ros_node.destroy_publisher(pub)
    assert bridge.popen.returncode == 0 and not shutdown_faults(bridge.output()), bridge.output()[-3000:]
    last = device()
    assert last["last_command_flags"] & fr.CMD_FLAG_STOP and not last["last_command_flags"] & fr.CMD_FLAG_MOTOR_ENABLE
    assert last["motor_speed_rad_s"] == 0.0
