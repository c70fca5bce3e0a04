"""A node's configuration as its declared ROS parameters.

The node's installed params file (its package's ``config/``) gives every key its default, the
params files and ``-p KEY:=VALUE`` of its ``--ros-args`` override them, and the node's schema
(:mod:`ahis_common.paramfile`) validates the result. Every scalar key of the schema is
then a declared ROS parameter with its own typed :class:`ParameterDescriptor`
(description and constraints from the schema's ``Field``), so ``ros2 param get`` and
``ros2 param describe`` show what the node runs with. A key of a nested section is the
parameter ``section.key``, as ROS names the keys of a nested ``ros__parameters`` mapping.

Keys the node can apply while running are writable: a set request is validated by the
same ``Field`` (type, finite, range, choices) and refused with the reason, and a good
value is handed to the node's apply function. Every other key is read-only, and rclpy
refuses a set with "read-only": a seed, a model file or a clock mode changed after the
node started would change nothing, and on a hydraulic rig a set that answers "successful"
and does nothing is a hazard. Undeclared names are refused (rclpy's default).

A standard ``--ros-args --params-file FILE`` (``node_name: {ros__parameters: {...}}``, or
``/**``) sets the same declared parameters; its section for the node is checked against
the schema first, so a bad value or an unknown key stops the node with
``FILE:line: key ...: reason``.
"""
from __future__ import annotations

import copy
import sys
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Optional, Sequence

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, ParameterValue,
                                SetParametersResult)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node

from ahis_common.paramfile import Field, Located, ParameterFileError, load_parameters, read_yaml, validate

_TYPES = {"float": ParameterType.PARAMETER_DOUBLE, "int": ParameterType.PARAMETER_INTEGER,
          "bool": ParameterType.PARAMETER_BOOL, "str": ParameterType.PARAMETER_STRING,
          "list": ParameterType.PARAMETER_DOUBLE_ARRAY}
"""Schema kinds with a ROS parameter type; ``matrix`` keys stay in the file only, ``any`` keys are dynamically typed."""

Apply = Optional[Callable[[Any], None]]
"""Called with a writable key's new value; None: the node reads ``.values`` when it needs the key."""


def descriptor(key: str, spec: Field, read_only: bool = True) -> ParameterDescriptor:
    """The ROS descriptor of one schema key (its own object: rclpy writes the name into it)."""
    constraints = []
    if spec.check == "positive":
        constraints.append("> 0")
    elif spec.check == "nonnegative":
        constraints.append(">= 0")
    elif callable(spec.check):
        constraints.append("checked by the node's schema (a value outside is refused with the reason)")
    if spec.choices:
        constraints.append("one of " + ", ".join(map(str, spec.choices)))
    d = ParameterDescriptor(name=key, description=spec.doc or key, read_only=read_only,
                            additional_constraints="; ".join(constraints))
    if spec.bounds is not None and spec.kind == "float":
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.bounds[0]), to_value=float(spec.bounds[1]))]
    elif spec.bounds is not None and spec.kind == "int":
        d.integer_range = [IntegerRange(from_value=int(spec.bounds[0]), to_value=int(spec.bounds[1]), step=1)]
    if spec.kind in _TYPES:
        d.type = _TYPES[spec.kind]
    else:
        d.dynamic_typing = True
    return d


def _initial(value: Any, spec: Field) -> Any:
    if spec.kind == "list":
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=[float(v) for v in value])
    if spec.kind == "any" and value in ([], ""):
        return None         # an empty list has no ROS type; -p may still give one
    return value


def _from_ros(value: Any, spec: Field, file_value: Any) -> Any:
    """A declared value in the file's terms: ``-p wait_for:=a,b`` or ``none`` for a list-valued ``any`` key."""
    if spec.kind == "list":
        return [float(v) for v in value]
    if spec.kind == "any" and isinstance(file_value, list):
        if value is None:
            return []
        if isinstance(value, str):
            return [] if value.strip().lower() in ("", "none") else [v.strip() for v in value.split(",")]
        return list(value)
    if spec.kind == "any" and value is None:
        return file_value
    return value


