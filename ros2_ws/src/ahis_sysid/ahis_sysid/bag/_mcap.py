"""MCAP records: a chunked writer with a fast message path, and a record scanner (no rclpy).

Writer: the ``mcap`` library's ``Writer`` (1.6.0, pinned) would do for the
layout, and its public ``flush()`` closes the open chunk, but it builds a record
object per message (about 10–20 µs each here), too slow for one Python thread
to record the rig's streams with a wide margin. :class:`McapWriter` packs each
Message record with one ``struct`` call into the open chunk's buffer and keeps
the message index as plain tuples; every other record (header, schemas, channels, chunk,
message indexes, chunk indexes, statistics, summary offsets, footer) is written
with the ``mcap`` library's own record classes, so the layout is the spec's:

    magic, Header, Schema*, Channel*, (Chunk, MessageIndex*)*, DataEnd,
    summary: Schema*, Channel*, Statistics, ChunkIndex*, SummaryOffset*,
    Footer, magic

Schemas and channels are written in the data section *before* any chunk, so
a file cut short by a kill still declares them. Chunks carry the CRC of their
records and may be compressed (zstd, lz4).

Scanner: :class:`RecordScanner` walks the records of a memory-mapped file
(chunks decompressed) and hands the positions of the wanted channels'
messages to a callback per chunk, so a reader can gather millions of 1 kHz
samples with numpy instead of one Python object per message. A file cut short
is read up to its last complete record (``truncated`` says why it stopped).
"""
from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from typing import BinaryIO, Callable, Optional

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, MessageIndex, Schema, Statistics, SummaryOffset,
)

from ahis_sysid.bag._errors import BagError

MAGIC = b"\x89MCAP0\r\n"
_MESSAGE = struct.Struct("<BQHIQQ")   # opcode, record length, channel id, sequence, log time, publish time
_MESSAGE_FIXED = 2 + 4 + 8 + 8        # body bytes before the message data
_FOOTER_RECORD = 1 + 8 + 20
# plain ints: the scan compares an opcode per record, and IntEnum members are slower to look up
_OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_DATA_END = (
    int(Opcode.FOOTER), int(Opcode.SCHEMA), int(Opcode.CHANNEL), int(Opcode.MESSAGE), int(Opcode.CHUNK),
    int(Opcode.DATA_END))


def _compressor(compression: str) -> Callable[[bytes], bytes] | None:
    if compression == "":
        return None
    if compression == "zstd":
        import zstandard
        return zstandard.compress
    if compression == "lz4":
        import lz4.frame
        return lz4.frame.compress
    raise BagError(f"unsupported chunk compression {compression!r} (none, zstd or lz4)")


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame
        return lz4.frame.decompress(data)
    raise BagError(f"unsupported chunk compression {compression!r}")


