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
    monkeypatch.setenv("FASTDDS_DEFAULT_PROFILES_FILE", str(TEST_PROFILE))
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", str(TEST_PROFILE))
    monkeypatch.setattr(node_module, "run_node", lambda *a, **k: 0)
    assert node_module.main([]) == 0
    assert _heartbeat_ns(ET.parse(os.environ["FASTDDS_DEFAULT_PROFILES_FILE"]).getroot()) == [10_000_000]
