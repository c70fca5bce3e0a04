"""MODEL.yaml: a plant model for ``ahis design lqg``.

Either ``tf: {num: [...], den: [...]}`` (highest power first, s in rad/s) or
``ss: {A, B, C, D}`` (nested lists), plus optional ``input_unit`` / ``output_unit``
(default: the research units, command_unit and mrad) and a free ``description``.
An optional ``disturbance: {tf: ...}`` is the disturbance → output channel used
for predictions (else the twin of RIG.md §8 is used when the units are the research ones).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ahis_common.model_units import UNIT_TO_SI
from ahis_common.paramfile import Field, ParameterFileError, read_yaml, validate
from ahis_lqg.core.design import DesignError, StateSpace, as_state_space, from_tf

_TF = {"num": Field("list"), "den": Field("list")}
_SS = {"A": Field("matrix"), "B": Field("any"), "C": Field("any"), "D": Field("any", required=False)}
_TOP = {
    "description": Field("str", required=False, default=""),
    "input_unit": Field("str", required=False, default="command_unit", choices=tuple(UNIT_TO_SI)),
    "output_unit": Field("str", required=False, default="mrad", choices=tuple(UNIT_TO_SI)),
    "tf": Field("any", required=False), "ss": Field("any", required=False),
    "disturbance": Field("any", required=False),
    "notes": Field("any", required=False),
}


def _model(section: str, data: Any, path, located) -> StateSpace:
    child = located.children.get(section) if located else None
    try:
        if section == "tf":
            tf = validate(data, _TF, path, child, prefix="tf.")
            return from_tf(tf["num"], tf["den"])
        ss = validate(data, _SS, path, child, prefix="ss.")
        return as_state_space(ss["A"], ss["B"], ss["C"], ss["D"])
    except DesignError as exc:
        raise ParameterFileError(path, child.line if child else None, f"'{section}': {exc}") from None


def load_model(path: str | Path) -> tuple[StateSpace, dict[str, Any]]:
    """(continuous model, metadata) from a MODEL.yaml; ParameterFileError names file:line.

    Parameters
    ----------
    path : str or Path
        The MODEL.yaml.

    Returns
    -------
    model : StateSpace
        The continuous command → output model, in the file's units.
    meta : dict
        'description', 'input_unit', 'output_unit', 'disturbance' (continuous StateSpace or None) and
        'path' (str).
    """
    data, located = read_yaml(path)
    top = validate(data, _TOP, path, located)
    if (top["tf"] is None) == (top["ss"] is None):
        raise ParameterFileError(path, located.line, "give exactly one of 'tf' or 'ss'")
    section = "tf" if top["tf"] is not None else "ss"
    model = _model(section, data[section], path, located)
    dist = None
    if top["disturbance"] is not None:
        dl = located.children.get("disturbance")
        d = top["disturbance"]
        if not isinstance(d, dict) or len(d) != 1 or next(iter(d)) not in ("tf", "ss"):
            raise ParameterFileError(path, dl.line if dl else None, "'disturbance' needs one 'tf' or 'ss'")
        key = next(iter(d))
        dist = _model(key, d[key], path, dl)
    meta = {k: top[k] for k in ("description", "input_unit", "output_unit")}
    meta["disturbance"] = dist
    meta["path"] = str(path)
    return model, meta


def channels_from(model: StateSpace, dist: StateSpace, name: str = "model file"):
    """PlantChannels of a command model and a separate disturbance model (same output).

    Parameters
    ----------
    model : StateSpace
        SISO command → output model (n1 states).
    dist : StateSpace
        SISO disturbance → the same output model (n2 states).
    name : str
        The label of the result.

    Returns
    -------
    PlantChannels
        Block-diagonal A ((n1 + n2) x (n1 + n2)), B columns [command, disturbance], C = [C_model, C_dist];
        the D terms are not used.
    """
    from ahis_lqg.core.predict import PlantChannels
    n1, n2 = model.nstates, dist.nstates
    A = np.block([[model.A, np.zeros((n1, n2))], [np.zeros((n2, n1)), dist.A]])
    B = np.block([[model.B, np.zeros((n1, 1))], [np.zeros((n2, 1)), dist.B]])
    C = np.hstack([model.C, dist.C])
    return PlantChannels(A, B, C, name=name)


def eq_8_2_form(num, den) -> dict:
    """The realisation of num/den (4 poles, ≤ 3 zeros) in the scaled form of eq 8.2 (RIG.md §7).

    The chapter-8 weights Q = diag(1, 1, q33, q44) act on the states of this realisation
    (x₄ is the deepest integral of the command, x₁ = 4 z₁, x₂ = 64 z₂, x₃ = x₄·… = 1024 z₃,₄
    of the controllable canonical form z), so moderate/aggressive designs on an identified
    model mean the same thing as on eq 8.2 only in this form.

    Parameters
    ----------
    num : array_like
        Numerator coefficients, highest power first, at most 4 (≤ 3 zeros).
    den : array_like
        Denominator coefficients, highest power first, exactly 5 (4 poles); both are divided by den[0].

    Returns
    -------
    dict
        'A' (4 x 4), 'B' (4 x 1), 'C' (1 x 4) and 'D' (1 x 1) as nested lists (a MODEL.yaml ``ss`` section).

    Raises
    ------
    ValueError
        When ``den`` does not have 5 coefficients.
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


def write_design_model(path, num, den, *, description: str, dist_num=None, dist_den=None) -> None:
    """Write a MODEL.yaml of num/den (command unit → mrad, s in rad/s) in the eq 8.2 form, with an
    optional disturbance channel (kN·m → mrad), for :func:`load_model` and ``ahis design lqg``.

    Parameters
    ----------
    path : str or Path
        The MODEL.yaml to write (overwritten).
    num, den : array_like
        Command unit → mrad transfer function, highest power first (4 poles, ≤ 3 zeros).
    description : str
        The file's description.
    dist_num, dist_den : array_like, optional
        Disturbance kN·m → mrad transfer function, highest power first; written when ``dist_num`` is given.
    """
    doc = {"description": description, "input_unit": "command_unit", "output_unit": "mrad",
           "ss": eq_8_2_form(num, den),
           "notes": {"tf": {"num": [float(v) for v in num], "den": [float(v) for v in den]},
                     "realisation": "eq 8.2 scaling (RIG.md §7) so the preset weights apply as designed"}}
    if dist_num is not None:
        doc["disturbance"] = {"tf": {"num": [float(v) for v in dist_num], "den": [float(v) for v in dist_den]}}
    with open(path, "w") as fh:
        fh.write("# Identified command -> roll model, realised in the eq 8.2 form (ahis demo)\n")
        yaml.safe_dump(doc, fh, sort_keys=False, allow_unicode=True)
