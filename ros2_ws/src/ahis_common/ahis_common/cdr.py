"""Scalar fields of one serialized ROS 2 message, read straight from its CDR bytes (no rclpy).

A reader of a 1 kHz stream that needs a few numbers of each message (the safety monitor)
spends more on rclpy building the Python message than on judging it: taking a LvdtReading
raw and reading its fields here costs 2.5–3× less than taking it as a message object
(benchmarks/safety_monitor_cpu.py: 13 vs 4 µs, 20 vs 8 µs on a slower afternoon). :class:`ScalarReader` is compiled once per message type
and set of fields from the generated class's own field list, so it follows the interface
definition.

CDR here is XCDR1 as rmw_fastrtps writes it: a 4-byte encapsulation header (byte 1 = 1 for
little endian), then the fields in order, each primitive aligned to its own size counted from
the end of that header; a string is a uint32 length (terminating NUL included), then its
bytes. The bag reader (``ahis_sysid.bag``) walks the same encoding from a bag's schema text.
"""
from __future__ import annotations

import importlib
import struct
from typing import Sequence

PRIMITIVES: dict[str, tuple[str, int]] = {
    "bool": ("?", 1), "byte": ("B", 1), "char": ("B", 1), "int8": ("b", 1), "uint8": ("B", 1),
    "int16": ("h", 2), "uint16": ("H", 2), "int32": ("i", 4), "uint32": ("I", 4),
    "int64": ("q", 8), "uint64": ("Q", 8), "float32": ("f", 4), "float64": ("d", 8),
}
"""Numeric ROS 2 field types (``.msg`` spelling): (struct format code, size in bytes)."""
STRING_TYPES = ("string", "wstring")
HEADER_STAMP = ("header.stamp.sec", "header.stamp.nanosec")
"""The fields of a std_msgs/Header's stamp, for :class:`ScalarReader` (ns = sec·10⁹ + nanosec)."""

_IDL_NAMES = {"boolean": "bool", "octet": "byte", "double": "float64", "float": "float32"}
"""The generated classes' spelling of a few primitives (get_fields_and_field_types)."""


def leaves(msg_class) -> list[tuple[str, str]]:
    """(kind, dotted name) of every field of ``msg_class`` in serialisation order, nested
    messages flattened; kind is a primitive, a string type, or ``unsupported`` (arrays,
    sequences, bounded strings: what :class:`ScalarReader` cannot pass)."""
    out: list[tuple[str, str]] = []
    for name, ftype in msg_class.get_fields_and_field_types().items():
        kind = _IDL_NAMES.get(ftype, ftype)
        if kind in PRIMITIVES or kind in STRING_TYPES:
            out.append((kind, name))
        elif "/" in kind and "[" not in kind and "<" not in kind:
            package, type_name = kind.split("/")
            nested = getattr(importlib.import_module(f"{package}.msg"), type_name)
            out.extend((k, f"{name}.{n}") for k, n in leaves(nested))
        else:
            out.append(("unsupported", name))
    return out


class ScalarReader:
    """Reads chosen scalar numeric fields of one message type from its serialized bytes.

    ``ScalarReader(LvdtReading, ("roll_angle_rad", "header.stamp.sec")).read(data)`` returns
    the values in the order asked. The fields up to the last one asked are compiled into runs
    of fixed layout between strings; a run's padding depends only on where it starts modulo 8,
    so each run keeps one ``struct.Struct`` per start phase, made on first use.

    Raises ``ValueError`` when a field is absent or not a numeric scalar, or lies behind an
    array or sequence; ``struct.error`` when ``data`` is shorter than the type needs.
    """

    def __init__(self, msg_class, fields: Sequence[str]) -> None:
        self.type_name = msg_class.__name__
        self.fields = tuple(fields)
        wanted = set(self.fields)
        runs: list[list[tuple[str, str]]] = [[]]
        widths: list[int] = []   # bytes per character of the string after each run
        found: dict[str, str] = {}
        for kind, name in leaves(msg_class):
            if wanted <= set(found):
                break
            if kind == "unsupported":
                raise ValueError(f"{self.type_name}.{name}: arrays and sequences cannot be passed")
            if kind in STRING_TYPES:
                if name in wanted:
                    raise ValueError(f"{self.type_name}.{name} is a string, not a numeric scalar")
                widths.append(1 if kind == "string" else 4)
                runs.append([])   # a string ends the run: what follows starts where its bytes end
                continue
            runs[-1].append((kind, name))
            found[name] = kind
        missing = [f for f in self.fields if f not in found]
        if missing:
            raise ValueError(f"{self.type_name} has no numeric scalar field {', '.join(missing)}")
        self._runs = [tuple(run) for run in runs]
        self._widths = tuple(widths)
        self._structs: dict[tuple[int, int, str], tuple[struct.Struct, int, tuple[int, ...]]] = {}

    def _compiled(self, run_index: int, phase: int, order: str) -> tuple[struct.Struct, int, tuple[int, ...]]:
        key = (run_index, phase, order)
        got = self._structs.get(key)
        if got is None:
            fmt, pos, names = order, phase, []
            for kind, name in self._runs[run_index]:
                code, size = PRIMITIVES[kind]
                pad = -pos % size
                if name in self.fields:
                    fmt += "x" * pad + code
                    names.append(name)
                else:
                    fmt += f"{pad + size}x"
                pos += pad + size
            s = struct.Struct(fmt)
            got = self._structs[key] = (s, s.size, tuple(self.fields.index(n) for n in names))
        return got

    def read(self, data: bytes) -> tuple:
        """The asked fields' values, in the order asked, from one serialized message
        (encapsulation header included)."""
        order = "<" if data[1] == 1 else ">"
        out = [None] * len(self.fields)
        pos = 0   # from the end of the encapsulation header
        last = len(self._runs) - 1
        for i in range(last + 1):
            s, size, slots = self._compiled(i, pos % 8, order)
            for slot, value in zip(slots, s.unpack_from(data, 4 + pos)):
                out[slot] = value
            pos += size
            if i < last:   # the string after this run: uint32 length, then its characters
                pos += -pos % 4
                (length,) = struct.unpack_from(order + "I", data, 4 + pos)
                pos += 4 + length * self._widths[i]
        return tuple(out)
