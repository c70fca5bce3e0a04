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
    """(continuous model, metadata) from a MODEL.yaml; ParameterFileError names file:line."""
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


def channels_from(model: StateSpace, dist: StateSpace):
    """PlantChannels of a command model and a separate disturbance model (same output)."""
    from ahis_lqg.core.predict import PlantChannels
    n1, n2 = model.n_states, dist.n_states
    A = np.block([[model.A, np.zeros((n1, n2))], [np.zeros((n2, n1)), dist.A]])
    B = np.block([[model.B, np.zeros((n1, 1))], [np.zeros((n2, 1)), dist.B]])
    C = np.hstack([model.C, dist.C])
    return PlantChannels(A, B, C, name="model file")
