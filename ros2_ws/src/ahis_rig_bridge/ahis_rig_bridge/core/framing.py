"""The bridge's binary framing: ADC frames up (device → host), command frames down.

Layout (all multi-byte fields little-endian, the Cortex-M3's native order;
documented for firmware writers in docs/RIG_BRIDGE_PROTOCOL.md)::

    offset size field
    0      2    sync word 0xA5 0x5A
    2      1    version (PROTOCOL_VERSION)
    3      1    frame type (ADC_FRAME = 0x01, COMMAND_FRAME = 0x02)
    4      1    payload length L in bytes
    5      L    payload (below)
    5+L    2    CRC-16/CCITT-FALSE over bytes 2 .. 4+L (version .. end of payload)

ADC payload (L = 9 + 2·n, n = 4 .. MAX_CHANNELS)::

    flags u8 | sequence u32 | timestamp_us u32 | n × counts u16 (12-bit, 0..4095)

Command payload (L = 9)::

    flags u8 | sequence u32 | motor_speed_dac u16 | disturbance_dac u16

The command's sequence is the ADC sequence it answers (as MotorSpeedCommand's).
The decoder is a stream parser: it finds the sync word, checks version, type,
length and CRC, and on any failure discards one byte and searches again for the
next sync word, so one corrupt byte costs at most the frame it lands in.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass, field
from typing import Iterator

from ahis_rig_bridge.core.crc import crc16_ccitt_false

SYNC = b"\xA5\x5A"
PROTOCOL_VERSION = 1
ADC_FRAME = 0x01
COMMAND_FRAME = 0x02
HEADER_SIZE = 5          # sync(2) + version + type + length
CRC_SIZE = 2
MIN_CHANNELS = 4
MAX_CHANNELS = 8
COUNTS_MAX = 4095        # 12-bit converters (RIG.md §1, §9)
ADC_FIXED = 9            # flags + sequence + timestamp
COMMAND_PAYLOAD = 9      # flags + sequence + two DAC words
SEQUENCE_MODULUS = 1 << 32

# The device's own rules (docs/RIG_BRIDGE_PROTOCOL.md §4; firmware/ implements them)
DEVICE_WATCHDOG_S = 0.05
"""Device command watchdog: no valid command frame for this long → zero speed and zero disturbance."""
DEVICE_MAX_COMMAND_LAG_S = 0.05
"""A motor-enabling command must answer an ADC sample at most this old (else the device ignores it)."""
DEVICE_OVERSAMPLING = 4
"""Conversions per channel per sample that the device averages (rounded mean) into one 12-bit count."""

# ADC-frame flags (device status)
DEV_FLAG_COMMAND_WATCHDOG = 0x01
"""Device: no valid command frame for its watchdog time; DAC outputs held at zero speed."""
DEV_FLAG_ADC_OVERRUN = 0x02
"""Device: the sampling interrupt overran (a sample was late or skipped)."""
DEV_FLAG_TX_OVERFLOW = 0x04
"""Device: the transmit buffer was full, at least one frame was dropped (a sequence gap follows)."""
DEV_FLAG_FAULT_LATCHED = 0x08
"""Device: its own safety latched a fault (a command word past the board's limits); both outputs
held at the zero codes until the board is reset."""

# Command-frame flags
CMD_FLAG_MOTOR_ENABLE = 0x01
"""Host: the motor-speed word may be applied. Clear = the device writes zero speed."""
CMD_FLAG_STOP = 0x02
"""Host: safety stop in force (trip, watchdog or link-loss latch); motor at zero speed."""

_ADC_FIXED = struct.Struct("<BII")
_CMD = struct.Struct("<BIHH")
_HDR = struct.Struct("<2sBBB")


class FramingError(ValueError):
    """A frame cannot be encoded (values out of the format's range)."""


@dataclass(frozen=True)
class AdcFrameData:
    """One decoded ADC frame: the device's sample k."""

    sequence: int                 # device sample counter (u32, wraps)
    timestamp_us: int             # device clock at the sampling interrupt [µs] (u32, wraps)
    counts: tuple[int, ...]       # n ≥ 4 channels, 12-bit counts
    flags: int = 0


@dataclass(frozen=True)
class CommandFrameData:
    """One command frame: the DAC words the device writes at its next tick."""

    sequence: int
    motor_speed_dac: int
    disturbance_dac: int
    flags: int = 0


def _check_counts(name: str, value: int) -> None:
    if not (0 <= int(value) <= COUNTS_MAX):
        raise FramingError(f"{name} = {value} is outside the 12-bit range 0..{COUNTS_MAX}")


def _wrap(payload: bytes, frame_type: int, version: int = PROTOCOL_VERSION) -> bytes:
    body = bytes((version, frame_type, len(payload))) + payload
    return SYNC + body + struct.pack("<H", crc16_ccitt_false(body))


def encode_adc_frame(frame: AdcFrameData) -> bytes:
    """Bytes of one ADC frame (what the device sends each tick).

    Parameters
    ----------
    frame : AdcFrameData
        The sample: MIN_CHANNELS..MAX_CHANNELS (4..8) 12-bit counts; sequence and timestamp_us [µs]
        are written modulo 2³², flags as their low byte.

    Returns
    -------
    bytes
        The whole frame (sync, header, payload, CRC): 16 + 2·n bytes for n channels.

    Raises
    ------
    FramingError
        When the channel count is outside 4..8 or a count is outside 0..4095.
    """
    n = len(frame.counts)
    if not MIN_CHANNELS <= n <= MAX_CHANNELS:
        raise FramingError(f"an ADC frame carries {MIN_CHANNELS}..{MAX_CHANNELS} channels, got {n}")
    for i, c in enumerate(frame.counts):
        _check_counts(f"channel {i}", c)
    payload = _ADC_FIXED.pack(frame.flags & 0xFF, frame.sequence % SEQUENCE_MODULUS,
                              frame.timestamp_us % SEQUENCE_MODULUS) + struct.pack(f"<{n}H", *frame.counts)
    return _wrap(payload, ADC_FRAME)


def encode_command_frame(frame: CommandFrameData) -> bytes:
    """Bytes of one command frame (what the host sends per command).

    Parameters
    ----------
    frame : CommandFrameData
        The two DAC words (12-bit counts, 0..4095), the answered ADC sequence (written modulo 2³²)
        and the flags (low byte).

    Returns
    -------
    bytes
        The whole frame (sync, header, payload, CRC): COMMAND_FRAME_SIZE = 18 bytes.

    Raises
    ------
    FramingError
        When a DAC word is outside 0..4095.
    """
    _check_counts("motor_speed_dac", frame.motor_speed_dac)
    _check_counts("disturbance_dac", frame.disturbance_dac)
    payload = _CMD.pack(frame.flags & 0xFF, frame.sequence % SEQUENCE_MODULUS,
                        int(frame.motor_speed_dac), int(frame.disturbance_dac))
    return _wrap(payload, COMMAND_FRAME)


def adc_frame_size(n_channels: int = MIN_CHANNELS) -> int:
    """Bytes of one ADC frame on the wire with ``n_channels`` 16-bit channels (header, fixed
    fields, samples, CRC; RIG_BRIDGE_PROTOCOL.md).

    Parameters
    ----------
    n_channels : int, optional
        Channels in the frame (the wire allows 4..8; not checked here).

    Returns
    -------
    int
        Frame size [bytes]: 16 + 2·n_channels.
    """
    return HEADER_SIZE + ADC_FIXED + 2 * n_channels + CRC_SIZE


COMMAND_FRAME_SIZE = HEADER_SIZE + COMMAND_PAYLOAD + CRC_SIZE


@dataclass
class DecoderStats:
    """What the decoder saw. Every rejected frame lands in exactly one counter."""

    frames: int = 0               # valid frames delivered
    bytes_in: int = 0
    bytes_skipped: int = 0        # bytes discarded while hunting for a sync word
    crc_errors: int = 0           # complete frame, CRC mismatch
    partial_frames: int = 0       # frame cut short (a new sync word inside it, or the link dropped mid-frame)
    bad_version: int = 0
    bad_length: int = 0           # length field impossible for the frame type
    bad_type: int = 0             # unknown (or unexpected-direction) frame type
    bad_counts: int = 0           # a 12-bit channel word with bits above bit 11 set
    sequence_gaps: int = 0        # events: sequence jumped forward by more than 1
    frames_lost: int = 0          # sum of the missing sequence numbers over all gaps
    sequence_resets: int = 0      # sequence went backwards or repeated (device reboot, replay)

    @property
    def rejected(self) -> int:
        return (self.crc_errors + self.partial_frames + self.bad_version + self.bad_length
                + self.bad_type + self.bad_counts)

    def as_dict(self) -> dict[str, int]:
        """The counters by name, plus the derived ``rejected`` total.

        Returns
        -------
        dict of str to int
            Every counter field, and ``rejected``.
        """
        d = dict(self.__dict__)
        d["rejected"] = self.rejected
        return d


def _valid_length(frame_type: int, length: int) -> bool:
    if frame_type == ADC_FRAME:
        extra = length - ADC_FIXED
        return extra % 2 == 0 and MIN_CHANNELS <= extra // 2 <= MAX_CHANNELS
    if frame_type == COMMAND_FRAME:
        return length == COMMAND_PAYLOAD
    return False


@dataclass
class StreamDecoder:
    """Streaming decoder of one direction's frames, resynchronising on the sync word.

    Feed it whatever bytes the link produced (any chunking); it yields every
    valid frame of the ``expect`` type (ADC_FRAME on the host, COMMAND_FRAME on
    the device) and counts every rejected one in :attr:`stats`. Sequence gaps
    are counted on the delivered frames (modulo 2³²).
    """

    expect: int = ADC_FRAME
    stats: DecoderStats = field(default_factory=DecoderStats)
    _buf: bytearray = field(default_factory=bytearray)
    _last_seq: int | None = None

    def feed(self, data: bytes | bytearray | memoryview) -> list[AdcFrameData | CommandFrameData]:
        """Decode ``data`` appended to the pending bytes; return the valid frames, in order.

        Parameters
        ----------
        data : bytes, bytearray or memoryview
            Bytes just read from the link, any chunking (a frame may span several calls).

        Returns
        -------
        list of AdcFrameData or CommandFrameData
            The valid frames of the ``expect`` type these bytes complete, in stream order (the
            rejected ones are counted in :attr:`stats`; an incomplete frame waits for more bytes).
        """
        return list(self._iter_feed(data))

    def _iter_feed(self, data) -> Iterator[AdcFrameData | CommandFrameData]:
        buf = self._buf
        buf += data
        self.stats.bytes_in += len(data)
        st = self.stats
        pos = 0
        n = len(buf)
        while True:
            idx = buf.find(SYNC, pos)
            if idx < 0:
                # keep a trailing first sync byte, it may start the next word
                keep = 1 if n > pos and buf[-1] == SYNC[0] else 0
                st.bytes_skipped += n - keep - pos
                pos = n - keep
                break
            st.bytes_skipped += idx - pos
            pos = idx
            if n - pos < HEADER_SIZE:
                break
            version, ftype, length = buf[pos + 2], buf[pos + 3], buf[pos + 4]
            if version != PROTOCOL_VERSION:
                st.bad_version += 1
                pos += 1
                continue
            if ftype not in (ADC_FRAME, COMMAND_FRAME) or ftype != self.expect:
                st.bad_type += 1
                pos += 1
                continue
            if not _valid_length(ftype, length):
                st.bad_length += 1
                pos += 1
                continue
            end = pos + HEADER_SIZE + length + CRC_SIZE
            if end > n:
                break  # wait for the rest
            body = bytes(buf[pos + 2: end - CRC_SIZE])
            (crc_rx,) = struct.unpack_from("<H", buf, end - CRC_SIZE)
            if crc16_ccitt_false(body) != crc_rx:
                # A sync word inside the frame's span means this frame was cut short
                # and a new one began: a partial frame. Otherwise: corrupt bytes.
                if buf.find(SYNC, pos + 1, end) >= 0:
                    st.partial_frames += 1
                else:
                    st.crc_errors += 1
                pos += 1
                continue
            frame = self._parse(ftype, body[3:])
            if frame is None:
                st.bad_counts += 1
                pos += 1
                continue
            pos = end
            st.frames += 1
            self._track_sequence(frame.sequence)
            yield frame
        del buf[:pos]

    def _parse(self, ftype: int, payload: bytes):
        if ftype == ADC_FRAME:
            flags, seq, ts = _ADC_FIXED.unpack_from(payload, 0)
            nch = (len(payload) - ADC_FIXED) // 2
            counts = struct.unpack_from(f"<{nch}H", payload, ADC_FIXED)
            if any(c > COUNTS_MAX for c in counts):
                return None
            return AdcFrameData(sequence=seq, timestamp_us=ts, counts=counts, flags=flags)
        flags, seq, motor, dist = _CMD.unpack(payload)
        if motor > COUNTS_MAX or dist > COUNTS_MAX:
            return None
        return CommandFrameData(sequence=seq, motor_speed_dac=motor, disturbance_dac=dist, flags=flags)

    def _track_sequence(self, seq: int) -> None:
        last = self._last_seq
        self._last_seq = seq
        if last is None:
            return
        step = (seq - last) % SEQUENCE_MODULUS
        if step == 1:
            return
        if step == 0 or step > SEQUENCE_MODULUS // 2:
            self.stats.sequence_resets += 1
            return
        self.stats.sequence_gaps += 1
        self.stats.frames_lost += step - 1

    def flush(self) -> None:
        """Drop pending bytes (link lost or reopened). A frame begun in them counts as partial."""
        if self._buf.find(SYNC) >= 0:
            self.stats.partial_frames += 1
            self.stats.bytes_skipped += len(self._buf)
        else:
            self.stats.bytes_skipped += len(self._buf)
        self._buf.clear()

    def restart_sequence(self) -> None:
        """Forget the last sequence (after a reconnect: the device may have rebooted)."""
        self._last_seq = None

    @property
    def pending(self) -> int:
        return len(self._buf)
