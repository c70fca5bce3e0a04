"""Reading rosbag2-compatible MCAP bags: numeric series by topic, messages in log-time order, step markers.

:class:`BagReader` makes one pass over the file (memory-mapped, chunks
decompressed) and keeps where the wanted topics' messages are. Then:

- :meth:`BagReader.series` (the fast path for the 1 kHz streams): chosen
  numeric fields straight from the CDR bytes. Field offsets come from the
  ``ros2msg`` schema in the bag (:class:`MessageLayout`), found on the first
  message of a chunk; every message of that chunk with the same length and the
  same string/sequence lengths before the fields shares them — the ahis_msgs
  stream messages have one layout per topic, so a field is gathered with one
  numpy indexing. Other messages are walked one by one, and a layout the walk
  cannot pass falls back to full decoding;
- :meth:`BagReader.messages`: (channel, log time, CDR bytes or the message
  decoded by ``mcap_ros2``'s dynamic decoder) in log-time order;
- :meth:`BagReader.step_markers`: the StepMarkers as :class:`StepMarker`.

A file cut short (recorder killed) is read up to its last complete chunk;
``BagReader.truncated`` says so and why.
"""
from __future__ import annotations

import mmap
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator, Optional

import numpy as np

from ahis_common.topics import topic as _topic
from ahis_sysid.bag._errors import BagError
from ahis_sysid.bag._mcap import ChannelInfo, RecordScanner
from ahis_sysid.bag._msgdef import PRIMITIVES, MessageLayout, UnsupportedLayout

STEP_MARKER_TOPIC = _topic("step_marker").name
"""Where the sweep manager publishes the StepMarkers (``ahis_common.topics``, key ``step_marker``)."""


@dataclass
class TopicSeries:
    """Numeric fields of one topic, in recorded order."""

    topic: str
    type_name: str
    log_time_ns: np.ndarray
    fields: dict[str, np.ndarray]

    def __len__(self) -> int:
        return int(self.log_time_ns.size)

    def stamps_ns(self) -> np.ndarray:
        """Header stamps of the series, read with ``header.stamp.sec`` and ``header.stamp.nanosec``.

        Returns
        -------
        numpy.ndarray
            int64 stamps [ns], one per message (KeyError when those two fields were not read).
        """
        return (self.fields["header.stamp.sec"].astype(np.int64) * 1_000_000_000
                + self.fields["header.stamp.nanosec"].astype(np.int64))


@dataclass(frozen=True)
class StepMarker:
    """One ``ahis_msgs/StepMarker``: a recorded window and its excitation (times in ns)."""

    run_name: str
    kind: str                     # stepped_sine | multisine | drop_test
    channel: str                  # disturbance | motor_speed
    step_index: int
    frequency_hz: float
    amplitude: float              # N·m (disturbance) or rad/s (motor speed)
    periods: int
    window_start_ns: int          # first sample of the window (inclusive)
    window_end_ns: int            # exclusive
    first_sequence: int
    sample_count: int
    controller_mode: str
    frequencies_hz: tuple[float, ...]
    log_time_ns: int = 0          # when it was recorded

    @classmethod
    def from_message(cls, msg: Any, log_time_ns: int = 0) -> "StepMarker":
        """A StepMarker from a decoded ``ahis_msgs/StepMarker`` message.

        Parameters
        ----------
        msg : Any
            The decoded message (attribute access; window stamps as sec/nanosec).
        log_time_ns : int
            When it was recorded [ns].

        Returns
        -------
        StepMarker
            The marker, window times in ns.
        """
        return cls(run_name=str(msg.run_name), kind=str(msg.kind), channel=str(msg.channel),
                   step_index=int(msg.step_index), frequency_hz=float(msg.frequency_hz),
                   amplitude=float(msg.amplitude), periods=int(msg.periods),
                   window_start_ns=_time_ns(msg.window_start), window_end_ns=_time_ns(msg.window_end),
                   first_sequence=int(msg.first_sequence), sample_count=int(msg.sample_count),
                   controller_mode=str(msg.controller_mode),
                   frequencies_hz=tuple(float(f) for f in msg.frequencies_hz), log_time_ns=int(log_time_ns))

    def as_message_dict(self) -> dict[str, Any]:
        """The message's fields as a nested dict (for an encoder); header stamp = ``log_time_ns``.

        Returns
        -------
        dict
            Field name → value; times as ``{"sec", "nanosec"}`` dicts.
        """
        return {"header": {"stamp": _time(self.log_time_ns), "frame_id": ""}, "run_name": self.run_name,
                "kind": self.kind, "channel": self.channel, "step_index": self.step_index,
                "frequency_hz": self.frequency_hz, "amplitude": self.amplitude, "periods": self.periods,
                "window_start": _time(self.window_start_ns), "window_end": _time(self.window_end_ns),
                "first_sequence": self.first_sequence, "sample_count": self.sample_count,
                "controller_mode": self.controller_mode, "frequencies_hz": list(self.frequencies_hz)}


