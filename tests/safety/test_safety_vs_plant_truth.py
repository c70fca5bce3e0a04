"""The monitor, fed what the real rig gives it (commands and measured pressures), trips before the
emulated plant's true state (ahis_plant_sim RigEmulator, no ROS) reaches any RIG.md §6 limit.

The plant stops the motor ``LATENCY_TICKS`` after the trip (the trip→plant path;
the benchmark measures it, a few ms in real time), then the truth keeps evolving
(the drive filter coasts, the body rings) — the check runs over the whole record.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from ahis_common import limits as L
from ahis_common.topics import TICK_PERIOD_S
from ahis_safety.core.monitor import SafetyMonitor

plant_core = pytest.importorskip("ahis_plant_sim.core.rig")
from ahis_plant_sim.core.parameters import default_rig_parameters  # noqa: E402
from ahis_plant_sim.core.sensors import SensorConfig  # noqa: E402

TS = TICK_PERIOD_S
LATENCY_TICKS = 10          # 10 ms: the real-time goal of the trip→zero-command path
ROLL_RESONANCE_HZ = 14.411 / (2 * math.pi)   # RIG.md §2, identified roll mode


def run_closed(plant_model: str, command_of_tick, seconds: float, seed: int = 1):
    """Step the emulator with the monitor in the loop; returns (trip tick, peak fraction per limit, flags seen)."""
    cfg = SensorConfig()
    emu = plant_core.RigEmulator(plant_model, default_rig_parameters(), cfg, seed=seed)
    mon = SafetyMonitor()
    trip_k = None
    peaks = dict.fromkeys((lim.name for lim in L.LIMITS), 0.0)
    flags = 0
    for k in range(int(seconds / TS)):
        volts = emu.sample()
        dp = cfg.pressure(volts[2], "left") - cfg.pressure(volts[3], "right")
        now = k * TS
        mon.on_pressure(dp, now)
        mon.on_lvdt(0.0, 0.0, 0.0, now)
        u = command_of_tick(k, emu)
        mon.on_motor_command(u, k, now)
        if mon.tripped and trip_k is None:
            trip_k = k
        emu.set_motor_speed_command(u)
        if trip_k is not None and k >= trip_k + LATENCY_TICKS:
            emu.stop_reason = "safety trip"
        emu.step()
        t = emu.truth
        flags |= t.limit_flags
        q = L.monitored_quantities(t.actuator_displacement_m, t.actuator_speed_m_s, t.differential_pressure_pa)
        q["motor_speed"] = t.motor_speed_rad_s
        for name in peaks:
            peaks[name] = max(peaks[name], abs(q[name]) / L.limit_value(name))
    return trip_k, peaks, flags, mon


@pytest.mark.parametrize("plant_model", ["physical", "identified"])
def test_aggressive_command_growing_into_saturation_at_the_roll_resonance_trips_before_any_limit(plant_model):
    amp_end = 2.0 * L.MAX_MOTOR_SPEED_RAD_S     # twice what the plant accepts: deep saturation

    def command(k, _emu):
        t = k * TS
        return min(t / 8.0, 1.0) * amp_end * math.sin(2 * math.pi * ROLL_RESONANCE_HZ * t)

    trip_k, peaks, flags, mon = run_closed(plant_model, command, 12.0)
    assert trip_k is not None, "the monitor never tripped"
    assert flags == 0, f"plant truth hit a limit (flags {flags:#x}) after a trip at tick {trip_k}: {mon.trip.reason}"
    worst = max(peaks, key=peaks.get)
    assert peaks[worst] < 1.0, f"{worst} reached {peaks[worst]:.3f} of its limit; trip: {mon.trip.reason}"


@pytest.mark.parametrize("plant_model", ["physical", "identified"])
def test_steady_drift_in_one_direction_stops_short_of_the_displacement_limit(plant_model):
    u = 0.5 * L.MAX_MOTOR_SPEED_RAD_S
    trip_k, peaks, flags, mon = run_closed(plant_model, lambda k, _e: u, 2.0)
    assert trip_k is not None and flags == 0
    assert peaks["actuator_displacement"] < 1.0, mon.trip.reason


@pytest.mark.parametrize("freq_hz", [0.5, ROLL_RESONANCE_HZ, 6.0])
def test_command_speed_leads_the_true_speed_through_the_drive_filter(freq_hz):
    """Conservative by construction: |true speed| ≤ max |commanded speed| so far (τ = 91 ms lag)."""
    amp = 0.7 * L.MAX_MOTOR_SPEED_RAD_S
    cfg = SensorConfig(noise_enabled=False)
    emu = plant_core.RigEmulator("physical", default_rig_parameters(), cfg)
    max_cmd = 0.0
    for k in range(3000):
        u = amp * math.sin(2 * math.pi * freq_hz * k * TS)
        max_cmd = max(max_cmd, abs(u))
        emu.set_motor_speed_command(u)
        emu.step()
        # 1e-9 relative: float round-off of the ZOH matrices only
        assert abs(emu.truth.motor_speed_rad_s) <= max_cmd * (1 + 1e-9)