def leaves(schema: Mapping[str, Any], prefix: str = "") -> Iterator[tuple[str, Field]]:
    """(parameter name, Field) of every key of ``schema``; a nested section's keys as ``section.key``."""
    for key, spec in schema.items():
        if isinstance(spec, Mapping):
            yield from leaves(spec, f"{prefix}{key}.")
        else:
            yield prefix + key, spec


def _get(values: Mapping[str, Any], name: str) -> Any:
    for part in name.split("."):
        values = values.get(part) if isinstance(values, Mapping) else None
    return values


def declared(schema: Mapping[str, Any], values: Mapping[str, Any]) -> Iterator[tuple[str, Field, Any]]:
    """(parameter name, Field, value) of the keys a node declares as ROS parameters: every key of
    ``schema`` with a value in ``values``, except matrices (they stay in the file)."""
    for name, spec in leaves(schema):
        value = _get(values, name)
        if spec.kind != "matrix" and value is not None:
            yield name, spec, value


def _put(values: dict[str, Any], name: str, value: Any) -> None:
    *sections, key = name.split(".")
    for part in sections:
        values = values[part]
    values[key] = value


def _flat(params: Mapping[str, Any], located: Located, prefix: str = "") -> dict[str, tuple[Any, Located]]:
    """A params file's ``ros__parameters`` as parameter name → (value, location): nested mappings
    and dotted keys name the same parameters (``lvdt: {bits: 12}`` is ``lvdt.bits: 12``)."""
    out = {}
    for key, value in params.items():
        loc = located.children.get(key, located)
        if isinstance(value, dict):
            out.update(_flat(value, loc, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = (value, loc)
    return out


_NODE_ARGS = threading.local()


@contextmanager
def node_arguments(cli_args: Sequence[str]) -> Iterator[None]:
    """Build a node inside this when it gets its own ``cli_args`` (a container), not the process's."""
    _NODE_ARGS.value = list(cli_args)
    try:
        yield
    finally:
        _NODE_ARGS.value = None


def params_files(args: Sequence[str]) -> list[Path]:
    """The ``--params-file`` arguments of the ``--ros-args`` sections of ``args``."""
    out, in_ros = [], False
    for i, arg in enumerate(args):
        if arg == "--ros-args":
            in_ros = True
        elif arg == "--":
            in_ros = False
        elif in_ros and arg == "--params-file" and i + 1 < len(args):
            out.append(Path(args[i + 1]))
    return out


def check_params_files(node: Node, schema: Mapping[str, Any], files: Sequence[Path]) -> None:
    """Validate the sections of ``files`` that apply to ``node`` (its name, its full name, ``/**``)
    against ``schema``; raises ParameterFileError naming the file and line."""
    # the sections rclpy applies: the node's full name, with or without its leading slash
    names = {node.get_fully_qualified_name(), node.get_fully_qualified_name().lstrip("/")}
    for path in files:
        data, located = read_yaml(path)
        if not isinstance(data, dict):
            raise ParameterFileError(path, located.line, "a params file must map node names to {ros__parameters: ...}")
        for name, section in data.items():
            wildcard = name in ("/**", "**")
            if not (wildcard or name in names):
                continue
            loc = located.children[name]
            if not isinstance(section, dict) or not isinstance(section.get("ros__parameters"), dict):
                raise ParameterFileError(path, loc.line, f"section '{name}' must hold a ros__parameters mapping")
            given = _flat(section["ros__parameters"], loc.children["ros__parameters"])
            known = dict(leaves(schema))
            # a named section may also set what the node declared already (use_sim_time)
            unknown = [] if wildcard else sorted(k for k in given if k not in known and not node.has_parameter(k))
            if unknown:
                raise ParameterFileError(path, given[unknown[0]][1].line,
                                         f"key '{unknown[0]}': not a parameter of {node.get_name()} "
                                         f"(known: {', '.join(known)})")
            keys = [k for k in given if k in known]
            validate({k: given[k][0] for k in keys}, {k: known[k] for k in keys}, path,
                     Located({}, 0, {k: given[k][1] for k in keys}))


def _given(node: Node, key: str) -> Any:
    """The override given for ``key`` (-p, a params file), read through a loose declaration that is undone."""
    given = node.declare_parameter(key, None, ParameterDescriptor(name=key, dynamic_typing=True)).value
    node.undeclare_parameter(key)
    return given


def _declare(node: Node, key: str, value: Any, spec: Field, read_only: bool) -> Any:
    try:
        return node.declare_parameter(key, _initial(value, spec), descriptor(key, spec, read_only)).value
    except InvalidParameterValueException as exc:   # an override outside the descriptor's range
        validate({key: _given(node, key)}, {key: spec}, "ROS parameter")   # the file check's own message
        raise ParameterFileError("ROS parameter", None, f"key '{key}': {exc}") from None
    except InvalidParameterTypeException as exc:
        if spec.kind != "float":
            raise ParameterFileError("ROS parameter", None, f"{key}: {str(exc).rsplit(':', 1)[0]}") from None
    # an integer given for a floating-point key (-p duration_s:=10) is that number; anything
    # else is refused, then it is declared typed
    given = _given(node, key)
    if isinstance(given, bool) or not isinstance(given, int):
        raise ParameterFileError("ROS parameter", None, f"{key}: expected a number, got {given!r}")
    return node.declare_parameter(key, float(given), descriptor(key, spec, read_only), ignore_override=True).value


class DeclaredConfiguration:
    """The validated configuration of ``node`` (``.values``), declared as its ROS parameters.

    ``cfg``: the file's validated values; ``writable``: key → apply function for keys the
    node can change while running. Raises ParameterFileError for a bad override
    (wrong type, out of range): the node must not start with it.
    """

    def __init__(self, node: Node, schema: Mapping[str, Any], cfg: dict[str, Any], source: str,
                 writable: Optional[Mapping[str, Apply]] = None) -> None:
        self.node, self.schema, self.source = node, schema, source
        self.writable = dict(writable or {})
        unknown = set(self.writable) - set(schema)
        if unknown:
            raise KeyError(f"writable keys not in the schema: {sorted(unknown)}")
        args = getattr(_NODE_ARGS, "value", None)
        check_params_files(node, schema, params_files(sys.argv if args is None else args))
        merged = copy.deepcopy(cfg)
        changed = []
        for key, spec, value in declared(schema, cfg):
            given = _from_ros(_declare(node, key, value, spec, key not in self.writable), spec, value)
            if given != value:
                _put(merged, key, given)
                changed.append(key)
        self.values = (validate(merged, schema, f"{source} (with ROS parameters {', '.join(changed)})")
                       if changed else merged)
        node.add_on_set_parameters_callback(self._check)
        node.add_post_set_parameters_callback(self._apply)

    def _check(self, params) -> SetParametersResult:
        merged = dict(self.values)
        for p in params:
            if p.name in self.writable:
                merged[p.name] = p.value
        try:
            validate(merged, self.schema, "ROS parameter")
        except ParameterFileError as exc:
            return SetParametersResult(successful=False, reason=exc.reason)
        return SetParametersResult(successful=True)

    def _apply(self, params) -> None:
        for p in params:
            if p.name in self.writable:
                value = _from_ros(p.value, self.schema[p.name], self.values[p.name])
                self.values[p.name] = value
                apply = self.writable[p.name]
                if apply is not None:
                    apply(value)
                self.node.get_logger().info(f"parameter {p.name} = {value!r} (set at run time)")


def load_node_configuration(node: Node, schema: Mapping[str, Any], defaults_file: str | Path,
                            section: str, writable: Optional[Mapping[str, Apply]] = None) -> DeclaredConfiguration:
    """The node's configuration: its installed params file ``defaults_file`` (the ``section``
    of the node's default name, or ``/**``) gives every key its default value; the params files
    and ``-p`` overrides of the node's ``--ros-args`` set them, as for any ROS node; validated
    and declared (see the module docstring)."""
    cfg = load_parameters(defaults_file, schema, section=section)
    return DeclaredConfiguration(node, schema, cfg, str(defaults_file), writable)
