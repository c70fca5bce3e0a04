"""Fast reading of rosbag2-compatible MCAP bags (profile ros2, ros2msg schemas, CDR messages).

Only what identification needs is decoded: chosen numeric fields of chosen
topics, straight from the CDR bytes. The MCAP records are walked directly
(a memory map of the file; chunks decompressed with zstd/lz4), so a bag of
millions of 1 kHz samples is read in seconds. Field offsets come from the
``ros2msg`` schema text embedded in the bag: the CDR layout (XCDR1, little or
big endian, alignment to the primitive's size counted after the 4-byte
encapsulation header) is walked on the first message of a topic, and every
message with the same length and the same string lengths before the fields
shares those offsets — the ahis_msgs stream messages (AdcFrame, LvdtReading,
MotorSpeedCommand, DisturbanceCommand, ...) have one layout per topic, so their
fields are gathered with numpy in one go. Anything else falls back to a
per-message walk, and messages that need full decoding (the few StepMarkers)
go through ``mcap_ros2``'s dynamic decoder.

A file cut short (recorder killed) is read up to its last complete chunk;
``BagData.truncated`` says so.
"""
from __future__ import annotations

import mmap
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator, Optional

import numpy as np

from ahis_sysid.core.errors import BagError

MCAP_MAGIC = b"\x89MCAP0\r\n"
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_DATA_END, _OP_FOOTER = 0x03, 0x04, 0x05, 0x06, 0x0F, 0x02

PRIMITIVES: dict[str, tuple[str, int]] = {
    "bool": ("?", 1), "byte": ("B", 1), "char": ("B", 1), "int8": ("b", 1), "uint8": ("B", 1),
    "int16": ("h", 2), "uint16": ("H", 2), "int32": ("i", 4), "uint32": ("I", 4),
    "int64": ("q", 8), "uint64": ("Q", 8), "float32": ("f", 4), "float64": ("d", 8),
}
_BUILTIN_TIME = [("int32", "sec", None), ("uint32", "nanosec", None)]


# ---------------------------------------------------------------- ros2msg schema → CDR layout

def parse_ros2msg(root_type: str, text: str) -> dict[str, list[tuple[str, str, Optional[str]]]]:
    """Message definitions in a ros2msg schema: type → [(field type, name, array spec)].

    The root definition comes first; dependencies follow, each after a line of
    ``=`` and ``MSG: pkg/Type`` (rosbag2's layout). Types are normalised to
    ``pkg/Type`` (no ``/msg/``). Constants are skipped.
    """
    defs: dict[str, list[tuple[str, str, Optional[str]]]] = {}
    current = _norm(root_type)
    defs[current] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        if line.startswith("==="):
            continue
        if line.startswith("MSG:"):
            current = _norm(line[4:].strip())
            defs[current] = []
            continue
        parts = line.split()
        if len(parts) < 2 or "=" in parts[1] or (len(parts) > 2 and parts[2].startswith("=")):
            continue  # constant
        ftype, name = parts[0], parts[1]
        arr = None
        m = re.match(r"^(.*?)\[(.*)\]$", ftype)
        if m:
            ftype, arr = m.group(1), m.group(2)
        ftype = re.sub(r"<=\d+$", "", ftype)  # bounded string
        defs[current].append((ftype, name, arr))
    return defs


def _norm(type_name: str) -> str:
    return type_name.replace("/msg/", "/")


def _resolve(ftype: str, owner: str, defs: dict) -> str:
    if ftype in PRIMITIVES or ftype in ("string", "wstring"):
        return ftype
    if ftype == "Header":
        return "std_msgs/Header"
    if "/" not in ftype:
        return f"{owner.split('/')[0]}/{ftype}"
    return _norm(ftype)


def _flatten(type_name: str, defs: dict, prefix: str = "") -> list[tuple[str, str, Optional[str]]]:
    """Leaves (kind, dotted name, array spec) in serialisation order."""
    if type_name in ("builtin_interfaces/Time", "builtin_interfaces/Duration") and type_name not in defs:
        fields = _BUILTIN_TIME
    else:
        try:
            fields = defs[type_name]
        except KeyError:
            raise BagError(f"schema has no definition of {type_name!r}") from None
    out = []
    for ftype, name, arr in fields:
        t = _resolve(ftype, type_name, defs)
        dotted = f"{prefix}{name}"
        if t in PRIMITIVES or t in ("string", "wstring"):
            out.append((t, dotted, arr))
        elif arr is None:
            out.extend(_flatten(t, defs, dotted + "."))
        else:
            out.append(("complex_array", dotted, arr))
    return out


