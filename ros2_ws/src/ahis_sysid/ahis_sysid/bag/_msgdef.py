"""ROS 2 message definitions: the ``ros2msg`` schema text of a type, and its CDR layout.

One parser reads ``.msg`` text for both directions: writing a bag (the schema
text rosbag2 embeds: the root definition, then every dependency once, each
after a line of 80 ``=`` and ``MSG: pkg/Type``) and reading one (the field
offsets of a CDR message, found by walking the schema's leaves).

CDR here is XCDR1 as rmw_fastrtps writes it: a 4-byte encapsulation header
(byte 1 = 1 for little endian), then the fields in order, each primitive
aligned to its own size counted from the end of that header; strings and
sequences are a uint32 length, then the elements.
"""
from __future__ import annotations

import json
import os
import re
import struct
from pathlib import Path
from typing import Iterable, Optional, Sequence

from ahis_common.cdr import PRIMITIVES, STRING_TYPES
from ahis_sysid.bag._errors import BagError

DELIMITER = "=" * 80
"""The line rosbag2 puts before each dependency of a ros2msg schema."""


# builtin_interfaces/Time and Duration, for schemas that do not spell them out
_BUILTIN_TIME = [("int32", "sec", None), ("uint32", "nanosec", None)]

Field = tuple[str, str, Optional[str]]
"""(field type, field name, array spec: None, '' for a sequence, 'N' or '<=N')."""


def short_type(type_name: str) -> str:
    """``pkg/msg/Type`` or ``pkg/Type`` → ``pkg/Type``.

    Parameters
    ----------
    type_name : str
        A message type name.

    Returns
    -------
    str
        ``pkg/Type``.

    Raises
    ------
    BagError
        For any other form.
    """
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return f"{parts[0]}/{parts[2]}"
    if len(parts) == 2:
        return type_name
    raise BagError(f"not a message type name: {type_name!r} (expected pkg/msg/Type)")


def _field_line(raw: str) -> Optional[Field]:
    """The field of one line of .msg text; None for blanks, comments and constants."""
    parts = raw.split("#", 1)[0].split()
    if len(parts) < 2 or "=" in parts[1] or (len(parts) > 2 and parts[2].startswith("=")):
        return None
    ftype, name = parts[0], parts[1]
    arr = None
    m = re.match(r"^(.*?)\[(.*)\]$", ftype)
    if m:
        ftype, arr = m.group(1), m.group(2)
    return re.sub(r"<=\d+$", "", ftype), name, arr   # a bounded string reads as a string


def _resolve(ftype: str, owner: str) -> str:
    """A field type as written in the definition of ``owner`` → primitive name or ``pkg/Type``."""
    if ftype in PRIMITIVES or ftype in STRING_TYPES:
        return ftype
    if ftype == "Header":
        return "std_msgs/Header"
    if "/" not in ftype:
        return f"{owner.split('/')[0]}/{ftype}"
    return short_type(ftype)


def parse_ros2msg(root_type: str, text: str) -> dict[str, list[Field]]:
    """Message definitions in a ros2msg schema: ``pkg/Type`` → its fields in order.

    The root definition comes first; dependencies follow, each after a line of
    ``=`` and ``MSG: pkg/Type`` (rosbag2's layout). Constants are skipped.

    Parameters
    ----------
    root_type : str
        The schema's root type (``pkg/msg/Type`` or ``pkg/Type``).
    text : str
        The ros2msg schema text.

    Returns
    -------
    dict of str to list of Field
        ``pkg/Type`` → (field type as written, field name, array spec) per field.
    """
    current = short_type(root_type)
    defs: dict[str, list[Field]] = {current: []}
    for raw in text.splitlines():
        line = raw.strip()
        if line.startswith("==="):
            continue
        if line.startswith("MSG:"):
            current = short_type(line[4:].strip())
            defs[current] = []
            continue
        fld = _field_line(raw)
        if fld is not None:
            defs[current].append(fld)
    return defs


# ------------------------------------------------------------------ installed interfaces

