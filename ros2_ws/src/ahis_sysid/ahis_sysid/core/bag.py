"""rosbag2-compatible MCAP bags: writing, metadata, reading and repair (no rclpy).

rosbag2 is not installable on these machines (shared ROS_FROM_PYPI.md), so the
project writes bags in rosbag2's own layout and the reader tools
(``rosbags``, ``mcap``, ``ros2 bag`` on a full install) open them:

- a bag directory ``<name>/`` holding ``<name>_0.mcap`` and ``metadata.yaml``
  (rosbag2 version 9: per-topic message counts, durations in nanoseconds,
  ``offered_qos_profiles`` as a list of named policies, ``type_description_hash``);
- the MCAP file has profile ``ros2``; one schema per message type with encoding
  ``ros2msg`` whose data is the root ``.msg`` text followed by every dependency
  once, each after a line of 80 ``=`` and ``MSG: pkg/Type``; message encoding
  ``cdr`` (the serialized bytes exactly as received); channel metadata
  ``offered_qos_profiles`` (YAML text) and ``topic_type_hash`` (RIHS01);
- messages are grouped in chunks that are written to disk whole (and flushed)
  as they close, so a killed writer leaves a file whose every complete chunk is
  readable: :func:`repair` rewrites such a file with a proper summary and
  footer and rebuilds ``metadata.yaml``.

The type description hash (RIHS01, REP 2011) is read from the interface's
``share/<pkg>/msg/<Type>.json`` that rosidl generates at build time (the same
hash the typesupport reports), so the hash in the bag is the installed one.
"""
from __future__ import annotations

import io
import json
import os
import re
import shutil
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping, Sequence

import yaml

from ahis_common.topics import QosSpec

DELIMITER = "=" * 80
METADATA_FILE = "metadata.yaml"
ROSBAG2_VERSION = 9
ROS_DISTRO = "jazzy"
PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})
_NAME_RE = re.compile(r"^[A-Za-z0-9_.\-]+$")


class BagError(Exception):
    """A bag cannot be written, read or repaired; the text says what to do."""


class BagExistsError(BagError):
    """The bag directory already exists (bags are never overwritten)."""


# --------------------------------------------------------------- interfaces

def ament_prefixes(prefixes: Sequence[str | Path] | None = None) -> list[Path]:
    """Install prefixes searched for ``share/<pkg>/msg`` (default: AMENT_PREFIX_PATH)."""
    if prefixes is None:
        prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return [Path(p) for p in prefixes]


