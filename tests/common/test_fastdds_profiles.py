"""Fast DDS writer profiles: the fast-heartbeat writer joins whatever profile file is already set."""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from ahis_common import ros

NS = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
TEST_PROFILE = Path(__file__).resolve().parents[1] / "fastdds_profile.xml"
WRITER_PROFILE = Path(ros.__file__).with_name(ros.FAST_HEARTBEAT_PROFILE)


def _heartbeat_ns(root) -> list[int]:
    return [int(w.find("f:times/f:heartbeatPeriod/f:nanosec", NS).text)
            for w in root.iter(f"{{{NS['f']}}}data_writer") if w.get("is_default_profile") == "true"]


def test_merged_profile_keeps_the_participant_profile_and_adds_the_fast_writer():
    merged = ros.merged_profile(TEST_PROFILE, WRITER_PROFILE)
    assert merged != TEST_PROFILE
    root = ET.parse(merged).getroot()
    original = ET.parse(TEST_PROFILE).getroot()
    assert [p.get("profile_name") for p in root.iter(f"{{{NS['f']}}}participant")] == \
        [p.get("profile_name") for p in original.iter(f"{{{NS['f']}}}participant")]
    assert _heartbeat_ns(root) == _heartbeat_ns(ET.parse(WRITER_PROFILE).getroot()) == [10_000_000]
    # every process of a graph merges the same two files: they share one merged file, none is left per process
    assert ros.merged_profile(TEST_PROFILE, WRITER_PROFILE) == merged


def test_a_file_with_its_own_default_writer_is_used_as_it_is(tmp_path):
    own = tmp_path / "own.xml"
    own.write_text(f'<profiles xmlns="{NS["f"]}"><data_writer profile_name="w" is_default_profile="true">'
                   "<times><heartbeatPeriod><sec>1</sec><nanosec>0</nanosec></heartbeatPeriod></times>"
                   "</data_writer></profiles>")
    assert ros.merged_profile(own, WRITER_PROFILE) == own