def ament_prefixes(prefixes: Sequence[str | Path] | None = None) -> list[Path]:
    """Install prefixes searched for ``share/<pkg>/msg`` (default: AMENT_PREFIX_PATH).

    Parameters
    ----------
    prefixes : sequence of str or pathlib.Path, optional
        The prefixes to use; None: the entries of AMENT_PREFIX_PATH.

    Returns
    -------
    list of pathlib.Path
        The prefixes.
    """
    if prefixes is None:
        prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return [Path(p) for p in prefixes]


def interface_file(type_name: str, suffix: str, prefixes: Sequence[str | Path] | None = None) -> Path:
    """The installed ``share/<pkg>/msg/<Type><suffix>`` of a message type.

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Type`` or ``pkg/Type``.
    suffix : str
        File suffix, e.g. ``.msg`` or ``.json``.
    prefixes : sequence of str or pathlib.Path, optional
        Install prefixes to search (default: AMENT_PREFIX_PATH), first match wins.

    Returns
    -------
    pathlib.Path
        The file.

    Raises
    ------
    BagError
        When no prefix has the file.
    """
    pkg, name = short_type(type_name).split("/")
    searched = ament_prefixes(prefixes)
    for prefix in searched:
        path = prefix / "share" / pkg / "msg" / f"{name}{suffix}"
        if path.is_file():
            return path
    raise BagError(f"no {name}{suffix} of package {pkg} under share/{pkg}/msg in any of "
                   f"{[str(p) for p in searched]} (is the package built and AMENT_PREFIX_PATH set? bin/env.sh)")


def message_definition(type_name: str, prefixes: Sequence[str | Path] | None = None) -> str:
    """The ``ros2msg`` schema text of an installed type, as rosbag2 writes it.

    The root ``.msg`` text, then each dependency (depth-first, each once) after
    a line of 80 ``=`` and ``MSG: pkg/Type``.

    Parameters
    ----------
    type_name : str
        The root type, ``pkg/msg/Type`` or ``pkg/Type``; its nested types are found from its fields.
    prefixes : sequence of str or pathlib.Path, optional
        Where each ``.msg`` is looked up, root and dependencies alike (:func:`interface_file`).

    Returns
    -------
    str
        The schema text, ending with a newline.

    Raises
    ------
    BagError
        When the type or one of its dependencies is not installed.
    """
    root = short_type(type_name)
    root_text = interface_file(root, ".msg", prefixes).read_text()
    parts = [root_text.rstrip("\n")]
    seen = {root}

    def visit(owner: str, text: str) -> None:
        for raw in text.splitlines():
            fld = _field_line(raw)
            if fld is None:
                continue
            dep = _resolve(fld[0], owner)
            if dep in PRIMITIVES or dep in STRING_TYPES or dep in seen:
                continue
            seen.add(dep)
            dep_text = interface_file(dep, ".msg", prefixes).read_text()
            parts.append(f"{DELIMITER}\nMSG: {dep}\n{dep_text.rstrip(chr(10))}")
            visit(dep, dep_text)

    visit(root, root_text)
    return "\n".join(parts) + "\n"


def type_description_hash(type_name: str, prefixes: Sequence[str | Path] | None = None) -> str:
    """RIHS01 type description hash of the installed interface (REP 2011, from its rosidl .json).

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Type`` or ``pkg/Type``; the hash is the one listed for ``pkg/msg/Type``.
    prefixes : sequence of str or pathlib.Path, optional
        Where the type's rosidl ``.json`` is looked up (:func:`interface_file`).

    Returns
    -------
    str
        The hash string, ``RIHS01_<hex>``.

    Raises
    ------
    BagError
        When the .json is not installed or has no hash for the type.
    """
    pkg, name = short_type(type_name).split("/")
    full = f"{pkg}/msg/{name}"
    path = interface_file(type_name, ".json", prefixes)
    data = json.loads(path.read_text())
    for entry in data.get("type_hashes", []):
        if entry.get("type_name") == full:
            return str(entry["hash_string"])
    raise BagError(f"{path} has no type hash for {full}")