def _split_type(type_name: str) -> tuple[str, str]:
    """'pkg/msg/Type' or 'pkg/Type' -> ('pkg', 'Type')."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise BagError(f"not a message type name: {type_name!r} (expected pkg/msg/Type)")


def interface_file(type_name: str, suffix: str, prefixes: Sequence[str | Path] | None = None) -> Path:
    """The installed ``share/<pkg>/msg/<Type><suffix>`` of a message type."""
    pkg, name = _split_type(type_name)
    searched = ament_prefixes(prefixes)
    for prefix in searched:
        path = prefix / "share" / pkg / "msg" / f"{name}{suffix}"
        if path.is_file():
            return path
    raise BagError(f"no {name}{suffix} of package {pkg} under share/{pkg}/msg in any of "
                   f"{[str(p) for p in searched]} (is the package built and AMENT_PREFIX_PATH set? bin/env.sh)")


def _field_types(msg_text: str, own_pkg: str) -> list[str]:
    """'pkg/Type' of every non-primitive field of a .msg text, in order of appearance."""
    out: list[str] = []
    for raw in msg_text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        if len(tokens) < 2:
            continue
        ftype = tokens[0]
        if "=" in line:  # a constant (primitive types only); defaults carry no '='
            continue
        ftype = re.sub(r"\[.*\]$", "", ftype)           # arrays
        ftype = re.sub(r"<=\d+$", "", ftype)             # bounded strings
        if ftype in PRIMITIVES:
            continue
        if ftype == "Header":
            ftype = "std_msgs/Header"
        if "/" not in ftype:
            ftype = f"{own_pkg}/{ftype}"
        pkg, name = _split_type(ftype)
        out.append(f"{pkg}/{name}")
    return out


def message_definition(type_name: str, prefixes: Sequence[str | Path] | None = None) -> str:
    """The ``ros2msg`` schema text of a type, as rosbag2 writes it.

    The root ``.msg`` text, then each dependency (depth-first, each once) after
    a line of 80 ``=`` and ``MSG: pkg/Type``.
    """
    pkg, _name = _split_type(type_name)
    root = interface_file(type_name, ".msg", prefixes).read_text()
    parts = [root.rstrip("\n")]
    seen: set[str] = set()

    def visit(text: str, own_pkg: str) -> None:
        for dep in _field_types(text, own_pkg):
            if dep in seen:
                continue
            seen.add(dep)
            dep_text = interface_file(dep, ".msg", prefixes).read_text()
            parts.append(f"{DELIMITER}\nMSG: {dep}\n{dep_text.rstrip(chr(10))}")
            visit(dep_text, dep.split("/")[0])

    visit(root, pkg)
    return "\n".join(parts) + "\n"


def type_description_hash(type_name: str, prefixes: Sequence[str | Path] | None = None) -> str:
    """RIHS01 type description hash of the installed interface (from its rosidl .json)."""
    pkg, name = _split_type(type_name)
    full = f"{pkg}/msg/{name}"
    path = interface_file(type_name, ".json", prefixes)
    data = json.loads(path.read_text())
    for entry in data.get("type_hashes", []):
        if entry.get("type_name") == full:
            return str(entry["hash_string"])
    raise BagError(f"{path} has no type hash for {full}")


# ---------------------------------------------------------------------- QoS

_ENUM_NAMES = {
    "history": {1: "keep_last", 2: "keep_all"},
    "reliability": {1: "reliable", 2: "best_effort"},
    "durability": {1: "transient_local", 2: "volatile"},
    "liveliness": {1: "automatic", 3: "manual_by_topic"},
}


def qos_profiles(spec: QosSpec) -> list[dict[str, Any]]:
    """``offered_qos_profiles`` of rosbag2 version 9: QosSpec.as_rosbag2 with named policies."""
    d = spec.as_rosbag2()
    for key, names in _ENUM_NAMES.items():
        d[key] = names[d[key]]
    return [d]


def qos_yaml(spec: QosSpec) -> str:
    """The same profiles as YAML text (MCAP channel metadata is a string map)."""
    return yaml.safe_dump(qos_profiles(spec), default_flow_style=False, sort_keys=False).strip()


# ------------------------------------------------------------------- writing

@dataclass(frozen=True)
class BagTopic:
    """One topic of a bag."""

    name: str
    type_name: str          # pkg/msg/Type
    qos: QosSpec = QosSpec()


@dataclass
class _TopicState:
    topic: BagTopic
    channel_id: int
    count: int = 0


def bag_file_name(name: str) -> str:
    return f"{name}_0.mcap"


def check_bag_name(name: str) -> None:
    """A bag name is one path component of letters, digits, ``_ . -``."""
    if not name or not _NAME_RE.match(name) or name in (".", ".."):
        raise BagError(f"bad bag name {name!r}: use letters, digits, '_', '.', '-' (one directory name)")


class BagWriter:
    """Write one rosbag2-compatible MCAP bag (``<root>/<name>/``).

    The directory is created atomically and never reused: an existing name
    raises :class:`BagExistsError`. Messages are buffered into chunks of about
    ``chunk_size`` bytes; a complete chunk is written and flushed at once (also
    when :meth:`flush` is called, e.g. from a timer), so a killed process loses
    at most the open chunk.
    """

    def __init__(self, root: str | Path, name: str, topics: Iterable[BagTopic],
                 chunk_size: int = 256 * 1024, prefixes: Sequence[str | Path] | None = None,
                 compression: str = "none"):
        check_bag_name(name)
        self.root = Path(root)
        self.name = name
        self.path = self.root / name
        self.root.mkdir(parents=True, exist_ok=True)
        try:
            self.path.mkdir()
        except FileExistsError:
            raise BagExistsError(f"bag {self.path} already exists; bags are never overwritten, choose another name") from None
        self.file_path = self.path / bag_file_name(name)
        self._file = open(self.file_path, "wb")
        if compression == "none":
            from ahis_sysid.core.mcap_fast import ChunkedMcapWriter
            self._writer = ChunkedMcapWriter(self._file, chunk_size=chunk_size, profile="ros2",
                                             library="ahis_sysid recorder (rosbag2-compatible)")
            self._fast = True
        else:
            from mcap.writer import CompressionType, Writer
            comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}[compression]
            self._writer = Writer(self._file, chunk_size=chunk_size, compression=comp)
            self._writer.start(profile="ros2", library="ahis_sysid recorder (rosbag2-compatible)")
            self._fast = False
        self._topics: dict[str, _TopicState] = {}
        self._schemas: dict[str, int] = {}
        self._prefixes = prefixes
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.closed = False
        for t in topics:
            self.add_topic(t)
        self._file.flush()

    def add_topic(self, topic: BagTopic) -> None:
        if topic.name in self._topics:
            return
        schema_id = self._schemas.get(topic.type_name)
        if schema_id is None:
            text = message_definition(topic.type_name, self._prefixes)
            schema_id = self._writer.register_schema(topic.type_name, "ros2msg", text.encode())
            self._schemas[topic.type_name] = schema_id
        metadata = {
            "offered_qos_profiles": qos_yaml(topic.qos),
            "topic_type_hash": type_description_hash(topic.type_name, self._prefixes),
        }
        cid = self._writer.register_channel(topic.name, "cdr", schema_id, metadata)
        self._topics[topic.name] = _TopicState(topic, cid)

    @property
    def topics(self) -> list[BagTopic]:
        return [s.topic for s in self._topics.values()]

    def counts(self) -> dict[str, int]:
        return {n: s.count for n, s in self._topics.items()}

    @property
    def message_count(self) -> int:
        return sum(s.count for s in self._topics.values())

    def write(self, topic_name: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Append one serialized (CDR) message."""
        state = self._topics[topic_name]
        log_time_ns = int(log_time_ns)
        self._writer.add_message(state.channel_id, log_time_ns, data,
                                 int(publish_time_ns) if publish_time_ns is not None else log_time_ns,
                                 state.count)
        state.count += 1
        if self.start_ns is None or log_time_ns < self.start_ns:
            self.start_ns = log_time_ns
        if self.end_ns is None or log_time_ns > self.end_ns:
            self.end_ns = log_time_ns

    def flush(self) -> None:
        """Close the open chunk (if any) and push everything to the disk."""
        if self._fast:
            self._writer.close_chunk()
        else:
            self._writer._Writer__finalize_chunk()  # noqa: SLF001 - mcap has no public "close chunk now"
            self._writer._Writer__flush()  # noqa: SLF001
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> dict[str, Any]:
        """Finish the MCAP file (summary, footer) and write metadata.yaml. Returns the metadata."""
        if self.closed:
            return read_metadata(self.path)
        self._writer.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        self.closed = True
        counts = [(s.topic, s.count) for s in self._topics.values()]
        return write_metadata(self.path, [bag_file_name(self.name)], counts, self.start_ns, self.end_ns)


