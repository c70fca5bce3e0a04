"""The bag core writes bags that independent readers (rosbags, mcap) open, and repairs killed ones."""
from __future__ import annotations

import shutil

import numpy as np
import pytest

from ahis_common.topics import recorded_topics, topic
from ahis_sysid import bag as bagcore
from ahis_sysid.bag import DELIMITER, BagExistsError, BagReader, BagTopic, BagWriter

rclpy_serialization = pytest.importorskip("rclpy.serialization")


def _serialize(key: str, seq: int) -> bytes:
    msg = topic(key).msg_class()
    if hasattr(msg, "sequence"):
        msg.sequence = seq
    # Fast CDR pads an empty float64[] at the end of a message to 8 bytes; rosbags 0.11.9 rejects
    # that padding ("CDR message size mismatch"), so the arrays carry values as the rig's nodes' do.
    for name in ("frequencies_hz", "values", "peaks", "warn_levels", "trip_levels", "limits", "state_estimate"):
        if hasattr(msg, name):
            setattr(msg, name, [float(seq)])
    if hasattr(msg, "header"):
        msg.header.stamp.sec = seq // 1000
        msg.header.stamp.nanosec = (seq % 1000) * 1_000_000
    return rclpy_serialization.serialize_message(msg)


def _bag_topics(keys):
    return [BagTopic(topic(k).name, topic(k).type_name, topic(k).qos) for k in keys]


def _write(path, name, keys, n, flush_every=0, close=True):
    w = BagWriter(path, name, _bag_topics(keys), chunk_size=16 * 1024)
    for i in range(n):
        for k in keys:
            w.write(topic(k).name, _serialize(k, i), 1_000_000_000 + i * 1_000_000, 1_000_000_000 + i * 1_000_000 - 5)
        if flush_every and (i + 1) % flush_every == 0:
            w.flush()
    if close:
        w.close()
    return w


def test_schema_text_lists_root_then_each_dependency_once():
    text = bagcore.message_definition("ahis_msgs/msg/SafetyStatus")
    root = bagcore.interface_file("ahis_msgs/msg/SafetyStatus", ".msg").read_text()
    assert text.startswith(root.rstrip("\n"))
    # Header depends on builtin_interfaces/Time, SafetyStatus uses it directly too: once only
    assert text.count(f"{DELIMITER}\nMSG: builtin_interfaces/Time\n") == 1
    assert text.count(f"{DELIMITER}\nMSG: std_msgs/Header\n") == 1
    assert text.count(DELIMITER) == 2


def test_type_hash_matches_rosbags_own_rihs01_computation():
    from rosbags.typesys import get_typestore, Stores
    from rosbags.typesys.msg import get_types_from_msg

    store = get_typestore(Stores.ROS2_JAZZY)
    for t in recorded_topics():
        if t.type_name.startswith("ahis_msgs/"):
            text = bagcore.interface_file(t.type_name, ".msg").read_text()
            store.register(get_types_from_msg(text, t.type_name))
    for t in recorded_topics():
        assert bagcore.type_description_hash(t.type_name) == store.hash_rihs01(t.type_name), t.type_name


def test_bag_opens_with_rosbags_anyreader_and_mcap_with_counts_of_metadata(tmp_path):
    keys = [t.key for t in recorded_topics()]
    _write(tmp_path, "b1", keys, 300)
    meta = bagcore.read_metadata(tmp_path / "b1")
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    assert counts == {topic(k).name: 300 for k in keys}

    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Reader

    with Reader(tmp_path / "b1") as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == counts
        for c in reader.connections:
            assert c.ext.offered_qos_profiles, c.topic
            assert c.digest.startswith("RIHS01_")
    seen: dict[str, list[int]] = {}
    with AnyReader([tmp_path / "b1"]) as reader:  # types from the embedded definitions only
        for conn, _ts, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if hasattr(msg, "sequence"):
                seen.setdefault(conn.topic, []).append(int(msg.sequence))
            else:
                seen.setdefault(conn.topic, []).append(-1)
    assert {k: len(v) for k, v in seen.items()} == counts
    assert seen["/rig/adc"] == list(range(300))

    from mcap.reader import make_reader
    with open(tmp_path / "b1" / "b1_0.mcap", "rb") as f:
        r = make_reader(f)
        header = r.get_header()
        summary = r.get_summary()
        assert header.profile == "ros2"
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        assert all({"offered_qos_profiles", "topic_type_hash"} <= set(c.metadata) for c in summary.channels.values())
        by_topic = {summary.channels[cid].topic: n for cid, n in summary.statistics.channel_message_counts.items()}
        assert by_topic == counts
        pub_le_log = all(m.publish_time <= m.log_time for _s, _c, m in r.iter_messages())
        assert pub_le_log


