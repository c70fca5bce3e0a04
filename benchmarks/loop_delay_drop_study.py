#!/usr/bin/env python3
"""Why an idle armed rig reached 10.8 bar (issue 14): the LQG loop on the cores with the
separate layout's delay and drop pattern, no ROS (ahis_lqg.core.transport_faults).

Prints, per case, the peak differential pressure [bar] (warning 22.4, trip 25.2 bar), the
peak motor speed and the roll rms; "predict" = the compensator steps its estimator through
gaps (what the node does now), "no" = one estimator step per frame received (before).
Run: bash -c '. bin/env.sh && python benchmarks/loop_delay_drop_study.py --seconds 10'
"""
from __future__ import annotations

import argparse

from ahis_common import limits as L
from ahis_lqg.core.transport_faults import idle_armed_run

BAR = 1e5
CASES = [(0, 0.0, 20), (1, 0.0, 20), (5, 0.0, 20), (10, 0.0, 20), (25, 0.0, 20),
         (0, 0.05, 20), (0, 0.35, 20), (0, 0.35, 200), (1, 0.35, 20), (25, 0.35, 20)]
"""(delay ticks, dropped fraction, mean burst ticks): the issue measured 35 % missed, p99 latency 25 ms."""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    warn = L.limit_value("differential_pressure") * L.WARN_FRACTION / BAR
    print(f"LQG moderate armed, identified twin, no disturbance, {args.seconds:g} s; Δp warning {warn:.1f} bar")
    print(f"{'delay ms':>8} {'dropped':>8} {'burst':>6} {'gaps':>8} {'peak Δp bar':>12} {'peak motor rad/s':>17} "
          f"{'roll rms mrad':>14}")
    for d, p, b in CASES:
        for predict in ((False, True) if p > 0 else (True,)):
            r = idle_armed_run(args.seconds, d, p, b, predict_through=predict, seed=args.seed)
            print(f"{d:8d} {100 * p:7.0f}% {b:6d} {'predict' if predict else 'no':>8} "
                  f"{r.differential_pressure_peak_pa / BAR:12.2f} {r.motor_speed_peak_rad_s:17.1f} "
                  f"{r.roll_rms_rad * 1e3:14.3f}", flush=True)


if __name__ == "__main__":
    main()
