"""rosbag2's bag layout on top of the MCAP writer: bag directory, metadata.yaml, repair, info.

rosbag2 is not installable on these machines (shared ROS_FROM_PYPI.md), so the
project writes bags in rosbag2's own layout and the reader tools
(``rosbags``, ``mcap``, ``ros2 bag`` on a full install) open them:

- a bag directory ``<name>/`` holding ``<name>_0.mcap`` and ``metadata.yaml``
  (rosbag2 version 9: per-topic message counts, durations in nanoseconds,
  ``offered_qos_profiles`` as a list of named policies, ``type_description_hash``);
- the MCAP file has profile ``ros2``; one schema per message type with encoding
  ``ros2msg`` (:func:`message_definition`); message encoding ``cdr`` (the
  serialized bytes exactly as received); channel metadata
  ``offered_qos_profiles`` (YAML text) and ``topic_type_hash`` (RIHS01, read
  from the interface's ``share/<pkg>/msg/<Type>.json`` that rosidl generates);
- messages are grouped in chunks that are written to disk whole (and flushed)
  as they close, so a killed writer leaves a file whose every complete chunk is
  readable: :func:`repair` rewrites such a file with a proper summary and
  footer and rebuilds ``metadata.yaml``.
"""
from __future__ import annotations

import os
import re
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import yaml

from ahis_common.topics import QosSpec
from ahis_sysid.bag._errors import BagError, BagExistsError
from ahis_sysid.bag._mcap import McapWriter, RecordScanner, message_header
from ahis_sysid.bag._msgdef import message_definition, type_description_hash
from ahis_sysid.bag._reader import mcap_file_of, open_mcap

METADATA_FILE = "metadata.yaml"
ROSBAG2_VERSION = 9
ROS_DISTRO = "jazzy"
COMPRESSIONS = {"none": "", "zstd": "zstd", "lz4": "lz4"}
"""The recorder's ``compression`` choices → MCAP chunk compression."""
_NAME_RE = re.compile(r"^[A-Za-z0-9_.\-]+$")


# ---------------------------------------------------------------------- QoS

_ENUM_NAMES = {
    "history": {1: "keep_last", 2: "keep_all"},
    "reliability": {1: "reliable", 2: "best_effort"},
    "durability": {1: "transient_local", 2: "volatile"},
    "liveliness": {1: "automatic", 3: "manual_by_topic"},
}


def qos_profiles(spec: QosSpec) -> list[dict[str, Any]]:
    """``offered_qos_profiles`` of rosbag2 version 9: QosSpec.as_rosbag2 with named policies.

    Parameters
    ----------
    spec : QosSpec
        The topic's QoS.

    Returns
    -------
    list of dict
        One profile, its history, reliability, durability and liveliness as names (e.g. ``keep_last``).
    """
    d = spec.as_rosbag2()
    for key, names in _ENUM_NAMES.items():
        d[key] = names[d[key]]
    return [d]


def qos_yaml(spec: QosSpec) -> str:
    """The same profiles as YAML text (MCAP channel metadata is a string map).

    Parameters
    ----------
    spec : QosSpec
        QoS of the channel whose ``offered_qos_profiles`` metadata string this is.

    Returns
    -------
    str
        :func:`qos_profiles` as block-style YAML, without the trailing newline.
    """
    return yaml.safe_dump(qos_profiles(spec), default_flow_style=False, sort_keys=False).strip()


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
    """The MCAP file name of a bag.

    Parameters
    ----------
    name : str
        The bag name, also its directory's name (see :func:`check_bag_name`).

    Returns
    -------
    str
        ``<name>_0.mcap``.
    """
    return f"{name}_0.mcap"


def check_bag_name(name: str) -> None:
    """A bag name is one path component of letters, digits, ``_ . -``.

    Parameters
    ----------
    name : str
        The bag name to check.

    Raises
    ------
    BagError
        When the name is empty, ``.``/``..`` or holds other characters.
    """
    if not name or not _NAME_RE.match(name) or name in (".", ".."):
        raise BagError(f"bad bag name {name!r}: use letters, digits, '_', '.', '-' (one directory name)")


