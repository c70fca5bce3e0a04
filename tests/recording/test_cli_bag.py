"""`ahis bag info` and `ahis bag repair` as a user runs them."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from ahis_common.topics import topic
from ahis_sysid.bag import BagTopic, BagWriter

serialization = pytest.importorskip("rclpy.serialization")
AHIS = Path(__file__).resolve().parents[2] / "bin" / "ahis"


def run(*args):
    return subprocess.run([str(AHIS), *map(str, args)], capture_output=True, text=True, timeout=120)


def _killed_bag(tmp_path, n=500, flush_every=200):
    keys = ("adc", "step_marker")
    w = BagWriter(tmp_path, "run", [BagTopic(topic(k).name, topic(k).type_name, topic(k).qos) for k in keys],
                  chunk_size=1 << 20)
    for i in range(n):
        m = topic("adc").msg_class(sequence=i)
        w.write("/rig/adc", serialization.serialize_message(m), 10**9 + i * 10**6)
        if i % 100 == 99:
            mk = topic("step_marker").msg_class(step_index=i // 100, frequency_hz=1.0 + i // 100, periods=5,
                                                sample_count=100, frequencies_hz=[1.0 + i // 100], kind="stepped_sine")
            w.write("/experiment/step_marker", serialization.serialize_message(mk), 10**9 + i * 10**6)
        if (i + 1) % flush_every == 0:
            w.flush()
    dst = tmp_path / "killed"
    shutil.copytree(w.path, dst)   # as SIGKILL leaves it: the flushed chunks, no summary, no metadata
    w.close()
    return w.path, dst


def test_bag_info_lists_topics_counts_duration_and_steps(tmp_path):
    good, _killed = _killed_bag(tmp_path)
    res = run("bag", "info", good)
    assert res.returncode == 0, res.stderr
    assert "/rig/adc" in res.stdout and " 500 " in res.stdout
    assert "duration:  0.499 s" in res.stdout
    assert "steps (5, stepped_sine" in res.stdout


def test_bag_info_on_a_killed_bag_says_to_repair_then_repair_makes_it_readable(tmp_path):
    _good, killed = _killed_bag(tmp_path)
    res = run("bag", "info", killed)
    assert res.returncode == 1 and "bag repair" in res.stderr
    rep = run("bag", "repair", killed)
    assert rep.returncode == 0, rep.stderr
    assert "recovered 404 messages" in rep.stdout          # 400 adc + 4 markers in the two flushed chunks
    info = run("bag", "info", killed)
    assert info.returncode == 0 and "(repaired)" in info.stdout and "steps (4," in info.stdout


def test_bag_commands_fail_clearly_on_a_missing_bag(tmp_path):
    res = run("bag", "repair", tmp_path / "nope")
    assert res.returncode == 1 and "not a bag directory" in res.stderr
