"""CRC-16/CCITT-FALSE, the check word of every bridge frame.

Parameters (the Rocksoft model): width 16, poly 0x1021, init 0xFFFF, no input
or output reflection, xorout 0x0000; check value over b"123456789" = 0x29B1.
Chosen because it is the most common 16-bit CRC in microcontroller libraries
(a 512-byte table or the 8-shift loop in C; see docs/RIG_BRIDGE_PROTOCOL.md).
"""
from __future__ import annotations

POLY = 0x1021
INIT = 0xFFFF
CHECK_VALUE = 0x29B1
"""CRC of ``b"123456789"``: the standard self-test of a CRC implementation."""


def _table() -> tuple[int, ...]:
    out = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ POLY) if crc & 0x8000 else (crc << 1)
        out.append(crc & 0xFFFF)
    return tuple(out)


_TABLE = _table()


def crc16_ccitt_false(data: bytes | bytearray | memoryview, crc: int = INIT) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (MSB-first, table driven).

    ``crc`` lets a caller continue a running CRC over several chunks.

    Parameters
    ----------
    data : bytes, bytearray or memoryview
        The bytes to check (in a frame: version .. end of payload, docs/RIG_BRIDGE_PROTOCOL.md).
    crc : int, optional
        Register value to start from: INIT (0xFFFF) for a new CRC, or a previous result to continue it.

    Returns
    -------
    int
        The 16-bit CRC (0..0xFFFF).
    """
    table = _TABLE
    for b in data:
        crc = ((crc << 8) & 0xFF00) ^ table[((crc >> 8) ^ b) & 0xFF]
    return crc
