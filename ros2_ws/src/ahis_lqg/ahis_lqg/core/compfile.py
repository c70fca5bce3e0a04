"""Compensator parameter file: written by ``ahis design lqg``, read by the compensator node.

YAML, one top-level section ``compensator``::

    compensator:
      preset: moderate            # or custom
      ts: 0.001                   # [s]
      input_unit: command_unit    # model units (ahis_common.model_units)
      output_unit: mrad
      max_motor_speed_rad_s: 296.7  # command clamp; at most limits.MAX_CONTROLLER_MOTOR_SPEED_RAD_S
      Ad: [[...]]  Bd: [[...]]  C: [[...]]   # discrete design model (ZOH)
      K: [[...]]                  # LQR gain row, u = −K x̂
      M: [[...]]                  # current-estimate Kalman gain (column)
      L: [[...]]                  # predictor gain (L − Ad M is the Nn correction)
      provenance: {...}           # model, weights, noise, time (free form)

Validated on load: finite numbers (file:line), consistent shapes, the limit within
ahis_common.limits, and a stable closed loop of the compensator with its own model.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ahis_common.limits import MAX_CONTROLLER_MOTOR_SPEED_RAD_S
from ahis_common.model_units import UNIT_TO_SI
from ahis_common.paramfile import Field, ParameterFileError, load_parameters
from ahis_lqg.core.design import as_state_space
from ahis_lqg.core.predict import closed_loop_matrices, compensator_ss
from ahis_lqg.core.presets import LqgDesign

SCHEMA = {
    "preset": Field("str", default="custom", required=False),
    "ts": Field("float", check="positive"),
    "input_unit": Field("str", required=False, default="command_unit", choices=tuple(UNIT_TO_SI)),
    "output_unit": Field("str", required=False, default="mrad", choices=tuple(UNIT_TO_SI)),
    "max_motor_speed_rad_s": Field("float", required=False, default=MAX_CONTROLLER_MOTOR_SPEED_RAD_S,
                                   check=lambda v: None if 0 < v <= MAX_CONTROLLER_MOTOR_SPEED_RAD_S + 1e-9 else
                                   f"must be in (0, {MAX_CONTROLLER_MOTOR_SPEED_RAD_S:.6g}] rad/s "
                                   "(ahis_common.limits.MAX_CONTROLLER_MOTOR_SPEED_RAD_S)"),
    "Ad": Field("matrix"), "Bd": Field("matrix"), "C": Field("matrix"),
    "K": Field("matrix"), "M": Field("matrix"), "L": Field("matrix"),
    "provenance": Field("any", required=False, default={}),
}


def _matrix(a: np.ndarray) -> list[list[float]]:
    return [[float(v) for v in row] for row in np.atleast_2d(a)]


def write(design: LqgDesign, path: str | Path) -> Path:
    """Write a designed compensator as a parameter file.

    Parameters
    ----------
    design : LqgDesign
        The designed compensator: Ad, Bd, C, K, M, L, ts [s], preset, units and provenance.
    path : str or Path
        The file to write (overwritten); the clamp written is MAX_CONTROLLER_MOTOR_SPEED_RAD_S [rad/s].

    Returns
    -------
    Path
        The path written.
    """
    path = Path(path)
    data = {"compensator": {
        "preset": design.preset, "ts": float(design.ts),
        "input_unit": design.input_unit, "output_unit": design.output_unit,
        "max_motor_speed_rad_s": float(MAX_CONTROLLER_MOTOR_SPEED_RAD_S),
        "Ad": _matrix(design.Ad), "Bd": _matrix(design.Bd), "C": _matrix(design.C),
        "K": _matrix(design.K), "M": _matrix(design.M), "L": _matrix(design.L),
        "provenance": design.provenance,
    }}
    path.write_text("# Compensator parameter file (ahis design lqg); see ahis_lqg/core/compfile.py\n"
                    + yaml.safe_dump(data, sort_keys=False, width=120))
    return path


def load(path: str | Path) -> dict[str, Any]:
    """Read and validate a parameter file; arrays as numpy. Raises ParameterFileError with the reason.

    Parameters
    ----------
    path : str or Path
        The compensator parameter file.

    Returns
    -------
    dict
        The validated parameters (preset, ts [s], input_unit, output_unit, max_motor_speed_rad_s [rad/s],
        provenance) with Ad (n x n), Bd (n x 1), C (1 x n), K (1 x n), M (n x 1) and L (n x 1) as arrays,
        plus Lw = L − Ad M (n x 1) and spectral_radius, the largest |z| of the closed loop with its own
        model (< 1).
    """
    p = load_parameters(path, SCHEMA, section="compensator")
    arr = {k: np.asarray(p[k], dtype=float) for k in ("Ad", "Bd", "C", "K", "M", "L")}
    n = arr["Ad"].shape[0]
    expected = {"Ad": (n, n), "Bd": (n, 1), "C": (1, n), "K": (1, n), "M": (n, 1), "L": (n, 1)}
    for key, shape in expected.items():
        if arr[key].shape != shape:
            raise ParameterFileError(path, None, f"key '{key}': shape {arr[key].shape}, expected {shape} "
                                     f"(n = {n} states from Ad, single input, single output)")
    comp = compensator_ss(arr["Ad"], arr["Bd"], arr["C"], arr["K"], arr["M"], arr["L"] - arr["Ad"] @ arr["M"])
    own = as_state_space(arr["Ad"], np.hstack([arr["Bd"], arr["Bd"]]), arr["C"], np.zeros((1, 2)), p["ts"])
    Acl, _, _ = closed_loop_matrices(own, comp)
    rho = float(np.max(np.abs(np.linalg.eigvals(Acl))))
    if not rho < 1.0:
        raise ParameterFileError(path, None, f"closed loop of the compensator with its own model is unstable "
                                 f"(largest |z| = {rho:.6g} ≥ 1); redesign")
    return {**p, **arr, "Lw": arr["L"] - arr["Ad"] @ arr["M"], "spectral_radius": rho}
