"""YAML parameter files, validated with errors that name the file, line and key.

Every parameter file of the project (rig parameters, node configuration,
compensator files) is read through :func:`load_parameters`, so a bad file is
rejected at start with the line that is wrong, e.g.::

    rig.yaml:14: key 'k_s': must be > 0, got -20000.0

Schemas are plain dicts of :class:`Field`; nested sections are dicts of fields.
Unknown keys are errors too (a misspelt key must not silently fall back to a
default).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Union

import yaml


class ParameterFileError(ValueError):
    """A parameter file is unreadable or invalid. ``str()`` is ``file:line: reason``."""

    def __init__(self, path: str | Path, line: int | None, reason: str):
        self.path = str(path)
        self.line = line
        self.reason = reason
        where = f"{self.path}:{line}" if line else self.path
        super().__init__(f"{where}: {reason}")


@dataclass(frozen=True)
class Field:
    """One expected key.

    kind: ``float``, ``int``, ``bool``, ``str``, ``list`` (of floats), ``matrix``
    (list of lists of floats) or ``any``. ``check`` is one of ``None``,
    ``"positive"``, ``"nonnegative"``, or a callable returning an error text or None;
    ``bounds`` a closed range of a number.
    """

    kind: str = "float"
    required: bool = True
    default: Any = None
    check: Union[None, str, Callable[[Any], str | None]] = None
    choices: tuple[Any, ...] = ()
    doc: str = ""
    bounds: tuple[float, float] | None = None
    """Closed range [low, high] of a number (also a ROS parameter's FloatingPointRange / IntegerRange)."""


Schema = Mapping[str, Union[Field, "Schema"]]


@dataclass
class Located:
    """A parsed YAML value with the line of its key, and its children's (for ``file:line`` errors)."""

    value: Any
    line: int
    children: dict[str, "Located"] = field(default_factory=dict)


def _locate(node: yaml.Node) -> Located:
    line = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        out = Located({}, line)
        for key_node, value_node in node.value:
            child = _locate(value_node)
            child.line = key_node.start_mark.line + 1  # report the key's line
            out.children[str(key_node.value)] = child
            out.value[str(key_node.value)] = child.value
        return out
    if isinstance(node, yaml.SequenceNode):
        return Located([_locate(n).value for n in node.value], line)
    return Located(yaml.safe_load(yaml.serialize(node)), line)


def read_yaml(path: str | Path) -> tuple[Any, Located]:
    """Parse a YAML file, keeping line numbers. Raises ParameterFileError."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ParameterFileError(path, None, f"cannot read: {exc.strerror or exc}") from None
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise ParameterFileError(path, mark.line + 1 if mark else None,
                                 f"not valid YAML: {getattr(exc, 'problem', exc)}") from None
    if node is None:
        raise ParameterFileError(path, None, "file is empty")
    located = _locate(node)
    return located.value, located


def _number(value: Any) -> float | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str):  # YAML 1.1 reads 1e5 (no dot) as a string
        try:
            return float(value)
        except ValueError:
            return None
    return None


def _convert(key: str, spec: Field, value: Any) -> tuple[Any, str | None]:
    kind = spec.kind
    if kind == "any":
        return value, None
    if kind in ("float", "int"):
        num = _number(value)
        if num is None:
            return None, f"key '{key}': expected a number, got {value!r}"
        if not math.isfinite(num):
            return None, f"key '{key}': must be finite, got {value!r}"
        if kind == "int":
            if num != int(num):
                return None, f"key '{key}': expected an integer, got {value!r}"
            num = int(num)
        if spec.check == "positive" and not num > 0:
            return None, f"key '{key}': must be > 0, got {num!r}"
        if spec.check == "nonnegative" and not num >= 0:
            return None, f"key '{key}': must be >= 0, got {num!r}"
        if spec.bounds is not None and not spec.bounds[0] <= num <= spec.bounds[1]:
            return None, f"key '{key}': must be in [{spec.bounds[0]:g}, {spec.bounds[1]:g}], got {num!r}"
        return num, None
    if kind == "bool":
        if not isinstance(value, bool):
            return None, f"key '{key}': expected true or false, got {value!r}"
        return value, None
    if kind == "str":
        if not isinstance(value, str):
            return None, f"key '{key}': expected a string, got {value!r}"
        return value, None
    if kind in ("list", "matrix"):
        rows = value if kind == "matrix" else [value]
        if not isinstance(value, list) or (kind == "matrix" and not all(isinstance(r, list) for r in rows)):
            return None, f"key '{key}': expected a {'list of lists' if kind == 'matrix' else 'list'} of numbers"
        out = []
        for row in rows:
            nums = [_number(v) for v in row]
            if any(n is None for n in nums):
                return None, f"key '{key}': expected numbers, got {row!r}"
            if not all(math.isfinite(n) for n in nums):  # type: ignore[arg-type]
                return None, f"key '{key}': values must be finite, got {row!r}"
            out.append(nums)
        return (out if kind == "matrix" else out[0]), None
    raise ValueError(f"schema error: unknown kind {kind!r} for {key!r}")


def validate(data: Any, schema: Schema, path: str | Path, located: Located | None = None,
             prefix: str = "") -> dict[str, Any]:
    """Check ``data`` against ``schema``; return it with defaults filled in."""
    line = located.line if located else None
    if not isinstance(data, dict):
        raise ParameterFileError(path, line, f"section '{prefix or '<top>'}' must be a mapping")
    out: dict[str, Any] = {}
    for key in data:
        if key not in schema:
            where = located.children[key].line if located and key in located.children else line
            raise ParameterFileError(path, where, f"unknown key '{prefix}{key}' (known: {', '.join(schema)})")
    for key, spec in schema.items():
        child = located.children.get(key) if located else None
        where = child.line if child else line
        full = f"{prefix}{key}"
        if isinstance(spec, Mapping):
            if key not in data:
                raise ParameterFileError(path, where, f"missing section '{full}'")
            out[key] = validate(data[key], spec, path, child, prefix=f"{full}.")
            continue
        if key not in data or data[key] is None:
            if spec.required:
                raise ParameterFileError(path, where, f"missing key '{full}'" + (f" ({spec.doc})" if spec.doc else ""))
            out[key] = spec.default
            continue
        value, err = _convert(full, spec, data[key])
        if err is None and spec.choices and value not in spec.choices:
            err = f"key '{full}': must be one of {', '.join(map(str, spec.choices))}, got {value!r}"
        if err is None and callable(spec.check):
            err = spec.check(value)
            err = f"key '{full}': {err}" if err else None
        if err:
            raise ParameterFileError(path, where, err)
        out[key] = value
    return out


def load_parameters(path: str | Path, schema: Schema, section: str | None = None) -> dict[str, Any]:
    """Read and validate a parameter file. ``section``: take only that top-level key.

    Accepts the ROS 2 params-file layout too (``node_name: {ros__parameters: {...}}``)
    when ``section`` names the node.
    """
    data, located = read_yaml(path)
    if section is not None:
        if not isinstance(data, dict) or section not in data:
            raise ParameterFileError(path, located.line, f"missing section '{section}'")
        data, located = data[section], located.children[section]
        if isinstance(data, dict) and set(data) == {"ros__parameters"}:
            data, located = data["ros__parameters"], located.children["ros__parameters"]
    return validate(data, schema, path, located)
