#!/usr/bin/env python3
"""Core stepping of each plant model at 1 kHz in one process (no ROS).

Prints emulated seconds per wall second (goal ≥ 200× real time), median and spread
over --repeats runs, for the tick (sensor sampling + step) and the step alone.
Run: bash -c '. bin/env.sh && python benchmarks/plant_core_stepping.py --seconds 10'
"""
from __future__ import annotations

import argparse
import math
import statistics
import time

from ahis_plant_sim.core.parameters import default_rig_parameters
from ahis_plant_sim.core.rig import PLANT_MODELS, RigEmulator
from ahis_plant_sim.core.sensors import load_sensor_config
from ahis_plant_sim.core.parameters import package_config_dir


def run(model: str, seconds: float, with_sensors: bool) -> float:
    emu = RigEmulator(model, default_rig_parameters(), load_sensor_config(package_config_dir() / "sensors.yaml"), seed=0)
    n = round(seconds * 1000)
    t0 = time.perf_counter()
    for k in range(n):
        if with_sensors:
            emu.sample()
        if k % 10 == 0:   # a command stream changing every 10 ticks
            emu.set_motor_speed_command(20.0 * math.sin(0.0063 * k))
            emu.set_roll_moment_command(100.0 * math.sin(0.0126 * k))
        emu.step()
    return seconds / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="emulated seconds per run")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"core stepping, {args.seconds:g} emulated s per run, {args.repeats} runs; goal >= 200x real time")
    for model in PLANT_MODELS:
        for with_sensors, label in ((True, "sample+step"), (False, "step only")):
            r = [run(model, args.seconds, with_sensors) for _ in range(args.repeats)]
            print(f"  {model:10s} {label:11s}: median {statistics.median(r):7.1f}x  "
                  f"(min {min(r):.1f}x, max {max(r):.1f}x)  goal 200x")


if __name__ == "__main__":
    main()