def test_an_unreadable_file_is_left_to_fast_dds(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<profiles")
    assert ros.merged_profile(bad, WRITER_PROFILE) == bad
    assert ros.merged_profile(tmp_path / "missing.xml", WRITER_PROFILE) == tmp_path / "missing.xml"


def test_use_fast_heartbeats_points_both_variables_at_the_merged_file(monkeypatch):
    monkeypatch.setenv("FASTDDS_DEFAULT_PROFILES_FILE", str(TEST_PROFILE))
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", str(TEST_PROFILE))
    ros.use_fast_heartbeats()
    import os
    chosen = Path(os.environ["FASTDDS_DEFAULT_PROFILES_FILE"])
    assert os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(chosen) != str(TEST_PROFILE)
    assert _heartbeat_ns(ET.parse(chosen).getroot()) == [10_000_000]


@pytest.mark.parametrize("module", ["ahis_sysid.nodes.recorder", "ahis_sysid.nodes.sweep_manager"])
def test_the_experiment_processes_heartbeat_fast(module, monkeypatch):
    """A step marker or a record start/stop that a busy reader dropped is resent at the next
    heartbeat, which must come well within the sweep manager's acknowledgement wait."""
    import importlib
    import os
    node_module = importlib.import_module(module)
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")   # restored after: main may move it
    monkeypatch.setenv("FASTDDS_DEFAULT_PROFILES_FILE", str(TEST_PROFILE))
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", str(TEST_PROFILE))
    monkeypatch.setattr(ros, "_run", lambda *a, **k: 0)   # run_node takes the profile, then would start
    assert node_module.main([]) == 0
    assert _heartbeat_ns(ET.parse(os.environ["FASTDDS_DEFAULT_PROFILES_FILE"]).getroot()) == [10_000_000]


LOOPBACK_PROFILE = Path(ros.__file__).with_name(ros.LOOPBACK_UDP_PROFILE)
F = f"{{{NS['f']}}}"


def _default_participant(root):
    return next(p for p in root.iter(f"{F}participant") if p.get("is_default_profile") == "true")


def test_the_loopback_transport_fills_in_the_tests_participant_and_keeps_its_lease():
    merged = ET.parse(ros.merged_profile(TEST_PROFILE, LOOPBACK_PROFILE)).getroot()
    profiles = merged.find("f:profiles", NS)
    participant = _default_participant(merged)
    assert participant.get("profile_name") == "ahis_tests_short_lease"
    assert participant.find("f:rtps/f:builtin/f:discovery_config/f:leaseDuration/f:sec", NS).text == "5"
    assert participant.find("f:rtps/f:useBuiltinTransports", NS).text == "false"
    used = [t.text for t in participant.findall("f:rtps/f:userTransports/f:transport_id", NS)]
    # Fast DDS resolves a participant's transport ids while it parses, so the descriptors come first
    assert list(profiles)[0].tag == f"{F}transport_descriptors"
    assert [d.find("f:transport_id", NS).text for d in profiles.iter(f"{F}transport_descriptor")] == used
    assert [a.text for a in profiles.iter(f"{F}address")] == ["127.0.0.1"] * 3   # whitelist, listening, peers
    assert merged.find("f:log", NS) is not None


def test_the_users_own_participant_settings_win(tmp_path):
    own = tmp_path / "own.xml"
    own.write_text(f'<profiles xmlns="{NS["f"]}"><participant profile_name="p" is_default_profile="true"><rtps>'
                   "<useBuiltinTransports>true</useBuiltinTransports></rtps></participant></profiles>")
    participant = _default_participant(ET.parse(ros.merged_profile(own, LOOPBACK_PROFILE)).getroot())
    assert participant.find("f:rtps/f:useBuiltinTransports", NS).text == "true"
    assert participant.find("f:rtps/f:builtin/f:initialPeersList", NS) is not None


def test_a_file_without_a_participant_gets_the_whole_loopback_participant(tmp_path):
    merged = ET.parse(ros.merged_profile(WRITER_PROFILE, LOOPBACK_PROFILE)).getroot()
    assert _default_participant(merged).get("profile_name") == "ahis_loop_participant"
    assert _heartbeat_ns(merged) == [10_000_000]


@pytest.mark.parametrize("env, applies", [
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}, True),
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}, False),
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_STATIC_PEERS": "192.168.1.7"}, False),
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", ros.LOOP_TRANSPORT_ENV: "udp"}, True),
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", ros.LOOP_TRANSPORT_ENV: "shm"}, False),   # a lockstep graph
])
def test_loopback_udp_only_narrows_a_localhost_graph(env, applies, monkeypatch):
    """rmw_fastrtps sets its own transports under LOCALHOST, so the range must move to
    SYSTEM_DEFAULT for the profile to count; a graph opened beyond this host, or a lockstep graph on
    shared memory, is left so."""
    import os
    monkeypatch.delenv("ROS_STATIC_PEERS", raising=False)
    monkeypatch.delenv(ros.LOOP_TRANSPORT_ENV, raising=False)
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", str(TEST_PROFILE))
    monkeypatch.setenv("FASTDDS_DEFAULT_PROFILES_FILE", str(TEST_PROFILE))
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    assert ros.use_loopback_udp() is applies
    chosen = ET.parse(os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"]).getroot()
    assert (_default_participant(chosen).find("f:rtps/f:userTransports", NS) is not None) is applies
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == ("SYSTEM_DEFAULT" if applies else env["ROS_AUTOMATIC_DISCOVERY_RANGE"])


def test_an_unknown_loop_transport_is_refused_with_the_variable_and_the_value(monkeypatch):
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv(ros.LOOP_TRANSPORT_ENV, "carrier pigeon")
    with pytest.raises(ValueError, match=f"{ros.LOOP_TRANSPORT_ENV}='carrier pigeon': expected udp or shm"):
        ros.use_loopback_udp()


@pytest.mark.parametrize("module", ["ahis_safety.nodes.safety_monitor", "ahis_sysid.nodes.recorder",
                                    "ahis_live.nodes.live_view", "ahis_sysid.nodes.sweep_manager"])
def test_the_readers_of_the_loop_streams_take_the_loopback_transport(module, monkeypatch):
    """The processes of ours that read the 1 kHz streams: with shared memory a reader joining
    stalled them (the monitor's stale trip), and at the default receive buffer they lost
    datagrams (a recorder's bag seconds short)."""
    import importlib
    import os
    node_module = importlib.import_module(module)
    monkeypatch.delenv("ROS_STATIC_PEERS", raising=False)
    monkeypatch.delenv(ros.LOOP_TRANSPORT_ENV, raising=False)
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("FASTDDS_DEFAULT_PROFILES_FILE", str(TEST_PROFILE))
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", str(TEST_PROFILE))
    monkeypatch.setattr(ros, "_run", lambda *a, **k: 0)   # run_node takes the profile, then would start
    assert node_module.main([]) == 0
    chosen = ET.parse(os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"]).getroot()
    assert _default_participant(chosen).find("f:rtps/f:userTransports", NS) is not None
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"


def test_the_loopback_transport_takes_a_deep_receive_buffer_and_the_default_send_buffer():
    """4 MB receive: the Linux default (212 KB) overflowed in the monitor and the recorder.
    Default send: at 4 MB a reader joining stalled each of the loop's writers ~20 ms
    (``test_composed_realtime_loop_records_every_sample`` then failed on skipped frames)."""
    descriptor = ET.parse(LOOPBACK_PROFILE).getroot().find("f:transport_descriptors/f:transport_descriptor", NS)
    assert int(descriptor.find("f:receiveBufferSize", NS).text) >= 4 * 1024 * 1024
    assert descriptor.find("f:sendBufferSize", NS) is None


@pytest.mark.parametrize("module", ["ahis_safety.nodes.safety_monitor", "ahis_sysid.nodes.recorder",
                                    "ahis_sysid.nodes.sweep_manager", "ahis_live.nodes.live_view"])
def test_a_reader_of_the_loop_refuses_an_unknown_transport_before_it_starts(module, monkeypatch, capsys):
    """The readers take the loopback profile through run_node: a bad value is one line and exit 2,
    before rclpy starts (no traceback, no node built)."""
    import importlib
    import os
    for var in ("FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE"):   # main's heartbeats, undone after
        monkeypatch.setenv(var, os.environ.get(var, ""))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv(ros.LOOP_TRANSPORT_ENV, "carrier pigeon")
    monkeypatch.setattr(ros, "_run", lambda *a, **k: pytest.fail("started with a bad transport"))
    main = importlib.import_module(module).main
    assert main([]) == 2
    assert f"configuration error: {ros.LOOP_TRANSPORT_ENV}='carrier pigeon'" in capsys.readouterr().err
