"""The LQG loop on the cores with a transport's delay and dropped samples (no ROS).

What the separate layout did to the loop (issue 14): frames reached the compensator late
(measurement → command latency) or never (skipped real-time ticks, samples it never took).
:func:`idle_armed_run` closes the loop around the emulated plant (ahis_plant_sim.core.rig)
with the compensator core, at 1 kHz, no disturbance, with:

- ``delay_ticks`` between frame k and the tick its command is applied from (latest value
  held meanwhile, as the plant does);
- dropped frames in bursts (a two-state chain: ``drop_fraction`` of the ticks dropped,
  mean burst ``burst_ticks``): the plant steps, the compensator never sees the frame. With
  ``predict_through`` the compensator steps its estimator through the gap
  (:meth:`Compensator.predict_through`, what the node does); without it, the estimator
  steps once per frame it gets.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ahis_common.topics import TICK_PERIOD_S
from ahis_lqg.core import compensator as core


@dataclass(frozen=True)
class FaultRun:
    """Peaks of an idle armed run (SI)."""

    differential_pressure_peak_pa: float
    motor_speed_peak_rad_s: float
    roll_rms_rad: float
    dropped_ticks: int


def idle_armed_run(seconds: float, delay_ticks: int = 0, drop_fraction: float = 0.0, burst_ticks: float = 20.0,
                   predict_through: bool = True, preset: str = "moderate", seed: int = 0,
                   answer_every: int = 1) -> FaultRun:
    """LQG ``preset`` armed on the identified twin, no disturbance, for ``seconds`` emulated seconds.

    ``answer_every`` n > 1: a backlog — the compensator answers every n-th frame it gets and
    takes the others into its estimator only (:meth:`Compensator.observe`, what the node does
    with the older readings of a batch).

    Parameters
    ----------
    seconds : float
        Emulated duration [s] (round(seconds / TICK_PERIOD_S) ticks).
    delay_ticks : int
        Ticks between a frame and the tick its command is applied from.
    drop_fraction : float
        Long-run fraction of dropped frames, in [0, 1).
    burst_ticks : float
        Mean length of a drop burst [ticks] (at least 1 used).
    predict_through : bool
        Step the estimator through gaps (:meth:`Compensator.predict_through`).
    preset : str
        LQG preset or compensator file (:func:`ahis_lqg.core.compensator.lqg_law_for`).
    seed : int
        Emulator seed; the drop chain uses ``seed + 1``.
    answer_every : int
        n: answer the frames whose tick index is a multiple of n and only observe the others; 1: all.

    Returns
    -------
    FaultRun
        Peak |differential pressure| [Pa], peak |motor speed| [rad/s], roll RMS [rad] (plant truth) and
        the number of dropped ticks.

    Raises
    ------
    ValueError
        When ``drop_fraction`` is outside [0, 1), ``delay_ticks`` is negative or ``answer_every`` < 1.
    """
    from ahis_plant_sim.core.parameters import load_rig_parameters, package_config_dir
    from ahis_plant_sim.core.rig import RigEmulator
    from ahis_plant_sim.core.sensors import load_sensor_config
    if not 0.0 <= drop_fraction < 1.0:
        raise ValueError(f"drop_fraction must be in [0, 1), got {drop_fraction}")
    if delay_ticks < 0:
        raise ValueError(f"delay_ticks must be >= 0, got {delay_ticks}")
    if answer_every < 1:
        raise ValueError(f"answer_every must be >= 1 (1: answer every frame), got {answer_every}")
    cfg_dir = package_config_dir()
    sensors = load_sensor_config(cfg_dir / "sensors.yaml")
    emu = RigEmulator("identified", load_rig_parameters(cfg_dir / "rig_parameters.yaml"), sensors, seed=seed)
    law, info = core.lqg_law_for(preset, TICK_PERIOD_S)
    comp = core.build({"preset": preset}, TICK_PERIOD_S, law, info)   # build() fills in the defaults
    comp.set_mode("lqg")
    comp.arm(True)
    rng = np.random.default_rng(seed + 1)
    p_end = 1.0 / max(burst_ticks, 1.0)
    p_start = drop_fraction * p_end / (1.0 - drop_fraction)
    dropping = False
    pending: list[tuple[int, float]] = []
    last_seen = -1
    dropped = 0
    dp_peak = speed_peak = roll_sq = 0.0
    n = round(seconds / TICK_PERIOD_S)
    for k in range(n):
        volts = emu.sample()
        dropping = (rng.random() >= p_end) if dropping else (rng.random() < p_start)
        if dropping:
            dropped += 1
        else:
            if predict_through and last_seen >= 0:
                comp.predict_through(k - last_seen - 1)
            last_seen = k
            left, right = sensors.lvdt_displacement(volts[0]), sensors.lvdt_displacement(volts[1])
            roll, _bounce = sensors.roll_and_bounce(left, right)
            roll = roll if math.isfinite(roll) else math.nan
            if k % answer_every:
                comp.observe_si(roll)
            else:
                pending.append((k + delay_ticks, comp.tick_si(roll).motor_speed_rad_s))
        while pending and pending[0][0] <= k:
            emu.set_motor_speed_command(pending.pop(0)[1])
        emu.step()
        tr = emu.truth
        dp_peak = max(dp_peak, abs(tr.differential_pressure_pa))
        speed_peak = max(speed_peak, abs(tr.motor_speed_rad_s))
        roll_sq += tr.roll_angle_rad ** 2
    return FaultRun(dp_peak, speed_peak, math.sqrt(roll_sq / n), dropped)
