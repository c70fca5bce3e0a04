"""The whole rig graph, unchanged, against the rig bridge and the fake device — and the same sweep
identifies the same model as on the emulated graph (issue 9, "Done when").

Both graphs come from ahis_bringup.graph (``real`` = ``emulated`` with rig_bridge in place of the
plant). Skipped, naming the missing executables, until every node of both graphs is installed
(sensor nodes and roll actuator: branch plant).
"""
from __future__ import annotations


import numpy as np
import pytest

from ahis_bringup.graph import available, graph
from ahis_bringup.procs import executable_path
from ahis_plant_sim.core.lti import num_den
from ahis_plant_sim.core.twin import MOMENT_TO_ROLL
from harness import wait_until

pytestmark = [pytest.mark.ros, pytest.mark.solo]

TIMEOUT_S = 120.0
FREQUENCIES_HZ = [1.0, 2.2, 4.0]      # below, at and above the identified roll resonance (RIG.md §8, ~2.1 Hz)
AMPLITUDE_NM = 400.0                   # well inside the rig limits; 400 N·m = 408 DAC counts of the servo command
# Each step settles until the roll mode's free transient (left by the previous step) has decayed to
# e^-5 < 1 %: the w->y poles s^2 + 1.547 s + 176.7 (RIG.md §8) decay as e^(-0.77 t), 6.5 s. The sweep's
# 2 s default leaves ~20 % of the 2.2 Hz resonance ringing in the 4 Hz record, whose response is 5x
# smaller, so two runs whose steps start at different phases disagree far beyond the noise.
_ROLL_DECAY_PER_S = num_den(MOMENT_TO_ROLL)[1][1] / 2.0
SETTLE_TIME_S = 5.0 / _ROLL_DECAY_PER_S
SEED = 5


def _missing() -> list[str]:
    specs = graph("real") + graph("emulated")
    ok = available(specs)
    return sorted({s.name for s in specs if s not in ok})


BRIDGE_LOCKSTEP = {"stamp_source": "device", "link_timeout_s": 5.0, "command_timeout_s": 5.0, "pair_commands": True}
"""The bridge against a lockstep device: it stamps device time (k·Ts) and gets link/command timeouts long
enough for a slow graph; pair_commands: the device applies sample k's motor and roll-moment commands
together, as the lockstep plant does (lockstep_wait_for), else the roll moment lands a variable tick later."""


def fake_device_sweep(launcher, ros_node, tmp_path, shared_runs: dict) -> str:
    """The sweep's bag through the bridge and the lockstep fake device (seed SEED), run once per session:
    this test and the firmware's compare against it, and the run is deterministic (same seed, emulated time)."""
    if "fake_device_sweep" not in shared_runs:
        link = tmp_path / "rig_tty"
        # in emulated time (lockstep), so the comparisons survive a loaded machine: the fake device
        # waits for the command answering frame k like the plant's lockstep mode does
        proc = launcher.start("fake_device", [str(executable_path("ahis_rig_bridge", "fake_device")), "--link", str(link),
                                              "--model", "identified", "--seed", str(SEED), "--lockstep", "0.5",
                                              "--watchdog", "5"], nodes=())
        wait_until(link.exists, TIMEOUT_S, what="fake device's pty link")
        shared_runs["fake_device_sweep"] = _run_sweep(launcher, ros_node, "real", tmp_path / "bags_fake",
                                                      {"rig_bridge": dict(BRIDGE_LOCKSTEP, device=str(link))})
        proc.stop(grace_s=5.0)
        launcher.procs.remove(proc)
    return shared_runs["fake_device_sweep"]


def _run_sweep(launcher, ros_node, graph_name: str, bag_root, extra: dict[str, dict]) -> str:
    """Start a graph (the default, composed layout), run the disturbance sweep passive (the Sweep
    action), return the bag path; stop the graph."""
    from ahis_common.topics import action
    from ahis_sysid.experiment_client import run_experiment
    names = [s.name for s in graph(graph_name)]
    by_node = launcher.graph(names, "composed", graph_name, {**extra, "recorder": {"bag_root": str(bag_root)}})
    procs = list({id(p): p for p in by_node.values()}.values())
    launcher.wait_ready(names)
    goal = action("sweep")[1].Goal(kind="stepped_sine", channel="disturbance", frequencies_hz=FREQUENCIES_HZ,
                                   amplitude=AMPLITUDE_NM, settle_time_s=SETTLE_TIME_S, settle_cycles=3, record_periods=4,
                                   controller_mode="passive", run_name=f"bridge_{graph_name}")
    result = run_experiment(ros_node, "sweep", goal, server_timeout_s=TIMEOUT_S, stall_timeout_s=TIMEOUT_S,
                            ready_timeout_s=TIMEOUT_S)
    assert result.state == "done", f"{graph_name}: {result.state}: {result.message}"
    for p in procs:
        assert p.alive(), f"{graph_name}: {p.name} exited during the sweep"
    for p in procs:
        p.stop(grace_s=5.0)
    launcher.procs[:] = [p for p in launcher.procs if p not in procs]
    return result.bag_path


def test_sweep_through_the_bridge_identifies_the_same_model_as_the_emulated_plant(launcher, ros_node, tmp_path,
                                                                                  shared_runs):
    missing = _missing()
    if missing:
        pytest.skip(f"graph nodes not installed yet: {', '.join(missing)}")
    from ahis_sysid.core.identify import identify_bag

    real_bag = fake_device_sweep(launcher, ros_node, tmp_path, shared_runs)
    emu_bag = _run_sweep(launcher, ros_node, "emulated", tmp_path / "bags_emulated",
                         {"plant": {"seed": SEED, "clock_mode": "lockstep"}})

    channels = ("/rig/disturbance_command.roll_moment_nm", "/sensors/lvdt.roll_angle_rad")
    real = identify_bag(real_bag, *channels).table
    emu = identify_bag(emu_bag, *channels).table
    assert list(real.freq_hz) == pytest.approx(list(emu.freq_hz))
    # Tolerances: both graphs run in emulated time with each sample's commands applied together, so
    # what differs is the 30 dB sensor noise's realisation over 4 recorded periods and the 1 N·m DAC
    # step on a 400 N·m excitation (0.25 %): measured <= 0.05 % and 0.1 deg apart, under a CPU hog.
    # 3 % and 1 deg leave a wide margin and still catch a command applied one tick late (1.4 deg at 4 Hz).
    ratio = np.abs(real.response) / np.abs(emu.response)
    dphase = np.degrees(np.angle(real.response / emu.response))
    for f, r, e, q, d in zip(real.freq_hz, np.abs(real.response), np.abs(emu.response), ratio, dphase):
        print(f"w->roll at {f:.2f} Hz: |H| bridge {r:.5g}, emulated {e:.5g}, ratio {q:.4f}, phase diff {d:+.2f} deg")
    assert np.all(np.abs(ratio - 1.0) < 0.03), f"magnitude ratio real/emulated {ratio}"
    assert np.all(np.abs(dphase) < 1.0), f"phase difference real - emulated {dphase} deg"