class BagWriter:
    """Write one rosbag2-compatible MCAP bag (``<root>/<name>/``).

    The directory is created atomically and never reused: an existing name
    raises :class:`BagExistsError`. Messages are buffered into chunks of about
    ``chunk_size`` bytes (``compression``: none, zstd or lz4); a complete chunk is
    written at once, and :meth:`flush` (e.g. from a timer) closes the open one and
    fsyncs, so a killed process loses at most the open chunk.
    """

    def __init__(self, root: str | Path, name: str, topics: Iterable[BagTopic],
                 chunk_size: int = 256 * 1024, prefixes: Sequence[str | Path] | None = None,
                 compression: str = "none"):
        check_bag_name(name)
        if compression not in COMPRESSIONS:
            raise BagError(f"unknown compression {compression!r}; one of {', '.join(COMPRESSIONS)}")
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
        self._writer = McapWriter(self._file, chunk_size=chunk_size, profile="ros2",
                                  library="ahis_sysid recorder (rosbag2-compatible)",
                                  compression=COMPRESSIONS[compression])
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
        """Register a topic's channel (and its type's schema, once); a topic already added is ignored.

        Parameters
        ----------
        topic : BagTopic
            Name, type (``pkg/msg/Type``, looked up among the installed interfaces) and QoS.
        """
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
        """Messages written so far per topic.

        Returns
        -------
        dict of str to int
            Topic name → message count.
        """
        return {n: s.count for n, s in self._topics.items()}

    @property
    def message_count(self) -> int:
        return sum(s.count for s in self._topics.values())

    def write(self, topic_name: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Append one serialized (CDR) message.

        Parameters
        ----------
        topic_name : str
            A topic added before (KeyError otherwise).
        data : bytes
            The CDR bytes.
        log_time_ns : int
            Log (receive) time [ns since the epoch].
        publish_time_ns : int, optional
            Publish time [ns]; default ``log_time_ns``.
        """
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
        self._writer.close_chunk()
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> dict[str, Any]:
        """Finish the MCAP file (summary, footer) and write metadata.yaml. Returns the metadata.

        Returns
        -------
        dict
            The document metadata.yaml holds, ``{"rosbag2_bagfile_information": {...}}`` (again on
            a second call, read back from the file).
        """
        if self.closed:
            return {"rosbag2_bagfile_information": read_metadata(self.path)}
        self._writer.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        self.closed = True
        counts = [(s.topic, s.count) for s in self._topics.values()]
        return write_metadata(self.path, [bag_file_name(self.name)], counts, self.start_ns, self.end_ns)


# ------------------------------------------------------------------ metadata.yaml

def metadata_dict(files: Sequence[str], counts: Sequence[tuple[BagTopic, int]],
                  start_ns: int | None, end_ns: int | None,
                  custom_data: Mapping[str, str] | None = None) -> dict[str, Any]:
    """rosbag2 version-9 ``rosbag2_bagfile_information``.

    Parameters
    ----------
    files : sequence of str
        The bag's file names, relative to the bag directory.
    counts : sequence of (BagTopic, int)
        Each topic and its message count.
    start_ns : int or None
        First log time [ns]; None: no messages (start and duration 0).
    end_ns : int or None
        Last log time [ns]; duration = max(0, end_ns − start_ns), None counting as 0.
    custom_data : mapping of str to str, optional
        rosbag2's ``custom_data`` entries, copied as they are (None: empty).

    Returns
    -------
    dict
        ``{"rosbag2_bagfile_information": {...}}`` (durations in ns).
    """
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
    """Write metadata.yaml atomically (temporary file, then rename).

    Parameters
    ----------
    bag_dir : str or pathlib.Path
        The existing bag directory whose metadata.yaml is replaced (a reader never sees half a file).
    files, counts, start_ns, end_ns, custom_data : see :func:`metadata_dict`
        Passed to :func:`metadata_dict` unchanged, so ``files`` are relative to ``bag_dir``.

    Returns
    -------
    dict
        The document written (:func:`metadata_dict`).
    """
    meta = metadata_dict(files, counts, start_ns, end_ns, custom_data)
    bag_dir = Path(bag_dir)
    tmp = bag_dir / (METADATA_FILE + ".tmp")
    tmp.write_text(yaml.safe_dump(meta, default_flow_style=False, sort_keys=False))
    os.replace(tmp, bag_dir / METADATA_FILE)
    return meta


def read_metadata(bag_dir: str | Path) -> dict[str, Any]:
    """``rosbag2_bagfile_information`` of a bag's metadata.yaml.

    Parameters
    ----------
    bag_dir : str or pathlib.Path
        Directory holding metadata.yaml; a bag the recorder did not finish has none.

    Returns
    -------
    dict
        The ``rosbag2_bagfile_information`` mapping.

    Raises
    ------
    BagError
        When metadata.yaml is missing or is not a rosbag2 metadata file.
    """
    path = Path(bag_dir) / METADATA_FILE
    if not path.is_file():
        raise BagError(f"{path} does not exist: the recorder did not finish this bag; run 'bin/ahis bag repair {bag_dir}'")
    data = yaml.safe_load(path.read_text())
    try:
        return data["rosbag2_bagfile_information"]
    except (TypeError, KeyError):
        raise BagError(f"{path} is not a rosbag2 metadata file (no rosbag2_bagfile_information)") from None


@dataclass
class BagInfo:
    path: Path
    topics: list[tuple[str, str, int]]       # name, type, count
    message_count: int
    start_ns: int
    duration_ns: int
    complete: bool


def bag_info(bag_dir: str | Path) -> BagInfo:
    """Topics, counts and duration from metadata.yaml.

    Parameters
    ----------
    bag_dir : str or pathlib.Path
        The bag, read via :func:`read_metadata` (its errors pass through); kept as ``BagInfo.path``.

    Returns
    -------
    BagInfo
        Topics (name, type, count), total count, start and duration [ns]; ``complete`` is False
        for a bag marked repaired.
    """
    meta = read_metadata(bag_dir)
    topics = [(t["topic_metadata"]["name"], t["topic_metadata"]["type"], int(t["message_count"]))
              for t in meta["topics_with_message_count"]]
    return BagInfo(Path(bag_dir), topics, int(meta["message_count"]),
                   int(meta["starting_time"]["nanoseconds_since_epoch"]), int(meta["duration"]["nanoseconds"]),
                   "repaired" not in (meta.get("custom_data") or {}))


# ------------------------------------------------------------------------ repair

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

    Scans ``<name>_0.mcap`` up to its last complete chunk whose CRC matches, rewrites
    it with a proper summary and footer (the original is kept as ``<file>.damaged``
    when it was incomplete) and rebuilds metadata.yaml from what is in it.
    A complete file only gets its metadata.yaml rebuilt.

    Parameters
    ----------
    bag_dir : str or pathlib.Path
        Directory of the damaged bag; metadata.yaml is rebuilt there, an incomplete MCAP file rewritten.

    Returns
    -------
    RepairReport
        Messages kept (total and per topic), whether the file was complete, why the scan
        stopped, and the backup's path (None when nothing was rewritten).

    Raises
    ------
    BagError
        When ``bag_dir`` is not a directory, has no MCAP file, or nothing in it is readable.
    """
    bag_dir = Path(bag_dir)
    if not bag_dir.is_dir():
        raise BagError(f"{bag_dir} is not a bag directory")
    mcap_path = mcap_file_of(bag_dir)
    buf = open_mcap(mcap_path)
    try:
        scanner = RecordScanner(buf, None, validate_crcs=True)
        # (channel id, log time, publish time, sequence, data) in file order
        messages: list[tuple[int, int, int, int, bytes]] = []

        def on_chunk(buffer, msgs) -> None:
            for cid, log_time, start, length in msgs:
                sequence, publish_time = message_header(buffer, start)
                messages.append((cid, log_time, publish_time, sequence, bytes(buffer[start:start + length])))

        try:
            scanner.scan(on_chunk)
        except BagError as exc:
            scanner.reason = str(exc)
    finally:
        buf.close()
    channels = scanner.channels
    if not channels and not scanner.complete:
        raise BagError(f"{mcap_path}: nothing readable ({scanner.reason or 'no channels'}); "
                       "the recorder died before the first chunk")
    counts = {cid: 0 for cid in channels}
    for m in messages:
        counts[m[0]] += 1
    log_times = [m[1] for m in messages]
    start_ns = min(log_times) if log_times else None
    end_ns = max(log_times) if log_times else None
    backup = None
    if not scanner.complete:
        backup = mcap_path.with_name(mcap_path.name + ".damaged")
        shutil.move(mcap_path, backup)
        with open(mcap_path, "wb") as f:
            w = McapWriter(f, chunk_size=1024 * 1024, profile="ros2", library="ahis_sysid bag repair")
            schema_map = {sid: w.register_schema(name, enc, data) for sid, (name, enc, data) in scanner.schemas.items()}
            chan_map = {cid: w.register_channel(c.topic, c.message_encoding, schema_map.get(c.schema_id, 0), c.metadata)
                        for cid, c in channels.items()}
            for cid, log_time, publish_time, sequence, data in messages:
                w.add_message(chan_map[cid], log_time, data, publish_time, sequence)
            w.finish()
            f.flush()
            os.fsync(f.fileno())
    topics = [(BagTopic(c.topic, c.type_name, _qos_from_channel(c.metadata)), counts[cid]) for cid, c in channels.items()]
    write_metadata(bag_dir, [mcap_path.name], topics, start_ns, end_ns,
                   custom_data={"repaired": "true"} if not scanner.complete else None)
    return RepairReport(bag_dir, len(messages), {c.topic: counts[cid] for cid, c in channels.items()},
                        scanner.complete, scanner.reason, backup)