def metadata_dict(files: Sequence[str], counts: Sequence[tuple[BagTopic, int]],
                  start_ns: int | None, end_ns: int | None,
                  custom_data: Mapping[str, str] | None = None) -> dict[str, Any]:
    """rosbag2 version-9 ``rosbag2_bagfile_information``."""
    start = int(start_ns or 0)
    duration = max(0, int(end_ns or 0) - start) if start_ns is not None else 0
    total = sum(c for _t, c in counts)
    return {"rosbag2_bagfile_information": {
        "version": ROSBAG2_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": total,
        "topics_with_message_count": [
            {"topic_metadata": {
                "name": t.name,
                "type": t.type_name,
                "serialization_format": "cdr",
                "offered_qos_profiles": qos_profiles(t.qos),
                "type_description_hash": _hash_or_empty(t.type_name),
            }, "message_count": int(c)}
            for t, c in counts],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": list(files),
        "files": [{"path": f, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": total} for f in files],
        "custom_data": dict(custom_data or {}),
        "ros_distro": ROS_DISTRO,
    }}


def _hash_or_empty(type_name: str) -> str:
    try:
        return type_description_hash(type_name)
    except BagError:
        return ""


def write_metadata(bag_dir: str | Path, files: Sequence[str], counts: Sequence[tuple[BagTopic, int]],
                   start_ns: int | None, end_ns: int | None,
                   custom_data: Mapping[str, str] | None = None) -> dict[str, Any]:
    """Write metadata.yaml atomically (temporary file, then rename)."""
    meta = metadata_dict(files, counts, start_ns, end_ns, custom_data)
    bag_dir = Path(bag_dir)
    tmp = bag_dir / (METADATA_FILE + ".tmp")
    tmp.write_text(yaml.safe_dump(meta, default_flow_style=False, sort_keys=False))
    os.replace(tmp, bag_dir / METADATA_FILE)
    return meta


def read_metadata(bag_dir: str | Path) -> dict[str, Any]:
    path = Path(bag_dir) / METADATA_FILE
    if not path.is_file():
        raise BagError(f"{path} does not exist: the recorder did not finish this bag; run 'bin/ahis bag repair {bag_dir}'")
    data = yaml.safe_load(path.read_text())
    try:
        return data["rosbag2_bagfile_information"]
    except (TypeError, KeyError):
        raise BagError(f"{path} is not a rosbag2 metadata file (no rosbag2_bagfile_information)") from None


# ------------------------------------------------------------------- reading

@dataclass
class ScannedChannel:
    id: int
    topic: str
    type_name: str
    metadata: dict[str, str]
    schema_id: int


@dataclass
class ScanResult:
    """What a tolerant scan of an MCAP file found."""

    schemas: dict[int, Any] = field(default_factory=dict)       # id -> mcap Schema record
    channels: dict[int, ScannedChannel] = field(default_factory=dict)
    messages: list[Any] = field(default_factory=list)             # mcap Message records (if kept)
    counts: dict[int, int] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None
    complete: bool = False        # footer reached
    error: str = ""               # why the scan stopped early


def scan_mcap(path: str | Path, keep_messages: bool = False) -> ScanResult:
    """Read every record up to the end or the first damaged record (a killed writer's open chunk).

    Messages inside a chunk are only taken once the whole chunk was read and its
    CRC matched, so a truncated final chunk contributes nothing.
    """
    from mcap.records import Channel, Footer, Message, Schema
    from mcap.stream_reader import StreamReader

    res = ScanResult()
    with open(path, "rb") as f:
        reader = StreamReader(f, skip_magic=False, validate_crcs=True)
        try:
            for rec in reader.records:
                if isinstance(rec, Schema):
                    res.schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    res.channels[rec.id] = ScannedChannel(rec.id, rec.topic, "", dict(rec.metadata), rec.schema_id)
                    res.counts.setdefault(rec.id, 0)
                elif isinstance(rec, Message):
                    res.counts[rec.channel_id] = res.counts.get(rec.channel_id, 0) + 1
                    if res.start_ns is None or rec.log_time < res.start_ns:
                        res.start_ns = rec.log_time
                    if res.end_ns is None or rec.log_time > res.end_ns:
                        res.end_ns = rec.log_time
                    if keep_messages:
                        res.messages.append(rec)
                elif isinstance(rec, Footer):
                    res.complete = True
        except Exception as exc:  # noqa: BLE001 - any damage ends the readable part
            res.error = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    for ch in res.channels.values():
        schema = res.schemas.get(ch.schema_id)
        ch.type_name = schema.name if schema is not None else ""
    return res


def _qos_from_channel(metadata: Mapping[str, str]) -> QosSpec:
    text = metadata.get("offered_qos_profiles", "")
    try:
        profiles = yaml.safe_load(text) or []
        p = profiles[0]
        def name(key, value):
            return _ENUM_NAMES[key].get(value, value) if isinstance(value, int) else value
        return QosSpec(history=name("history", p["history"]), depth=int(p["depth"]),
                       reliability=name("reliability", p["reliability"]),
                       durability=name("durability", p["durability"]))
    except Exception:  # noqa: BLE001 - unknown QoS: the default
        return QosSpec()


@dataclass
class RepairReport:
    bag_dir: Path
    message_count: int
    counts: dict[str, int]
    was_complete: bool
    error: str
    backup: Path | None


def repair(bag_dir: str | Path) -> RepairReport:
    """Make a bag whose recorder was killed readable again.

    Scans ``<name>_0.mcap`` up to its last complete chunk, rewrites it with a
    proper summary and footer (the original is kept as ``<file>.damaged``
    when it was incomplete) and rebuilds metadata.yaml from what is in it.
    A complete file only gets its metadata.yaml rebuilt.
    """
    from mcap.writer import CompressionType, Writer

    bag_dir = Path(bag_dir)
    if not bag_dir.is_dir():
        raise BagError(f"{bag_dir} is not a bag directory")
    files = sorted(bag_dir.glob("*.mcap"))
    if not files:
        raise BagError(f"{bag_dir} has no .mcap file")
    if len(files) > 1:
        raise BagError(f"{bag_dir} has {len(files)} .mcap files; repair handles single-file bags only")
    mcap_path = files[0]
    res = scan_mcap(mcap_path, keep_messages=True)
    if not res.channels and not res.complete:
        raise BagError(f"{mcap_path}: nothing readable ({res.error or 'no channels'}); the recorder died before the first chunk")
    backup = None
    if not res.complete:
        backup = mcap_path.with_name(mcap_path.name + ".damaged")
        shutil.move(mcap_path, backup)
        with open(mcap_path, "wb") as f:
            w = Writer(f, compression=CompressionType.NONE)
            w.start(profile="ros2", library="ahis_sysid bag repair")
            schema_map = {sid: w.register_schema(s.name, s.encoding, s.data) for sid, s in res.schemas.items()}
            chan_map = {cid: w.register_channel(c.topic, "cdr", schema_map.get(c.schema_id, 0), c.metadata)
                        for cid, c in res.channels.items()}
            for m in res.messages:
                w.add_message(chan_map[m.channel_id], log_time=m.log_time, data=m.data,
                              publish_time=m.publish_time, sequence=m.sequence)
            w.finish()
            f.flush()
            os.fsync(f.fileno())
    counts = [(BagTopic(c.topic, c.type_name, _qos_from_channel(c.metadata)), res.counts.get(cid, 0))
              for cid, c in res.channels.items()]
    write_metadata(bag_dir, [mcap_path.name], counts, res.start_ns, res.end_ns,
                   custom_data={"repaired": "true"} if not res.complete else None)
    return RepairReport(bag_dir, sum(res.counts.values()), {c.topic: res.counts.get(cid, 0) for cid, c in res.channels.items()},
                        res.complete, res.error, backup)


@dataclass
class BagInfo:
    path: Path
    topics: list[tuple[str, str, int]]       # name, type, count
    message_count: int
    start_ns: int
    duration_ns: int
    complete: bool


def bag_info(bag_dir: str | Path) -> BagInfo:
    """Topics, counts and duration from metadata.yaml."""
    meta = read_metadata(bag_dir)
    topics = [(t["topic_metadata"]["name"], t["topic_metadata"]["type"], int(t["message_count"]))
              for t in meta["topics_with_message_count"]]
    return BagInfo(Path(bag_dir), topics, int(meta["message_count"]),
                   int(meta["starting_time"]["nanoseconds_since_epoch"]), int(meta["duration"]["nanoseconds"]),
                   "repaired" not in (meta.get("custom_data") or {}))


def read_messages(bag_dir: str | Path, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, Any]]:
    """(topic, log_time_ns, decoded message) in log-time order, decoded from the embedded definitions."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    bag_dir = Path(bag_dir)
    meta = read_metadata(bag_dir)
    wanted = set(topics) if topics is not None else None
    for rel in meta["relative_file_paths"]:
        with open(bag_dir / rel, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _schema, channel, message, decoded in reader.iter_decoded_messages(
                    topics=list(wanted) if wanted is not None else None, log_time_order=True):
                yield channel.topic, message.log_time, decoded


STEP_MARKER_TOPIC = "/experiment/step_marker"


def _time_ns(t: Any) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def read_step_markers(bag_dir: str | Path, topic_name: str = STEP_MARKER_TOPIC) -> list[dict[str, Any]]:
    """The StepMarkers of a bag as plain dicts (times in ns), in recorded order."""
    out = []
    for _topic, _t, m in read_messages(bag_dir, [topic_name]):
        out.append({
            "run_name": m.run_name, "kind": m.kind, "channel": m.channel, "step_index": int(m.step_index),
            "frequency_hz": float(m.frequency_hz), "amplitude": float(m.amplitude), "periods": int(m.periods),
            "window_start_ns": _time_ns(m.window_start), "window_end_ns": _time_ns(m.window_end),
            "first_sequence": int(m.first_sequence), "sample_count": int(m.sample_count),
            "controller_mode": m.controller_mode, "frequencies_hz": [float(f) for f in m.frequencies_hz],
        })
    return out