class _Unsupported(Exception):
    pass


def _walk(leaves, data: bytes, targets: set[str]) -> tuple[dict[str, tuple[int, str]], list[int]]:
    """Offsets of the target fields in one CDR message, and the string-length slots passed."""
    little = data[1] == 1 if len(data) > 1 else True
    end = "<" if little else ">"
    pos = 4
    found: dict[str, tuple[int, str]] = {}
    slots: list[int] = []

    def align(n: int) -> int:
        return 4 + ((pos - 4 + n - 1) // n) * n

    for kind, name, arr in leaves:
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
        elif kind in ("string", "wstring"):
            if arr is not None:
                raise _Unsupported(name)
            pos = align(4)
            slots.append(pos)
            (length,) = struct.unpack_from(end + "I", data, pos)
            pos += 4 + length * (1 if kind == "string" else 4)
        else:
            raise _Unsupported(name)
    missing = targets - set(found)
    if missing:
        raise _Unsupported(",".join(sorted(missing)))
    return found, slots


# ---------------------------------------------------------------- records

@dataclass
class ChannelInfo:
    id: int
    topic: str
    type_name: str
    schema_data: bytes
    schema_encoding: str
    message_encoding: str
    metadata: dict[str, str]
    count: int = 0


@dataclass
class TopicSeries:
    """Numeric fields of one topic, in recorded order."""

    topic: str
    type_name: str
    log_time_ns: np.ndarray
    fields: dict[str, np.ndarray]

    def __len__(self) -> int:
        return int(self.log_time_ns.size)


@dataclass
class BagData:
    path: Path
    mcap_path: Path
    channels: dict[str, ChannelInfo]
    message_count: int
    truncated: bool
    series: dict[str, TopicSeries]
    decoded: dict[str, list[tuple[int, Any]]] = field(default_factory=dict)
    truncation_reason: str = ""


def mcap_file_of(bag: str | Path) -> Path:
    """The MCAP file of a bag directory (metadata.yaml's file, else the only ``*.mcap``) or a file."""
    bag = Path(bag)
    if bag.is_file():
        return bag
    if not bag.is_dir():
        raise BagError(f"{bag}: no such bag (a bag directory with metadata.yaml and <name>_0.mcap, or an .mcap file)")
    meta = bag / "metadata.yaml"
    if meta.is_file():
        try:
            import yaml
            info = yaml.safe_load(meta.read_text()) or {}
            files = info.get("rosbag2_bagfile_information", {}).get("relative_file_paths") or []
            for rel in files:
                if (bag / rel).is_file():
                    return bag / rel
        except Exception:  # noqa: BLE001 - a broken metadata.yaml: fall back to the files present
            pass
    files = sorted(bag.glob("*.mcap"))
    if not files:
        raise BagError(f"{bag}: no .mcap file in the bag directory")
    if len(files) > 1:
        raise BagError(f"{bag}: several .mcap files ({', '.join(f.name for f in files)}); split bags are not supported")
    return files[0]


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


def _prefixed_str(buf, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    return bytes(buf[pos + 4:pos + 4 + n]).decode(), pos + 4 + n


class _Scanner:
    """Walks the MCAP records; calls back on each message of the wanted channels."""

    def __init__(self, buf, wanted_topics: Optional[set[str]] = None) -> None:
        self.buf = buf
        self.wanted_topics = wanted_topics
        self.wanted_ids: set[int] = set()
        self.schemas: dict[int, tuple[str, str, bytes]] = {}
        self.channels: dict[int, ChannelInfo] = {}
        self.truncated = False
        self.reason = ""
        self.message_count = 0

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
        self.channels[cid] = ChannelInfo(cid, topic, name, data, enc, menc, meta)
        if self.wanted_topics is None or topic in self.wanted_topics:
            self.wanted_ids.add(cid)

    def scan(self, on_chunk) -> None:
        """``on_chunk(buffer, [(channel_id, log_time, data_start, data_len)])`` per chunk / loose group."""
        b = self.buf
        size = len(b)
        if size < 8 or bytes(b[:8]) != MCAP_MAGIC:
            raise BagError("not an MCAP file (bad magic)")
        pos = 8
        loose: list[tuple[int, int, int, int]] = []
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
                _t0, _t1, usize, _crc = struct.unpack_from("<QQQI", b, body)
                comp, p = _prefixed_str(b, body + 28)
                (rlen,) = struct.unpack_from("<Q", b, p)
                try:
                    data = _decompress(comp, bytes(b[p + 8:p + 8 + rlen]), usize)
                except BagError:
                    raise
                except Exception as exc:  # noqa: BLE001 - a corrupt last chunk ends the readable part
                    self.truncated, self.reason = True, f"chunk at byte {pos} does not decompress ({exc})"
                    break
                self._chunk_records(data, on_chunk)
            elif op in (_OP_DATA_END, _OP_FOOTER):
                break
            pos = body + length
        if loose:
            on_chunk(b, loose)

    def _chunk_records(self, data: bytes, on_chunk) -> None:
        size = len(data)
        pos = 0
        unpack_rec = struct.Struct("<BQH").unpack_from
        unpack_time = struct.Struct("<Q").unpack_from
        msgs: list[tuple[int, int, int, int]] = []
        append = msgs.append
        wanted = self.wanted_ids
        count = 0
        data = data + b"\0\0"   # so the 11-byte read at the last record never runs off the end
        while pos + 9 <= size:
            op, length, cid = unpack_rec(data, pos)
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


@dataclass
class _Gather:
    """Per wanted channel: message positions, grouped by chunk buffer."""

    channel: ChannelInfo
    fields: list[str]
    decode: bool
    log_times: list[int] = field(default_factory=list)
    parts: list[tuple[Any, np.ndarray, np.ndarray]] = field(default_factory=list)  # (buffer, starts, lengths)


class BagScan:
    """One pass over a bag that kept the positions of the chosen topics' messages.

    Fields are extracted (:meth:`series`) and messages decoded (:meth:`decoded`) afterwards,
    so a caller can pick fields once it knows the topics' types — still one pass over the file.
    """

    def __init__(self, bag: str | Path, topics: Iterable[str]) -> None:
        self.bag = Path(bag)
        self.mcap_path = mcap_file_of(bag)
        wanted = set(topics)
        with open(self.mcap_path, "rb") as fh:
            try:
                self._buf = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
            except ValueError:
                raise BagError(f"{self.mcap_path}: empty file") from None
        scanner = _Scanner(self._buf, wanted)
        gathers: dict[int, _Gather] = {}

        def on_chunk(buffer, msgs) -> None:
            if not msgs:
                return
            arr = np.array(msgs, dtype=np.int64)
            for cid in np.unique(arr[:, 0]):
                cid = int(cid)
                rows = arr[arr[:, 0] == cid]
                ch = scanner.channels[cid]
                ch.count += rows.shape[0]
                g = gathers.get(cid)
                if g is None:
                    g = gathers[cid] = _Gather(ch, [], False)
                g.log_times.append(rows[:, 1])
                g.parts.append((buffer, rows[:, 2], rows[:, 3]))

        scanner.scan(on_chunk)
        self.channels = {c.topic: c for c in scanner.channels.values()}
        self.message_count = scanner.message_count
        self.truncated = scanner.truncated
        self.truncation_reason = scanner.reason
        self._gathers = {g.channel.topic: g for g in gathers.values()}

    def _channel(self, topic: str) -> ChannelInfo:
        try:
            return self.channels[topic]
        except KeyError:
            known = ", ".join(sorted(self.channels)) or "none"
            raise BagError(f"{self.bag}: no topic {topic!r} in the bag (topics: {known})") from None

    def series(self, topic: str, fields: Iterable[str]) -> TopicSeries:
        """Numeric fields of a topic (BagError naming the topic or field when absent)."""
        ch = self._channel(topic)
        flds = list(dict.fromkeys(fields))
        g = self._gathers.get(topic)
        if g is None:
            _check_fields(ch, flds, str(self.bag))
            return TopicSeries(topic, ch.type_name, np.zeros(0, np.int64), {f: np.zeros(0) for f in flds})
        return _extract(_Gather(ch, flds, False, g.log_times, g.parts), str(self.bag))

    def decoded(self, topic: str) -> list[tuple[int, Any]]:
        """(log time, message) of every message of a topic, fully decoded; [] if absent."""
        g = self._gathers.get(topic)
        return [] if g is None else _decode_all(g)


def read_bag(bag: str | Path, fields: dict[str, Iterable[str]], decode: Iterable[str] = (),
             count_topics: Optional[Iterable[str]] = None) -> BagData:
    """Read the named numeric fields of the named topics (and fully decode the ``decode`` topics).

    Parameters
    ----------
    bag : bag directory or .mcap file
    fields : topic → field names (dotted for nested, e.g. ``header.stamp.sec``)
    decode : topics whose messages are fully decoded with mcap_ros2 (few, e.g. step markers);
        an absent one gives an empty list
    count_topics : further topics whose messages are counted (``ChannelInfo.count``); the
        counts of other topics stay 0 (not needed, so not walked)

    Raises
    ------
    BagError naming the bag and the topic/field (with the ones that exist) when absent.
    """
    decode = list(decode)
    scan = BagScan(bag, set(fields) | set(decode) | set(count_topics or ()))
    result = BagData(Path(bag), scan.mcap_path, scan.channels, scan.message_count, scan.truncated, {}, {},
                     scan.truncation_reason)
    for topic, flds in fields.items():
        result.series[topic] = scan.series(topic, flds)
    for topic in decode:
        result.decoded[topic] = scan.decoded(topic)
    return result


def _leaves_of(ch: ChannelInfo, bag: str):
    if ch.schema_encoding != "ros2msg":
        raise BagError(f"{bag}: topic {ch.topic} has schema encoding {ch.schema_encoding!r}, expected ros2msg")
    defs = parse_ros2msg(ch.type_name, ch.schema_data.decode())
    return _flatten(_norm(ch.type_name), defs)


def _check_fields(ch: ChannelInfo, flds: list[str], bag: str):
    leaves = _leaves_of(ch, bag)
    numeric = {name: kind for kind, name, arr in leaves if kind in PRIMITIVES and arr is None}
    for f in flds:
        if f not in numeric:
            raise BagError(f"{bag}: topic {ch.topic} ({ch.type_name}) has no numeric field {f!r} "
                           f"(fields: {', '.join(numeric)})")
    return leaves


def _extract(g: _Gather, bag: str) -> TopicSeries:
    ch = g.channel
    leaves = _check_fields(ch, g.fields, bag)
    targets = set(g.fields)
    log_time = np.concatenate(g.log_times) if g.log_times else np.zeros(0, np.int64)
    total = int(log_time.size)
    kinds = {name: kind for kind, name, arr in leaves if kind in PRIMITIVES and arr is None}
    out = {f: np.empty(total, dtype=np.dtype(PRIMITIVES[kinds[f]][0])) for f in g.fields}
    base = 0
    for buffer, starts, lengths in g.parts:
        n = starts.size
        view = np.frombuffer(buffer, dtype=np.uint8)
        first = bytes(buffer[int(starts[0]):int(starts[0] + lengths[0])])
        try:
            offsets, slots = _walk(leaves, first, targets)
        except _Unsupported:
            offsets, slots = None, []
        except struct.error:
            raise BagError(f"{bag}: a {ch.topic} message is shorter than its schema says") from None
        if offsets is not None:
            same = lengths == lengths[0]
            width = int(lengths[0])
            if np.all(same):
                rows = view[starts[:, None] + np.arange(width)]   # one gather: (n, width) bytes
                for s_ in slots:
                    same &= np.all(rows[:, s_:s_ + 4] == np.frombuffer(first[s_:s_ + 4], np.uint8), axis=1)
                idx = np.flatnonzero(same)
                for f, (off, code) in offsets.items():
                    size = struct.calcsize(code)
                    out[f][base + idx] = np.ascontiguousarray(rows[idx, off:off + size]).view(np.dtype(code)).ravel()
            else:
                for s_ in slots:
                    key = np.frombuffer(first[s_:s_ + 4], np.uint8)
                    same &= np.all(view[starts[:, None] + s_ + np.arange(4)] == key, axis=1)
                idx = np.flatnonzero(same)
                for f, (off, code) in offsets.items():
                    size = struct.calcsize(code)
                    raw = view[starts[idx, None] + off + np.arange(size)]
                    out[f][base + idx] = raw.view(np.dtype(code)).ravel()
            rest = np.flatnonzero(~same)
        else:
            rest = np.arange(n)
        for i in rest:  # odd layouts: walk each message
            data = bytes(buffer[int(starts[i]):int(starts[i] + lengths[i])])
            try:
                offs, _ = _walk(leaves, data, targets)
            except _Unsupported:
                return _extract_decoding(g, bag)
            for f, (off, code) in offs.items():
                out[f][base + i] = struct.unpack_from(code, data, off)[0]
        base += n
    return TopicSeries(ch.topic, ch.type_name, log_time, out)


def _decoder_for(ch: ChannelInfo):
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory
    schema = Schema(id=0, name=ch.type_name, encoding=ch.schema_encoding, data=ch.schema_data)
    dec = DecoderFactory().decoder_for(ch.message_encoding, schema)
    if dec is None:
        raise BagError(f"cannot decode topic {ch.topic}: encoding {ch.message_encoding!r}")
    return dec


def _decode_all(g: _Gather) -> list[tuple[int, Any]]:
    dec = _decoder_for(g.channel)
    out = []
    for (buffer, starts, lengths), times in zip(g.parts, g.log_times):
        for s, n, t in zip(starts, lengths, times):
            out.append((int(t), dec(bytes(buffer[int(s):int(s + n)]))))
    return out


def _extract_decoding(g: _Gather, bag: str) -> TopicSeries:
    """Slow path: decode every message with mcap_ros2 and read the fields from the objects."""
    msgs = _decode_all(g)
    out = {}
    for f in g.fields:
        vals = []
        for _t, m in msgs:
            v = m
            for part in f.split("."):
                v = getattr(v, part)
            vals.append(v)
        out[f] = np.asarray(vals)
    log_time = np.array([t for t, _m in msgs], dtype=np.int64)
    return TopicSeries(g.channel.topic, g.channel.type_name, log_time, out)


def iter_raw_messages(bag: str | Path, topics: Optional[Iterable[str]] = None
                      ) -> Iterator[tuple[ChannelInfo, int, bytes]]:
    """(channel, log_time_ns, CDR bytes) of every message in file order (for replay).

    Stops quietly at the end of a truncated file.
    """
    mcap_path = mcap_file_of(bag)
    wanted = None if topics is None else set(topics)
    with open(mcap_path, "rb") as fh:
        buf = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
    try:
        scanner = _Scanner(buf, None if wanted is None else set(wanted))
        batches: list[tuple[ChannelInfo, int, bytes]] = []

        def on_chunk(buffer, msgs):
            for cid, t, s, n in msgs:
                ch = scanner.channels.get(cid)
                if ch is not None and (wanted is None or ch.topic in wanted):
                    batches.append((ch, t, bytes(buffer[s:s + n])))

        scanner.scan(on_chunk)
    finally:
        buf.close()
    batches.sort(key=lambda m: m[1])
    yield from batches


def bag_topics(bag: str | Path) -> dict[str, ChannelInfo]:
    """Topics of a bag with their types and message counts (reads the whole file)."""
    mcap_path = mcap_file_of(bag)
    with open(mcap_path, "rb") as fh:
        buf = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
    try:
        scanner = _Scanner(buf, None)

        def on_chunk(_buffer, msgs):
            for m in msgs:
                scanner.channels[m[0]].count += 1

        scanner.scan(on_chunk)
        return {c.topic: c for c in scanner.channels.values()}
    finally:
        buf.close()


__all__ = ["BagData", "ChannelInfo", "TopicSeries", "read_bag", "iter_raw_messages", "bag_topics",
           "mcap_file_of", "parse_ros2msg"]
