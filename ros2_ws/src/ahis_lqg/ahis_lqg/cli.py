"""``ahis design lqg``: design a compensator from a MODEL.yaml and write its parameter file.

    bin/ahis design lqg --model MODEL.yaml (--preset moderate|aggressive | --q 1,1,1e3,1e5 --r 1)
                        [--qn 1 --rn 1e5] [--ts 0.001] [--out comp.yaml] [--json]

Predictions (attenuation, margins) are made on the model file's disturbance channel
when it has one, else on the RIG.md §8 twin (research units) or, failing that, with
the disturbance entering like the command.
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


def design_from_args(args) -> tuple[object, dict]:
    from ahis_lqg.core import presets
    from ahis_lqg.core.modelfile import channels_from, load_model
    from ahis_lqg.core.models import input_disturbance_channels, twin_channels
    from ahis_lqg.core.predict import predict

    model, meta = load_model(args.model)
    if args.ts is None or not args.ts > 0:
        raise ValueError("--ts must be > 0")
    if args.preset:
        if args.r is not None:
            raise ValueError("--r goes with --q, not with --preset")
        if model.n_states != 4:
            raise ValueError(f"preset weights are for a 4-state model; {args.model} has {model.n_states}")
        q_diag, r = [1.0, 1.0, args.q33, presets.Q44[args.preset]], 1.0
    else:
        q_diag, r = args.q, 1.0 if args.r is None else args.r
        if not r > 0:
            raise ValueError("--r must be > 0")
    dqn, drn = presets.sensor_noise() if args.noise == "sensor" else (presets.PRINTED_QN, presets.PRINTED_RN)
    qn = dqn if args.qn is None else args.qn
    rn = drn if args.rn is None else args.rn
    d = presets.design_lqg(model, q_diag, r, qn, rn, args.ts, preset=args.preset or "custom",
                           discrete_lqr=args.discrete_lqr, model_name=meta["path"],
                           input_unit=meta["input_unit"], output_unit=meta["output_unit"],
                           extra={"noise": args.noise if args.qn is None and args.rn is None else "given"})
    research = meta["input_unit"] == "command_unit" and meta["output_unit"] == "mrad"
    if meta["disturbance"] is not None:
        plant, against = channels_from(model, meta["disturbance"]), "model file (command + disturbance channels)"
    elif research:
        plant, against = twin_channels(), "twin (RIG.md §8)"
    else:
        plant, against = input_disturbance_channels(model), "design model, disturbance like the command"
    pred = predict(plant, d.compensator_ss(), d.ts)
    twin_pred = predict(twin_channels(), d.compensator_ss(), d.ts) if research else None
    out = {
        "K": d.K.ravel().tolist(), "L": d.L.ravel().tolist(), "M": d.M.ravel().tolist(),
        "Ad": d.Ad.tolist(), "Bd": d.Bd.ravel().tolist(), "C": d.C.ravel().tolist(), "ts": d.ts,
        "estimator_form": "current estimate: x̂[k|k] = x̂[k|k-1] + M (y_k - C x̂[k|k-1]); u_k = -K x̂[k|k]",
        "closed_loop_poles": [[float(p.real), float(p.imag)] for p in pred.closed_loop_poles],
        "closed_loop_stable": pred.closed_loop_stable,
        "lqr_poles_continuous": [[float(p.real), float(p.imag)] for p in np.atleast_1d(d.continuous_poles)],
        "gain_margin_db": pred.gain_margin_db, "phase_margin_deg": pred.phase_margin_deg,
        "peak_attenuation_db": pred.peak_attenuation_db, "peak_open_hz": pred.peak_open_hz,
        "predicted_on": against,
        "lqr_residual": d.lqr_residual, "kalman_residual": d.kalman_residual,
        "Qn": qn, "Rn": rn, "Q_diag": list(map(float, q_diag)), "R": r,
    }
    if twin_pred is not None and against != "twin (RIG.md §8)":
        out["twin_closed_loop_stable"] = twin_pred.closed_loop_stable
        out["twin_peak_attenuation_db"] = twin_pred.peak_attenuation_db
    return d, out


def run_lqg(args) -> int:
    from ahis_common.paramfile import ParameterFileError
    from ahis_lqg.core import compfile
    from ahis_lqg.core.design import DesignError
    try:
        d, out = design_from_args(args)
    except (ParameterFileError, DesignError, ValueError) as exc:
        print(f"ahis design lqg: {exc}", file=sys.stderr)
        return 2
    if args.out:
        compfile.write(d, args.out)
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