def test_existing_bag_name_is_never_overwritten(tmp_path):
    _write(tmp_path, "same", ["adc"], 5)
    before = (tmp_path / "same" / "same_0.mcap").read_bytes()
    with pytest.raises(BagExistsError, match="never overwritten"):
        BagWriter(tmp_path, "same", _bag_topics(["adc"]))
    assert (tmp_path / "same" / "same_0.mcap").read_bytes() == before


def test_bad_bag_name_is_refused(tmp_path):
    with pytest.raises(bagcore.BagError, match="bad bag name"):
        BagWriter(tmp_path, "../escape", _bag_topics(["adc"]))


@pytest.mark.parametrize("tail", ["none", "truncated_chunk", "garbage"])
def test_repair_recovers_every_message_up_to_the_last_complete_chunk(tmp_path, tail):
    # flushed every 100 ticks: 700 complete ticks on disk, 50 in the open chunk when "killed"
    w = _write(tmp_path, "killed", ["adc", "lvdt"], 750, flush_every=100, close=False)
    killed = tmp_path / "copy"
    shutil.copytree(w.path, killed)          # the file as a SIGKILL would leave it (flush fsyncs)
    mcap = killed / "killed_0.mcap"
    if tail == "truncated_chunk":
        w.flush()                            # the open chunk, complete in the original ...
        data = (w.path / "killed_0.mcap").read_bytes()
        size = mcap.stat().st_size
        mcap.write_bytes(data[: size + (len(data) - size) // 2])  # ... half written in the copy
    elif tail == "garbage":
        with open(mcap, "ab") as f:
            f.write(b"\x06\xff\xff\x00\x00")
    with pytest.raises(bagcore.BagError, match="bag repair"):
        bagcore.read_metadata(killed)
    report = bagcore.repair(killed)
    assert not report.was_complete
    assert report.counts == {"/rig/adc": 700, "/sensors/lvdt": 700}

    from rosbags.highlevel import AnyReader
    seqs = []
    with AnyReader([killed]) as reader:
        for conn, _ts, raw in reader.messages():
            if conn.topic == "/rig/adc":
                seqs.append(reader.deserialize(raw, conn.msgtype).sequence)
    assert seqs == list(range(700))
    assert bagcore.bag_info(killed).message_count == 1400


def test_repair_of_a_complete_bag_keeps_every_message(tmp_path):
    _write(tmp_path, "ok", ["adc"], 42)
    (tmp_path / "ok" / "metadata.yaml").unlink()
    report = bagcore.repair(tmp_path / "ok")
    assert report.was_complete and report.counts == {"/rig/adc": 42}
    assert report.backup is None


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_compressed_chunks_open_with_both_readers(tmp_path, compression):
    w = BagWriter(tmp_path, "c", _bag_topics(["adc"]), compression=compression)
    for i in range(100):
        w.write("/rig/adc", _serialize("adc", i), 10**9 + i)
    w.close()
    from rosbags.highlevel import AnyReader
    with AnyReader([tmp_path / "c"]) as reader:
        seqs = [reader.deserialize(raw, c.msgtype).sequence for c, _t, raw in reader.messages()]
    assert seqs == list(range(100))
    with BagReader(tmp_path / "c") as reader:
        assert [m.sequence for _c, _t, m in reader.messages(decode=True)] == list(range(100))


def test_close_returns_the_metadata_document_again_on_a_second_call(tmp_path):
    w = _write(tmp_path, "twice", ["adc"], 3, close=False)
    first = w.close()
    assert first["rosbag2_bagfile_information"]["message_count"] == 3
    assert w.close() == first


def test_publish_times_come_back_in_the_order_of_the_series(tmp_path):
    # _write stamps message i with log time 1 s + i ms and publish time 5 ns before it; small
    # chunks, so the times span many chunks and the order across them is checked too
    _write(tmp_path, "pt", ["adc", "lvdt"], 400)
    with BagReader(tmp_path / "pt", ["/rig/adc"]) as r:
        series = r.series("/rig/adc", ["sequence"])
        published = r.publish_times("/rig/adc")
        assert published.dtype == np.int64 and published.size == 400
        assert list(published - series.log_time_ns) == [-5] * 400
        assert list(series.fields["sequence"]) == list(range(400))
        stamped = r.series("/rig/adc", ["header.stamp.sec", "header.stamp.nanosec"])
        assert list(stamped.stamps_ns()) == [i * 1_000_000 for i in range(400)]   # _serialize: i ms
        assert r.publish_times("/sensors/lvdt").size == 0           # in the file, not kept
        with pytest.raises(bagcore.BagError, match="no_such"):
            r.publish_times("/no_such")
