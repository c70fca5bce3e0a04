"""A chunked MCAP writer with a fast message path (no rclpy).

The ``mcap`` library's Writer builds a record object per message (about
10–20 µs each here), too slow for a single Python thread to record the rig's
streams with a wide margin. This writer packs each Message record with one
``struct`` call into the open chunk's buffer and keeps the message index as
plain tuples; every other record (header, schemas, channels, chunk, message
indexes, chunk indexes, statistics, summary offsets, footer) is written with
the ``mcap`` library's own record classes, so the layout is the MCAP spec's:

    magic, Header, Schema*, Channel*, (Chunk, MessageIndex*)*, DataEnd,
    summary: Schema*, Channel*, Statistics, ChunkIndex*, SummaryOffset*,
    Footer, magic

Schemas and channels are written in the data section *before* any chunk
(and flushed), so a file cut short by a kill still declares them.
Chunks are uncompressed, with the CRC of their records.
"""
from __future__ import annotations

import struct
import zlib
from typing import BinaryIO

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, MessageIndex, Schema, Statistics, SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
_MESSAGE = struct.Struct("<BQHIQQ")   # opcode, record length, channel id, sequence, log time, publish time
_MESSAGE_FIXED = 2 + 4 + 8 + 8


class ChunkedMcapWriter:
    """Write an MCAP file; messages go into chunks of about ``chunk_size`` bytes."""

    def __init__(self, stream: BinaryIO, chunk_size: int = 256 * 1024,
                 profile: str = "ros2", library: str = "ahis_sysid"):
        self._out = stream
        self._pos = 0
        self._chunk_size = int(chunk_size)
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk_indices: list[ChunkIndex] = []
        self._counts: dict[int, int] = {}
        self._buf = bytearray()
        self._index: dict[int, list[tuple[int, int]]] = {}
        self._chunk_start = 0
        self._chunk_end = 0
        self._start = None
        self._end = 0
        self.message_count = 0
        self._write_raw(MAGIC)
        rb = RecordBuilder()
        Header(profile=profile, library=library).write(rb)
        self._write_raw(rb.end())

    def _write_raw(self, data: bytes) -> None:
        self._out.write(data)
        self._pos += len(data)

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        schema = Schema(id=sid, name=name, encoding=encoding, data=data)
        self._schemas[sid] = schema
        rb = RecordBuilder()
        schema.write(rb)
        self._write_raw(rb.end())
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]) -> int:
        cid = len(self._channels)
        channel = Channel(id=cid, topic=topic, message_encoding=message_encoding, schema_id=schema_id,
                          metadata=dict(metadata))
        self._channels[cid] = channel
        self._counts[cid] = 0
        self._index[cid] = []
        rb = RecordBuilder()
        channel.write(rb)
        self._write_raw(rb.end())
        return cid

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0) -> None:
        buf = self._buf
        if not buf:
            self._chunk_start = log_time
            self._chunk_end = log_time
        self._index[channel_id].append((log_time, len(buf)))
        buf += _MESSAGE.pack(Opcode.MESSAGE, _MESSAGE_FIXED + len(data), channel_id, sequence & 0xFFFFFFFF,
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
        chunk = Chunk(compression="", data=data, message_start_time=self._chunk_start,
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
            compression="", compressed_size=len(data), uncompressed_size=len(data)))
        if self._start is None or self._chunk_start < self._start:
            self._start = self._chunk_start
        self._end = max(self._end, self._chunk_end)
        self._buf = bytearray()
        self._index = {cid: [] for cid in self._channels}

    def finish(self) -> None:
        """Close the open chunk, write DataEnd, the summary and the footer."""
        self.close_chunk()
        rb = RecordBuilder()
        DataEnd(data_section_crc=0).write(rb)
        self._write_raw(rb.end())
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
        fb = RecordBuilder()
        Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc).write(fb)
        self._write_raw(fb.end())
        self._write_raw(MAGIC)
