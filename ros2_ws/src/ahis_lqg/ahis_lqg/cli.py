"""``ahis design lqg``: design a compensator from a MODEL.yaml and write its parameter file.

    bin/ahis design lqg --model MODEL.yaml (--preset moderate|aggressive | --q 1,1,1e3,1e5 --r 1)
                        [--qn 1 --rn 1e5] [--ts 0.001] [--out comp.yaml] [--json]

The design and its predictions: ahis_lqg.core.from_model.
"""
from __future__ import annotations

import argparse
import json
import sys

import numpy as np


def _floats(text: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    if not vals or not all(np.isfinite(vals)):
        raise argparse.ArgumentTypeError(f"expected finite numbers, got {text!r}")
    return vals


def register(subparsers) -> None:
    p = subparsers.add_parser("design", help="design a compensator (design lqg --model MODEL.yaml ...)")
    sub = p.add_subparsers(dest="design_kind", metavar="KIND")
    q = sub.add_parser("lqg", help="LQR + discrete Kalman (current-estimate form) from a model file")
    q.add_argument("--model", required=True, help="MODEL.yaml (tf: {num, den} or ss: {A, B, C, D})")
    g = q.add_mutually_exclusive_group(required=True)
    g.add_argument("--preset", choices=("moderate", "aggressive"), help="RIG.md §7 chapter-8 weights")
    g.add_argument("--q", type=_floats, help="diagonal of Q, comma separated (e.g. 1,1,1e3,1e5)")
    q.add_argument("--r", type=float, default=None, help="R (with --q; default 1)")
    q.add_argument("--q33", type=float, default=1.0,
                   help="preset q33: 1 reproduces the gains that ran on the rig, 1e3 is the printed Q")
    q.add_argument("--qn", type=float, default=None, help="process-noise intensity (through B)")
    q.add_argument("--rn", type=float, default=None, help="measurement-noise intensity [output unit²]")
    q.add_argument("--noise", choices=("sensor", "printed"), default="sensor",
                   help="default Qn/Rn: from the 30 dB sensor SNR, or the printed Qn=1, Rn=1e5")
    q.add_argument("--discrete-lqr", action="store_true", help="discrete LQR on the ZOH model")
    q.add_argument("--ts", type=float, default=1e-3, help="sample time [s] (default 0.001)")
    q.add_argument("--out", default=None, help="write the compensator parameter file here")
    q.add_argument("--json", action="store_true", help="print the design as JSON")
    q.set_defaults(func=run_lqg)
    p.set_defaults(func=lambda args: (p.print_help(sys.stderr), 2)[1])


def run_lqg(args) -> int:
    from ahis_common.paramfile import ParameterFileError
    from ahis_lqg.core import compfile
    from ahis_lqg.core.design import DesignError
    from ahis_lqg.core.from_model import DesignRequest, design_from_model
    req = DesignRequest(model=args.model, preset=args.preset or "", q=tuple(args.q or ()), r=args.r, q33=args.q33,
                        qn=args.qn, rn=args.rn, noise=args.noise, discrete_lqr=args.discrete_lqr, ts=args.ts)
    try:
        outcome = design_from_model(req)
    except (ParameterFileError, DesignError, ValueError) as exc:
        print(f"ahis design lqg: {exc}", file=sys.stderr)
        return 2
    out = outcome.summary()
    if args.out:
        compfile.write(outcome.design, args.out)
        out["out"] = args.out
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print(f"K = {np.array2string(np.asarray(out['K']), precision=6)}")
        print(f"M = {np.array2string(np.asarray(out['M']), precision=6)}  (current-estimate Kalman gain)")
        print(f"Qn = {out['Qn']:.4g}, Rn = {out['Rn']:.4g}; LQR residual {out['lqr_residual']:.2e}, "
              f"Kalman residual {out['kalman_residual']:.2e}")
        print(f"on {out['predicted_on']}: closed loop {'stable' if out['closed_loop_stable'] else 'UNSTABLE'}, "
              f"gain margin {out['gain_margin_db']:.2f} dB, phase margin {out['phase_margin_deg']:.1f}°, "
              f"resonant-peak attenuation {out['peak_attenuation_db']:.2f} dB (peak at {out['peak_open_hz']:.2f} Hz)")
        if "twin_closed_loop_stable" in out:
            print(f"on the twin (RIG.md §8): closed loop {'stable' if out['twin_closed_loop_stable'] else 'UNSTABLE'}, "
                  f"attenuation {out['twin_peak_attenuation_db']:.2f} dB")
        if args.out:
            print(f"wrote {args.out}")
    return 0 if out["closed_loop_stable"] else 1