# ------------------------------------------------------------------ CDR layout

class UnsupportedLayout(BagError):
    """The wanted fields cannot be located by walking the leaves (e.g. behind an array of messages)."""


class MessageLayout:
    """The leaves of a message type in serialisation order, from its ros2msg schema.

    ``leaves``: (kind, dotted name, array spec); kind is a primitive, a string
    type, or ``complex_array`` (an array of messages, not walked).
    """

    def __init__(self, type_name: str, schema_text: str) -> None:
        self.type_name = short_type(type_name)
        self.leaves = _flatten(self.type_name, parse_ros2msg(type_name, schema_text))
        self.numeric: dict[str, str] = {name: kind for kind, name, arr in self.leaves
                                        if kind in PRIMITIVES and arr is None}
        """Scalar numeric fields: dotted name → primitive type."""

    def offsets(self, data: bytes, fields: Iterable[str]) -> tuple[dict[str, tuple[int, str]], list[int]]:
        """Where the ``fields`` sit in one CDR message, and the string/sequence length slots passed.

        Returns ({field: (byte offset, struct format with byte order)}, [offsets of the uint32
        lengths before them]); another message of the same length whose length slots hold the
        same values has the fields at the same offsets.

        Parameters
        ----------
        data : bytes
            One CDR message, encapsulation header included (offsets count from its first byte).
        fields : iterable of str
            Dotted names of scalar numeric fields.

        Returns
        -------
        tuple of (dict, list of int)
            {field: (byte offset, struct format such as ``<d``)} and the offsets of the length slots walked.

        Raises
        ------
        UnsupportedLayout : a field is absent or lies behind what the walk cannot pass.
        struct.error : the message is shorter than the schema says.
        """
        targets = set(fields)
        end = "<" if (len(data) < 2 or data[1] == 1) else ">"
        pos = 4
        found: dict[str, tuple[int, str]] = {}
        slots: list[int] = []

        def align(n: int) -> int:
            return 4 + ((pos - 4 + n - 1) // n) * n

        for kind, name, arr in self.leaves:
            if len(found) == len(targets):
                break
            if kind in PRIMITIVES:
                code, size = PRIMITIVES[kind]
                if arr is None:
                    pos = align(size)
                    if name in targets:
                        found[name] = (pos, end + code)
                    pos += size
                elif arr and arr.isdigit():
                    pos = align(size)
                    pos += size * int(arr)
                else:
                    pos = align(4)
                    slots.append(pos)
                    (count,) = struct.unpack_from(end + "I", data, pos)
                    pos += 4
                    if count:
                        pos = align(size) + size * count
            elif kind in STRING_TYPES:
                if arr is not None:
                    raise UnsupportedLayout(name)
                pos = align(4)
                slots.append(pos)
                (length,) = struct.unpack_from(end + "I", data, pos)
                pos += 4 + length * (1 if kind == "string" else 4)
            else:
                raise UnsupportedLayout(name)
        missing = targets - set(found)
        if missing:
            raise UnsupportedLayout(",".join(sorted(missing)))
        return found, slots


def _flatten(type_name: str, defs: dict[str, list[Field]], prefix: str = "") -> list[Field]:
    if type_name in ("builtin_interfaces/Time", "builtin_interfaces/Duration") and type_name not in defs:
        fields = _BUILTIN_TIME
    else:
        try:
            fields = defs[type_name]
        except KeyError:
            raise BagError(f"schema has no definition of {type_name!r}") from None
    out: list[Field] = []
    for ftype, name, arr in fields:
        t = _resolve(ftype, type_name)
        dotted = f"{prefix}{name}"
        if t in PRIMITIVES or t in STRING_TYPES:
            out.append((t, dotted, arr))
        elif arr is None:
            out.extend(_flatten(t, defs, dotted + "."))
        else:
            out.append(("complex_array", dotted, arr))
    return out

