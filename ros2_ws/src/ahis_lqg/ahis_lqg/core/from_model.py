"""An LQG compensator designed from a model file, with its predicted loop (``ahis design lqg``).

Typed request and result, no argparse: the ``ahis design lqg`` command and the demo both call
:func:`design_from_model`. Predictions (attenuation, margins) are made on the model file's
disturbance channel when it has one, else on the RIG.md §8 twin (research units) or, failing
that, with the disturbance entering like the command.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ahis_lqg.core import presets
from ahis_lqg.core.modelfile import channels_from, load_model
from ahis_lqg.core.models import input_disturbance_channels, twin_channels
from ahis_lqg.core.predict import Prediction, predict

ON_TWIN = "twin (RIG.md §8)"


@dataclass(frozen=True)
class DesignRequest:
    """What to design (RIG.md §7): a model file and the LQR and Kalman weights.

    Attributes
    ----------
    model : MODEL.yaml (``tf: {num, den}`` or ``ss: {A, B, C, D}``), continuous, s in rad/s
    preset : ``"moderate"`` or ``"aggressive"`` (the chapter-8 Q = diag(1, 1, q33, q44), R = 1;
        4-state models only), or ``""`` with ``q``
    q : diagonal of Q (without a preset)
    r : R (with ``q``; None = 1)
    q33 : the preset's q33: 1 reproduces the gains that ran on the rig, 1e3 is the printed Q
    qn, rn : process-noise intensity (through B) and measurement-noise intensity [output unit²];
        None = the ``noise`` default
    noise : ``"sensor"`` (from the 30 dB sensor SNR) or ``"printed"`` (Qn = 1, Rn = 1e5)
    discrete_lqr : discrete LQR on the zero-order-hold model instead of the continuous one
    ts : sample time [s]
    """

    model: str | Path
    preset: str = ""
    q: tuple[float, ...] = ()
    r: float | None = None
    q33: float = 1.0
    qn: float | None = None
    rn: float | None = None
    noise: str = "sensor"
    discrete_lqr: bool = False
    ts: float = 1e-3


@dataclass(frozen=True)
class DesignOutcome:
    """A designed compensator and its loop predicted at its sample time.

    Attributes
    ----------
    design : the compensator (write it with ``compfile.write``)
    prediction : the closed loop on ``predicted_on`` (module docstring)
    predicted_on : which plant ``prediction`` is on, in words
    twin_prediction : on the RIG.md §8 twin when the model is in research units (command unit →
        mrad), else None; the same as ``prediction`` when that is on the twin
    q_diag, r, qn, rn : the weights used
    """

    design: presets.LqgDesign
    prediction: Prediction
    predicted_on: str
    twin_prediction: Prediction | None
    q_diag: tuple[float, ...]
    r: float
    qn: float
    rn: float

    def summary(self) -> dict[str, Any]:
        """The design as plain data (``ahis design lqg --json``).

        Returns
        -------
        dict
            JSON-ready: K, L, M, Ad, Bd, C, ts [s], the estimator form, closed-loop poles as [re, im] (z-plane)
            and stability, the LQR poles as [re, im] with their plane (``lqr_poles_plane``: s, or z for a discrete LQR), gain margin [dB], phase margin
            [deg], peak attenuation [dB] and open-loop peak frequency [Hz], the plant predicted on, the
            residuals and the weights; on a plant other than the twin also the twin's stability and peak
            attenuation (when there is a twin prediction).
        """
        d, pred = self.design, self.prediction
        out: dict[str, Any] = {
            "K": d.K.ravel().tolist(), "L": d.L.ravel().tolist(), "M": d.M.ravel().tolist(),
            "Ad": d.Ad.tolist(), "Bd": d.Bd.ravel().tolist(), "C": d.C.ravel().tolist(), "ts": d.ts,
            "estimator_form": "current estimate: x̂[k|k] = x̂[k|k-1] + M (y_k - C x̂[k|k-1]); u_k = -K x̂[k|k]",
            "closed_loop_poles": [[float(p.real), float(p.imag)] for p in pred.closed_loop_poles],
            "closed_loop_stable": pred.closed_loop_stable,
            "lqr_poles": [[float(p.real), float(p.imag)] for p in np.atleast_1d(d.lqr_poles)],
            "lqr_poles_plane": "z" if d.provenance.get("lqr") == "discrete" else "s",
            "gain_margin_db": pred.gain_margin_db, "phase_margin_deg": pred.phase_margin_deg,
            "peak_attenuation_db": pred.peak_attenuation_db, "peak_open_hz": pred.peak_open_hz,
            "predicted_on": self.predicted_on,
            "lqr_residual": d.lqr_residual, "kalman_residual": d.kalman_residual,
            "Qn": self.qn, "Rn": self.rn, "Q_diag": list(self.q_diag), "R": self.r,
        }
        if self.twin_prediction is not None and self.predicted_on != ON_TWIN:
            out["twin_closed_loop_stable"] = self.twin_prediction.closed_loop_stable
            out["twin_peak_attenuation_db"] = self.twin_prediction.peak_attenuation_db
        return out


def design_from_model(req: DesignRequest) -> DesignOutcome:
    """Design the compensator ``req`` asks for and predict its loop.

    Raises
    ------
    ValueError
        for inconsistent weights (``r`` with a preset, a preset on a model that does not have 4
        states, R ≤ 0, ts ≤ 0); ``ParameterFileError`` (file:line) for a bad model file;
        ``DesignError`` when a Riccati equation has no stabilising solution.

    Parameters
    ----------
    req : DesignRequest
        The model file, LQR and Kalman weights, noise choice and sample time [s].

    Returns
    -------
    DesignOutcome
        The design, its predicted loop (and on the twin for research units) and the weights used.
    """
    model, meta = load_model(req.model)
    if not req.ts > 0:
        raise ValueError("--ts must be > 0")
    if req.noise not in ("sensor", "printed"):
        raise ValueError(f"--noise must be sensor or printed, not {req.noise!r}")
    if req.preset:
        if req.preset not in presets.Q44:
            raise ValueError(f"unknown preset {req.preset!r}; known: {', '.join(presets.Q44)}")
        if req.r is not None:
            raise ValueError("--r goes with --q, not with --preset")
        if model.nstates != 4:
            raise ValueError(f"preset weights are for a 4-state model; {req.model} has {model.nstates}")
        q_diag, r = (1.0, 1.0, req.q33, presets.Q44[req.preset]), 1.0
    else:
        q_diag, r = tuple(req.q), 1.0 if req.r is None else req.r
        if not r > 0:
            raise ValueError("--r must be > 0")
    dqn, drn = presets.sensor_noise() if req.noise == "sensor" else (presets.PRINTED_QN, presets.PRINTED_RN)
    qn = dqn if req.qn is None else req.qn
    rn = drn if req.rn is None else req.rn
    d = presets.design_lqg(model, list(q_diag), r, qn, rn, req.ts, preset=req.preset or "custom",
                           discrete_lqr=req.discrete_lqr, model_name=meta["path"],
                           input_unit=meta["input_unit"], output_unit=meta["output_unit"],
                           extra={"noise": req.noise if req.qn is None and req.rn is None else "given"})
    research = meta["input_unit"] == "command_unit" and meta["output_unit"] == "mrad"
    if meta["disturbance"] is not None:
        plant, against = channels_from(model, meta["disturbance"]), "model file (command + disturbance channels)"
    elif research:
        plant, against = twin_channels(), ON_TWIN
    else:
        plant, against = input_disturbance_channels(model), "design model, disturbance like the command"
    pred = predict(plant, d.compensator_ss(), d.ts)
    twin = (pred if against == ON_TWIN else predict(twin_channels(), d.compensator_ss(), d.ts)) if research else None
    return DesignOutcome(d, pred, against, twin, tuple(float(v) for v in q_diag), float(r), float(qn), float(rn))
