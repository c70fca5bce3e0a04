"""The sample time of a CDR-serialised ROS 2 message, without deserialising it.

Every rig stream starts with ``std_msgs/Header`` (and /clock with its
``builtin_interfaces/Time``), so the stamp is the first field: after the 4-byte
encapsulation header come ``int32 sec`` and ``uint32 nanosec``. Reading these 8
bytes costs a struct unpack, where a full deserialisation in Python would cost
more than the rest of the live view's per-message work.
"""
from __future__ import annotations

import struct

_LE = struct.Struct("<iI")
_BE = struct.Struct(">iI")
# encapsulation identifiers (OMG DDS-XTypes 7.6.3.1.2): plain CDR and XCDR2 plain, big/little endian
_BIG = {b"\x00\x00", b"\x00\x06", b"\x00\x10"}
_LITTLE = {b"\x00\x01", b"\x00\x07", b"\x00\x11"}


class CdrError(ValueError):
    """The bytes are not a CDR message that starts with a stamp."""


def leading_stamp_ns(data: bytes) -> int:
    """``header.stamp`` (or ``clock``) of a serialised message, in integer nanoseconds.

    Parameters
    ----------
    data : bytes
        The serialised message (encapsulation header first), at least 12 bytes.

    Returns
    -------
    int
        ``sec · 1e9 + nanosec`` of the leading stamp [ns].

    Raises
    ------
    CdrError
        If ``data`` is shorter than 12 bytes, its encapsulation is not plain CDR / XCDR2 (big or
        little endian), or ``nanosec`` is not below 1e9.
    """
    if len(data) < 12:
        raise CdrError(f"CDR message of {len(data)} bytes is too short for a leading stamp (needs 12)")
    kind = bytes(data[:2])
    if kind in _LITTLE:
        sec, nanosec = _LE.unpack_from(data, 4)
    elif kind in _BIG:
        sec, nanosec = _BE.unpack_from(data, 4)
    else:
        raise CdrError(f"unknown CDR encapsulation {kind.hex()} (expected plain CDR, little or big endian)")
    if nanosec >= 1_000_000_000:
        raise CdrError(f"stamp nanosec {nanosec} is not below 1e9: not a builtin_interfaces/Time")
    return sec * 1_000_000_000 + nanosec