class McapWriter:
    """Write an MCAP file; messages go into chunks of about ``chunk_size`` bytes.

    A chunk is written when it is full and when :meth:`close_chunk` is called
    (the caller flushes and fsyncs the stream after it).
    """

    def __init__(self, stream: BinaryIO, chunk_size: int = 256 * 1024, profile: str = "ros2",
                 library: str = "ahis_sysid", compression: str = ""):
        self._out = stream
        self._pos = 0
        self._chunk_size = int(chunk_size)
        self._compression = compression
        self._compress = _compressor(compression)
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk_indices: list[ChunkIndex] = []
        self._counts: dict[int, int] = {}
        self._buf = bytearray()
        self._index: dict[int, list[tuple[int, int]]] = {}
        self._chunk_start = 0
        self._chunk_end = 0
        self._start: Optional[int] = None
        self._end = 0
        self.message_count = 0
        self._write_raw(MAGIC)
        self._write_record(Header(profile=profile, library=library))

    def _write_raw(self, data: bytes) -> None:
        self._out.write(data)
        self._pos += len(data)

    def _write_record(self, record) -> None:
        rb = RecordBuilder()
        record.write(rb)
        self._write_raw(rb.end())

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Write a Schema record; returns its id (1, 2, ...).

        Parameters
        ----------
        name : str
            Schema name (the message type, e.g. ``pkg/msg/Type``).
        encoding : str
            Schema encoding, e.g. ``ros2msg``.
        data : bytes
            The schema text.

        Returns
        -------
        int
            The schema id.
        """
        sid = len(self._schemas) + 1
        schema = Schema(id=sid, name=name, encoding=encoding, data=data)
        self._schemas[sid] = schema
        self._write_record(schema)
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]) -> int:
        """Write a Channel record; returns its id (0, 1, ...).

        Parameters
        ----------
        topic : str
            Topic name.
        message_encoding : str
            Message encoding, e.g. ``cdr``.
        schema_id : int
            Id from :meth:`register_schema` (0: no schema).
        metadata : dict of str to str
            Channel metadata (copied).

        Returns
        -------
        int
            The channel id.
        """
        cid = len(self._channels)
        channel = Channel(id=cid, topic=topic, message_encoding=message_encoding, schema_id=schema_id,
                          metadata=dict(metadata))
        self._channels[cid] = channel
        self._counts[cid] = 0
        self._index[cid] = []
        self._write_record(channel)
        return cid

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0) -> None:
        """Append one Message record to the open chunk; the chunk is written once it reaches ``chunk_size``.

        Parameters
        ----------
        channel_id : int
            Id from :meth:`register_channel`.
        log_time : int
            Log time [ns].
        data : bytes
            The serialized message.
        publish_time : int
            Publish time [ns].
        sequence : int
            Sequence number (stored modulo 2³²).
        """
        buf = self._buf
        if not buf:
            self._chunk_start = log_time
            self._chunk_end = log_time
        self._index[channel_id].append((log_time, len(buf)))
        buf += _MESSAGE.pack(_OP_MESSAGE, _MESSAGE_FIXED + len(data), channel_id, sequence & 0xFFFFFFFF,
                             log_time, publish_time)
        buf += data
        if log_time < self._chunk_start:
            self._chunk_start = log_time
        if log_time > self._chunk_end:
            self._chunk_end = log_time
        self._counts[channel_id] += 1
        self.message_count += 1
        if len(buf) >= self._chunk_size:
            self.close_chunk()

    def close_chunk(self) -> None:
        """Write the open chunk and its message indexes (nothing when it is empty)."""
        if not self._buf:
            return
        data = bytes(self._buf)
        stored = data if self._compress is None else self._compress(data)
        chunk = Chunk(compression=self._compression, data=stored, message_start_time=self._chunk_start,
                      message_end_time=self._chunk_end, uncompressed_crc=zlib.crc32(data),
                      uncompressed_size=len(data))
        start = self._pos
        rb = RecordBuilder()
        chunk.write(rb)
        chunk_length = rb.count
        offsets = {}
        for cid, entries in self._index.items():
            if entries:
                offsets[cid] = start + rb.count
                MessageIndex(channel_id=cid, records=entries).write(rb)
        index_length = rb.count - chunk_length
        self._write_raw(rb.end())
        self._chunk_indices.append(ChunkIndex(
            message_start_time=self._chunk_start, message_end_time=self._chunk_end, chunk_start_offset=start,
            chunk_length=chunk_length, message_index_offsets=offsets, message_index_length=index_length,
            compression=self._compression, compressed_size=len(stored), uncompressed_size=len(data)))
        if self._start is None or self._chunk_start < self._start:
            self._start = self._chunk_start
        self._end = max(self._end, self._chunk_end)
        self._buf = bytearray()
        self._index = {cid: [] for cid in self._channels}

    def finish(self) -> None:
        """Close the open chunk, write DataEnd, the summary and the footer."""
        self.close_chunk()
        self._write_record(DataEnd(data_section_crc=0))
        summary_start = self._pos
        sb = RecordBuilder()
        offsets: list[SummaryOffset] = []

        def group(opcode, records):
            begin = sb.count
            for r in records:
                r.write(sb)
            if sb.count > begin:
                offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + begin,
                                             group_length=sb.count - begin))

        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        group(Opcode.STATISTICS, [Statistics(
            message_count=self.message_count, schema_count=len(self._schemas), channel_count=len(self._channels),
            attachment_count=0, metadata_count=0, chunk_count=len(self._chunk_indices),
            message_start_time=self._start or 0, message_end_time=self._end,
            channel_message_counts=dict(self._counts))])
        group(Opcode.CHUNK_INDEX, self._chunk_indices)
        summary_offset_start = summary_start + sb.count
        for o in offsets:
            o.write(sb)
        summary = sb.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start), crc)
        self._write_raw(summary)
        self._write_record(Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
                                  summary_crc=crc))
        self._write_raw(MAGIC)


# ------------------------------------------------------------------ scanning

@dataclass
class ChannelInfo:
    """A channel of an MCAP file with its schema; ``count``: messages seen of a wanted channel."""

    id: int
    topic: str
    type_name: str
    schema_data: bytes
    schema_encoding: str
    message_encoding: str
    metadata: dict[str, str]
    schema_id: int = 0
    count: int = 0


MessagePositions = list[tuple[int, int, int, int]]
"""(channel id, log time ns, data start, data length) of messages in one buffer."""


def message_header(buffer, data_start: int) -> tuple[int, int]:
    """(sequence, publish time ns) of the Message record whose data starts at ``data_start``.

    Parameters
    ----------
    buffer : bytes-like
        The buffer holding the record (a chunk's records or the file).
    data_start : int
        Offset of the message data in ``buffer``.

    Returns
    -------
    tuple of (int, int)
        The record's sequence number and publish time [ns].
    """
    (sequence,) = struct.unpack_from("<I", buffer, data_start - 20)
    (publish_time,) = struct.unpack_from("<Q", buffer, data_start - 8)
    return sequence, publish_time


def _prefixed_str(buf, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    return bytes(buf[pos + 4:pos + 4 + n]).decode(), pos + 4 + n


@dataclass
class RecordScanner:
    """Walks the records of an MCAP file held in ``buf``; see :meth:`scan`.

    ``wanted_topics``: the channels whose message positions are reported (None: all).
    ``validate_crcs``: check each chunk's CRC (a mismatch ends the readable part).
    """

    buf: object
    wanted_topics: Optional[set[str]] = None
    validate_crcs: bool = False
    wanted_ids: set[int] = field(default_factory=set)
    schemas: dict[int, tuple[str, str, bytes]] = field(default_factory=dict)
    channels: dict[int, ChannelInfo] = field(default_factory=dict)
    truncated: bool = False
    reason: str = ""
    complete: bool = False          # DataEnd reached and the file ends with a footer and the magic
    message_count: int = 0

    def _schema(self, b, p: int) -> None:
        (sid,) = struct.unpack_from("<H", b, p)
        name, p = _prefixed_str(b, p + 2)
        enc, p = _prefixed_str(b, p)
        (n,) = struct.unpack_from("<I", b, p)
        self.schemas[sid] = (name, enc, bytes(b[p + 4:p + 4 + n]))

    def _channel(self, b, p: int) -> None:
        cid, sid = struct.unpack_from("<HH", b, p)
        if cid in self.channels:
            return
        topic, p = _prefixed_str(b, p + 4)
        menc, p = _prefixed_str(b, p)
        (mlen,) = struct.unpack_from("<I", b, p)
        p += 4
        end = p + mlen
        meta = {}
        while p < end:
            k, p = _prefixed_str(b, p)
            v, p = _prefixed_str(b, p)
            meta[k] = v
        name, enc, data = self.schemas.get(sid, ("", "", b""))
        self.channels[cid] = ChannelInfo(cid, topic, name, data, enc, menc, meta, sid)
        if self.wanted_topics is None or topic in self.wanted_topics:
            self.wanted_ids.add(cid)

    def scan(self, on_chunk: Callable[[object, MessagePositions], None]) -> None:
        """``on_chunk(buffer, positions)`` per chunk and per group of messages outside chunks, in file order.

        Stops at DataEnd or the Footer, or at the first record cut short, a chunk that does not
        decompress or (``validate_crcs``) fails its CRC; ``truncated``/``reason``/``complete`` say which.

        Parameters
        ----------
        on_chunk : callable
            Called with the buffer (decompressed chunk records or the file) and the wanted channels'
            message positions in it, (channel id, log time ns, data start, data length).

        Raises
        ------
        BagError
            When the file does not start with the MCAP magic or a chunk's compression is unsupported.
        """
        b = self.buf
        size = len(b)
        if size < 8 or bytes(b[:8]) != MAGIC:
            raise BagError("not an MCAP file (bad magic)")
        pos = 8
        loose: MessagePositions = []
        unpack_rec = struct.Struct("<BQ").unpack_from
        while True:
            if pos + 9 > size:
                self.truncated, self.reason = True, f"file ends at byte {size} inside the data section"
                break
            op, length = unpack_rec(b, pos)
            body = pos + 9
            if body + length > size:
                self.truncated, self.reason = True, f"last record (opcode {op:#x}) cut at byte {size}"
                break
            if op == _OP_SCHEMA:
                self._schema(b, body)
            elif op == _OP_CHANNEL:
                self._channel(b, body)
            elif op == _OP_MESSAGE:
                cid, _seq, log_time = struct.unpack_from("<HIQ", b, body)
                if cid in self.wanted_ids:
                    loose.append((cid, log_time, body + 22, length - 22))
                self.message_count += 1
            elif op == _OP_CHUNK:
                if loose:
                    on_chunk(b, loose)
                    loose = []
                _t0, _t1, usize, crc = struct.unpack_from("<QQQI", b, body)
                comp, p = _prefixed_str(b, body + 28)
                (rlen,) = struct.unpack_from("<Q", b, p)
                try:
                    data = _decompress(comp, bytes(b[p + 8:p + 8 + rlen]), usize)
                except BagError:
                    raise
                except Exception as exc:  # noqa: BLE001 - a corrupt last chunk ends the readable part
                    self.truncated, self.reason = True, f"chunk at byte {pos} does not decompress ({exc})"
                    break
                if self.validate_crcs and crc and zlib.crc32(data) != crc:
                    self.truncated, self.reason = True, f"chunk at byte {pos} fails its CRC"
                    break
                self._chunk_records(data, on_chunk)
            elif op == _OP_DATA_END:
                self.complete = _ends_with_footer(b)
                break
            elif op == _OP_FOOTER:
                self.complete = True
                break
            pos = body + length
        if loose:
            on_chunk(b, loose)

    def _chunk_records(self, data: bytes, on_chunk) -> None:
        size = len(data)
        pos = 0
        unpack_rec = struct.Struct("<BQH").unpack_from
        unpack_time = struct.Struct("<Q").unpack_from
        msgs: MessagePositions = []
        append = msgs.append
        wanted = self.wanted_ids
        count = 0
        unpack_hdr = struct.Struct("<BQ").unpack_from
        last = size - 11
        while pos + 9 <= size:
            if pos <= last:
                op, length, cid = unpack_rec(data, pos)
            else:  # a record of < 2 body bytes at the very end
                (op, length), cid = unpack_hdr(data, pos), -1
            body = pos + 9
            if op == _OP_MESSAGE:
                count += 1
                if cid in wanted:
                    append((cid, unpack_time(data, body + 6)[0], body + 22, length - 22))
            elif op == _OP_SCHEMA:
                self._schema(data, body)
            elif op == _OP_CHANNEL:
                self._channel(data, body)
            pos = body + length
        self.message_count += count
        on_chunk(data, msgs)


def _ends_with_footer(b) -> bool:
    size = len(b)
    if size < 8 + _FOOTER_RECORD + 8 or bytes(b[size - 8:]) != MAGIC:
        return False
    op, length = struct.unpack_from("<BQ", b, size - 8 - _FOOTER_RECORD)
    return op == _OP_FOOTER and length == 20
