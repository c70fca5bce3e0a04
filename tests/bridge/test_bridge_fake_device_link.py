"""The fake device on a real pseudo-terminal, read through the bridge's SerialLink and decoder (no ROS)."""
from __future__ import annotations

import time
from pathlib import Path

import pytest

from ahis_rig_bridge.config import load_bridge_config
from ahis_rig_bridge.core import framing as fr
from ahis_rig_bridge.core.link import LinkLost, SerialLink
from ahis_rig_bridge.fake_device import FakeDevice

CONFIG = Path(__file__).resolve().parents[2] / "ros2_ws/src/ahis_rig_bridge/config/rig_bridge.yaml"


@pytest.fixture
def device(tmp_path):
    cfg = load_bridge_config(CONFIG)
    dev = FakeDevice(tmp_path / "rig_tty", cfg.scaling).start()
    yield dev, cfg
    dev.stop()


def read_frames(link: SerialLink, dec: fr.StreamDecoder, n: int, timeout_s: float = 10.0) -> list:
    out, deadline = [], time.monotonic() + timeout_s
    while len(out) < n:
        assert time.monotonic() < deadline, f"only {len(out)} of {n} frames within {timeout_s} s"
        out += dec.feed(link.read(0.01))
    return out


def test_fake_device_streams_consecutive_frames_through_the_link(device):
    dev, cfg = device
    link = SerialLink(str(dev.link_path), cfg.baud)
    link.open()
    dec = fr.StreamDecoder()
    frames = read_frames(link, dec, 200)
    seqs = [f.sequence for f in frames]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    assert dec.stats.rejected == 0
    link.close()


def test_injected_faults_are_rejected_and_counted(device):
    dev, cfg = device
    link = SerialLink(str(dev.link_path), cfg.baud)
    link.open()
    dec = fr.StreamDecoder()
    read_frames(link, dec, 20)
    dev.inject_corrupt(3)
    dev.inject_partial(2)
    read_frames(link, dec, 50)
    dev.inject_gap(4)
    read_frames(link, dec, 50)
    assert dec.stats.crc_errors == 3
    assert dec.stats.partial_frames == 2
    # 3 corrupt + 2 partial frames are each one lost sample; the injected gap skips 4
    assert dec.stats.frames_lost == 3 + 2 + 4
    link.close()


def test_unplug_raises_link_lost_and_replug_is_a_new_tty_that_streams_again(device):
    dev, cfg = device
    link = SerialLink(str(dev.link_path), cfg.baud)
    link.open()
    read_frames(link, fr.StreamDecoder(), 10)
    dev.unplug()
    with pytest.raises(LinkLost):
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline:
            link.read(0.01)
            link.check_present()
    link.close()
    with pytest.raises(LinkLost, match="cannot open"):
        link.open()
    dev.replug()
    link.open()
    frames = read_frames(link, fr.StreamDecoder(), 10)
    assert frames
    link.close()


def test_device_applies_received_commands_and_zeros_them_after_its_watchdog(device):
    dev, cfg = device
    link = SerialLink(str(dev.link_path), cfg.baud)
    link.open()
    drive = cfg.scaling.motor_drive
    counts, _ = drive.to_counts(30.0)
    cmd = fr.encode_command_frame(fr.CommandFrameData(1, counts, cfg.scaling.disturbance.zero_counts(),
                                                      fr.CMD_FLAG_MOTOR_ENABLE))
    deadline = time.monotonic() + 5
    while dev.stats.commands_applied < 20:
        assert time.monotonic() < deadline
        link.write(cmd)
        link.read(0.002)
    # tolerance: one DAC count of drive resolution
    assert abs(dev.stats.motor_speed_rad_s - 30.0) <= drive.si_per_count
    deadline = time.monotonic() + 5
    while dev.stats.motor_speed_rad_s != 0.0:
        assert time.monotonic() < deadline, "device watchdog did not zero the motor"
        link.read(0.01)
    link.close()


def test_lockstep_device_waits_for_the_command_answering_each_frame(tmp_path):
    cfg = load_bridge_config(CONFIG)
    dev = FakeDevice(tmp_path / "rig_tty", cfg.scaling, lockstep_timeout_s=0.3).start()
    try:
        link = SerialLink(str(dev.link_path), cfg.baud)
        link.open()
        dec = fr.StreamDecoder()
        zero_m, zero_d = cfg.scaling.motor_drive.zero_counts(), cfg.scaling.disturbance.zero_counts()
        answered = []
        t0 = time.monotonic()
        while len(answered) < 50:
            assert time.monotonic() - t0 < 20, "lockstep device did not advance on answered frames"
            for f in dec.feed(link.read(0.01)):
                link.write(fr.encode_command_frame(fr.CommandFrameData(f.sequence, zero_m, zero_d,
                                                                       fr.CMD_FLAG_MOTOR_ENABLE)))
                answered.append(f.sequence)
        seqs = answered[-40:]
        assert seqs == list(range(seqs[0], seqs[0] + 40))
        # unanswered, it only advances on its timeout (0.3 s per frame): far fewer than 1 kHz
        n0 = dev.stats.frames_sent
        time.sleep(0.9)
        assert dev.stats.frames_sent - n0 <= 5
        assert dev.stats.lockstep_timeouts >= 1
        link.close()
    finally:
        dev.stop()


def test_a_frame_the_tty_cannot_finish_raises_link_lost_within_the_bound():
    # nobody reads the other end but a quarter frame now and then: a whole frame is refused
    # (counted) while there is no room at all; when there is room for part of one, that part goes
    # out and the rest must not block the caller unbounded
    import os
    import pty
    master, slave = pty.openpty()
    link = SerialLink(os.ttyname(slave), 115200)
    link.open()
    frame = bytes(range(200))
    lost, longest_s = None, 0.0
    try:
        for _ in range(10_000):
            started = time.monotonic()
            try:
                if not link.write(frame):
                    os.read(master, len(frame) // 4)
            except LinkLost as exc:
                lost = exc
                break
            finally:
                longest_s = max(longest_s, time.monotonic() - started)
        assert lost is not None and "mid-frame" in str(lost)
        # the bound (10 ms) plus one select wait and scheduling slack on a loaded machine
        assert longest_s < 1.0
    finally:
        link.close()
        os.close(master)
        os.close(slave)
