"""Models, predictions and measured attenuation for the demo report (pure: numpy, no rclpy).

Units: research units (ahis_common.model_units): command_unit, kN·m → mrad.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import yaml

SCALES = (4.0, 16.0, 16.0, 1.0)
"""State scaling of the eq 8.2 realisation (RIG.md §7): B = [4 0 0 0]ᵀ, sub-diagonal 16, 16, 1."""


def eq_8_2_form(num, den) -> dict:
    """The realisation of num/den (4 poles, ≤ 3 zeros) in the scaled form of eq 8.2 (RIG.md §7).

    The chapter-8 weights Q = diag(1, 1, q33, q44) act on the states of this realisation
    (x₄ is the deepest integral of the command, x₁ = 4 z₁, x₂ = 64 z₂, x₃ = x₄·… = 1024 z₃,₄
    of the controllable canonical form z), so moderate/aggressive designs on an identified
    model mean the same thing as on eq 8.2 only in this form.
    """
    num = np.atleast_1d(np.asarray(num, float))
    den = np.atleast_1d(np.asarray(den, float))
    if den.size != 5:
        raise ValueError(f"eq 8.2 form needs 4 poles, got {den.size - 1}")
    num = np.concatenate([np.zeros(4 - num.size), num]) / den[0]
    den = den / den[0]
    a1, a2, a3, a4 = den[1:]
    t = np.array([4.0, 64.0, 1024.0, 1024.0])          # x = diag(t) z
    A = np.array([[-a1, -a2 * 4 / 64, -a3 * 4 / 1024, -a4 * 4 / 1024],
                  [16.0, 0, 0, 0], [0, 16.0, 0, 0], [0, 0, 1.0, 0]])
    # y = b3 z1 + b2 z2 + b1 z3 + b0 z4 (num = [b3, b2, b1, b0])
    C = np.array([[num[0] / t[0], num[1] / t[1], num[2] / t[2], num[3] / t[3]]])
    return {"A": A.tolist(), "B": [[4.0], [0.0], [0.0], [0.0]], "C": C.tolist(), "D": [[0.0]]}


def db(x) -> np.ndarray:
    return 20 * np.log10(np.abs(x))


def write_design_model(path, num, den, *, description: str, dist_num=None, dist_den=None) -> None:
    """MODEL.yaml for ``ahis design lqg`` in the eq 8.2 form (research units)."""
    doc = {"description": description, "input_unit": "command_unit", "output_unit": "mrad",
           "ss": eq_8_2_form(num, den),
           "notes": {"tf": {"num": [float(v) for v in num], "den": [float(v) for v in den]},
                     "realisation": "eq 8.2 scaling (RIG.md §7) so the preset weights apply as designed"}}
    if dist_num is not None:
        doc["disturbance"] = {"tf": {"num": [float(v) for v in dist_num], "den": [float(v) for v in dist_den]}}
    with open(path, "w") as fh:
        fh.write("# Identified command -> roll model, realised in the eq 8.2 form (ahis demo)\n")
        yaml.safe_dump(doc, fh, sort_keys=False, allow_unicode=True)


@dataclass
class Attenuation:
    setting: str
    measured_peak_db: float        # max |OL| − max |CL| over the grid points (measured)
    predicted_peak_db: float       # the same on the continuous prediction (identified models)
    predicted_peak_grid_db: float  # the prediction sampled on the grid points
    measured_at_res_db: float      # OL − CL at the grid point of the open-loop peak
    predicted_at_res_db: float
    f_res_hz: float
    research_db: float


def measured_attenuation(f_ol, ol, f_cl, cl):
    """(peak attenuation, attenuation at the open-loop peak's frequency, that frequency) from two FRF tables.

    Only the frequencies present in both tables are compared.
    """
    f_ol, f_cl = np.asarray(f_ol), np.asarray(f_cl)
    common = [f for f in f_ol if np.any(np.isclose(f_cl, f, rtol=2e-2))]
    if not common:
        raise ValueError("open- and closed-loop tables share no frequency")
    o = np.array([abs(ol[np.argmin(abs(f_ol - f))]) for f in common])
    c = np.array([abs(cl[np.argmin(abs(f_cl - f))]) for f in common])
    i = int(np.argmax(o))
    return float(db(o.max()) - db(c.max())), float(db(o[i]) - db(c[i])), float(common[i])