def _time_ns(t: Any) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def _time(ns: int) -> dict[str, int]:
    return {"sec": int(ns // 1_000_000_000), "nanosec": int(ns % 1_000_000_000)}


def mcap_file_of(bag: str | Path) -> Path:
    """The MCAP file of a bag directory (metadata.yaml's file, else the only ``*.mcap``) or a file.

    Parameters
    ----------
    bag : str or pathlib.Path
        A bag directory or an .mcap file.

    Returns
    -------
    pathlib.Path
        The MCAP file.

    Raises
    ------
    BagError
        When the path does not exist, the directory holds no .mcap file or several.
    """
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


def open_mcap(path: Path):
    """A read-only memory map of an MCAP file.

    Parameters
    ----------
    path : pathlib.Path
        The file.

    Returns
    -------
    mmap.mmap
        The whole file, read-only.

    Raises
    ------
    BagError
        When the file is empty.
    """
    with open(path, "rb") as fh:
        try:
            return mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
        except ValueError:
            raise BagError(f"{path}: empty file") from None


@dataclass
class _Positions:
    """Where one channel's messages are: per chunk buffer, their log times, starts and lengths."""

    log_times: list[np.ndarray]
    parts: list[tuple[Any, np.ndarray, np.ndarray]]   # (buffer, starts, lengths)
    part_numbers: list[int]                           # file order of the parts


class BagReader:
    """One pass over a bag that kept where the chosen topics' messages are.

    Parameters
    ----------
    bag : bag directory (metadata.yaml + ``<name>_0.mcap``) or an .mcap file
    topics : the topics to keep (None: all). ``channels`` lists every topic of the
        file; ``ChannelInfo.count`` is counted for the kept ones only.

    Fields are extracted (:meth:`series`) and messages decoded (:meth:`messages`)
    afterwards, so a caller can pick fields once it knows the topics' types — still
    one pass over the file. Use as a context manager (or call :meth:`close`) to
    release the memory map.
    """

    def __init__(self, bag: str | Path, topics: Optional[Iterable[str]] = None) -> None:
        self.path = Path(bag)
        self.mcap_path = mcap_file_of(bag)
        self._buf = open_mcap(self.mcap_path)
        scanner = RecordScanner(self._buf, None if topics is None else set(topics))
        kept: dict[int, _Positions] = {}
        part_number = 0

        def on_chunk(buffer, msgs) -> None:
            nonlocal part_number
            if not msgs:
                return
            part_number += 1
            arr = np.array(msgs, dtype=np.int64)
            for cid in np.unique(arr[:, 0]):
                cid = int(cid)
                rows = arr[arr[:, 0] == cid]
                scanner.channels[cid].count += rows.shape[0]
                p = kept.get(cid)
                if p is None:
                    p = kept[cid] = _Positions([], [], [])
                p.log_times.append(rows[:, 1])
                p.parts.append((buffer, rows[:, 2], rows[:, 3]))
                p.part_numbers.append(part_number)

        scanner.scan(on_chunk)
        self.channels: dict[str, ChannelInfo] = {c.topic: c for c in scanner.channels.values()}
        self.message_count = scanner.message_count
        self.truncated = scanner.truncated
        self.truncation_reason = scanner.reason
        self._kept = {scanner.channels[cid].topic: p for cid, p in kept.items()}
        self._layouts: dict[str, MessageLayout] = {}

    def close(self) -> None:
        """Release the memory map (left to the garbage collector while an array still views it)."""
        try:
            self._buf.close()
        except BufferError:  # an array still views a message outside chunks: the map goes with it
            pass

    def __enter__(self) -> "BagReader":
        return self

    def __exit__(self, *_exc) -> None:
        self.close()

    def channel(self, topic: str) -> ChannelInfo:
        """The channel of a topic (BagError listing the bag's topics when absent).

        Parameters
        ----------
        topic : str
            Any topic of the file, kept or not (``channels`` lists them all).

        Returns
        -------
        ChannelInfo
            The topic's channel and schema.
        """
        try:
            return self.channels[topic]
        except KeyError:
            known = ", ".join(sorted(self.channels)) or "none"
            raise BagError(f"{self.path}: no topic {topic!r} in the bag (topics: {known})") from None

    def layout(self, topic: str) -> MessageLayout:
        """The CDR layout of a topic's messages, from the schema in the bag.

        Parameters
        ----------
        topic : str
            Topic name (cached per topic).

        Returns
        -------
        MessageLayout
            The layout.

        Raises
        ------
        BagError
            When the topic is absent or its schema encoding is not ``ros2msg``.
        """
        layout = self._layouts.get(topic)
        if layout is None:
            ch = self.channel(topic)
            if ch.schema_encoding != "ros2msg":
                raise BagError(f"{self.path}: topic {ch.topic} has schema encoding {ch.schema_encoding!r}, "
                               "expected ros2msg")
            layout = self._layouts[topic] = MessageLayout(ch.type_name, ch.schema_data.decode())
        return layout

    def numeric_fields(self, topic: str) -> list[str]:
        """Dotted names of a topic's scalar numeric fields, in message order.

        Parameters
        ----------
        topic : str
            Topic whose layout (:meth:`layout`) is listed; it need not be kept.

        Returns
        -------
        list of str
            E.g. ``["header.stamp.sec", "header.stamp.nanosec", "sequence", ...]``.
        """
        return list(self.layout(topic).numeric)

    def series(self, topic: str, fields: Iterable[str]) -> TopicSeries:
        """Numeric fields of a kept topic (BagError naming the topic or field when absent).

        Parameters
        ----------
        topic : str
            Topic to extract; one in the file but not kept gives empty arrays.
        fields : iterable of str
            Dotted names of scalar numeric fields (duplicates ignored).

        Returns
        -------
        TopicSeries
            Log times [ns] and one (N,) array per field, in the field's own dtype, in recorded order;
            empty arrays when the topic was not kept or has no messages.
        """
        ch = self.channel(topic)
        flds = list(dict.fromkeys(fields))
        layout = self.layout(topic)
        for f in flds:
            if f not in layout.numeric:
                raise BagError(f"{self.path}: topic {ch.topic} ({ch.type_name}) has no numeric field {f!r} "
                               f"(fields: {', '.join(layout.numeric)})")
        p = self._kept.get(topic)
        if p is None:
            return TopicSeries(topic, ch.type_name, np.zeros(0, np.int64), {f: np.zeros(0) for f in flds})
        return _extract(ch, layout, flds, p, str(self.path))

    def publish_times(self, topic: str) -> np.ndarray:
        """Publish times of a kept topic's messages (the recorder writes the DDS source timestamp).

        Parameters
        ----------
        topic : str
            Topic in the file (BagError otherwise); one not kept gives an empty array.

        Returns
        -------
        numpy.ndarray
            int64 publish times [ns], one per message, in the order :meth:`series` gives them.
        """
        self.channel(topic)
        p = self._kept.get(topic)
        if p is None:
            return np.zeros(0, np.int64)
        # the MCAP Message record ends its fixed part with the u64 publish time, just before the data
        parts = [np.ascontiguousarray(np.frombuffer(buffer, np.uint8)[(starts - 8)[:, None] + np.arange(8)])
                 .view("<u8").ravel() for buffer, starts, _lengths in p.parts]
        return np.concatenate(parts).astype(np.int64)

    def messages(self, topics: Optional[Iterable[str]] = None, *, decode: bool = False
                 ) -> Iterator[tuple[ChannelInfo, int, Any]]:
        """(channel, log time ns, CDR bytes — or the decoded message with ``decode``) in log-time order.

        ``topics``: a subset of the kept topics (default: all kept); messages of equal log time
        come in file order.

        Parameters
        ----------
        topics : iterable of str, optional
            Topics to return; ones not kept are left out.
        decode : bool
            Decode each message with ``mcap_ros2``'s dynamic decoder instead of returning its bytes.

        Yields
        ------
        tuple of (ChannelInfo, int, Any)
            The channel, the log time [ns] and the CDR bytes or decoded message.
        """
        names = list(self._kept) if topics is None else [t for t in topics if t in self._kept]
        rows = []   # (log time, part number, start, length, buffer id, topic index)
        buffers: list[Any] = []
        for ti, name in enumerate(names):
            p = self._kept[name]
            for times, (buffer, starts, lengths), number in zip(p.log_times, p.parts, p.part_numbers):
                buffers.append(buffer)
                n = starts.size
                rows.append(np.stack([times, np.full(n, number), starts, lengths,
                                      np.full(n, len(buffers) - 1), np.full(n, ti)], axis=1))
        if not rows:
            return
        table = np.concatenate(rows)
        table = table[np.lexsort((table[:, 2], table[:, 1], table[:, 0]))]
        channels = [self.channels[n] for n in names]
        decoders = [_decoder_for(ch) for ch in channels] if decode else None
        for log_time, _number, start, length, bi, ti in table.tolist():
            data = bytes(buffers[bi][start:start + length])
            yield channels[ti], log_time, (decoders[ti](data) if decoders else data)

    def step_markers(self, topic: str = STEP_MARKER_TOPIC) -> list[StepMarker]:
        """The StepMarkers of a kept topic in recorded order ([] if the bag has none).

        Parameters
        ----------
        topic : str
            The step-marker topic.

        Returns
        -------
        list of StepMarker
            In log-time order.
        """
        if topic not in self._kept:
            return []
        return [StepMarker.from_message(m, t) for _ch, t, m in self.messages([topic], decode=True)]


def read_step_markers(bag: str | Path, topic: str = STEP_MARKER_TOPIC) -> list[StepMarker]:
    """The StepMarkers of a bag in recorded order (``BagReader(bag, [topic]).step_markers()``).

    Parameters
    ----------
    bag : str or pathlib.Path
        A bag directory or an .mcap file.
    topic : str
        The step-marker topic.

    Returns
    -------
    list of StepMarker
        In log-time order ([] if the bag has none).
    """
    with BagReader(bag, [topic]) as reader:
        return reader.step_markers(topic)


def _extract(ch: ChannelInfo, layout: MessageLayout, flds: list[str], p: _Positions, bag: str) -> TopicSeries:
    targets = set(flds)
    log_time = np.concatenate(p.log_times) if p.log_times else np.zeros(0, np.int64)
    total = int(log_time.size)
    out = {f: np.empty(total, dtype=np.dtype(PRIMITIVES[layout.numeric[f]][0])) for f in flds}
    base = 0
    for buffer, starts, lengths in p.parts:
        n = starts.size
        view = np.frombuffer(buffer, dtype=np.uint8)
        first = bytes(buffer[int(starts[0]):int(starts[0] + lengths[0])])
        try:
            offsets, slots = layout.offsets(first, targets)
        except UnsupportedLayout:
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
                offs, _ = layout.offsets(data, targets)
            except UnsupportedLayout:
                return _extract_decoding(ch, flds, p)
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


def _extract_decoding(ch: ChannelInfo, flds: list[str], p: _Positions) -> TopicSeries:
    """Slow path: decode every message with mcap_ros2 and read the fields from the objects."""
    dec = _decoder_for(ch)
    msgs = []
    for (buffer, starts, lengths), times in zip(p.parts, p.log_times):
        for s, n, t in zip(starts, lengths, times):
            msgs.append((int(t), dec(bytes(buffer[int(s):int(s + n)]))))
    out = {}
    for f in flds:
        vals = []
        for _t, m in msgs:
            v = m
            for part in f.split("."):
                v = getattr(v, part)
            vals.append(v)
        out[f] = np.asarray(vals)
    log_time = np.array([t for t, _m in msgs], dtype=np.int64)
    return TopicSeries(ch.topic, ch.type_name, log_time, out)
