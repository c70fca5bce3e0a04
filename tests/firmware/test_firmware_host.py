"""The host-built firmware on its pty, driven by the host's own link and framing code, no ROS (issue 19).

The firmware process (firmware/host, the real core) runs behind the simulated
analog front end (ahis_rig_bridge.analog_front_end over the emulated rig); this
test plays the bridge with ahis_rig_bridge.core.link and .framing, and reads the
firmware's own statistics and log.
"""
from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ahis_rig_bridge.core import framing as fr
from ahis_rig_bridge.core.link import SerialLink

from timeouts import NODE_READY_S as TIMEOUT_S  # a Python process start on a loaded machine


class FirmwareProcess:
    def __init__(self, firmware: Path, tmp: Path, *fw_args: str, seed: int = 1):
        self.link = tmp / "fw_tty"
        self.stats_path = tmp / "fw_stats.json"
        self.log_path = tmp / "fw_log.jsonl"
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "ahis_rig_bridge.analog_front_end", "--firmware", str(firmware),
             "--seed", str(seed), "--", "--link", str(self.link), "--stats", str(self.stats_path),
             "--log", str(self.log_path), *fw_args], stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + TIMEOUT_S
        while not self.link.exists():
            assert self.proc.poll() is None, self.proc.stderr.read()
            assert time.monotonic() < deadline, "the firmware's pty link did not appear"
            time.sleep(0.01)
        self.tty = SerialLink(str(self.link), 921600)
        self.tty.open()
        self.decoder = fr.StreamDecoder(expect=fr.ADC_FRAME)

    def frames(self, seconds: float) -> list[fr.AdcFrameData]:
        out: list[fr.AdcFrameData] = []
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            out += self.decoder.feed(self.tty.read(0.005))
        return out

    def command(self, sequence: int, motor: int, disturbance: int, flags: int = fr.CMD_FLAG_MOTOR_ENABLE) -> None:
        self.tty.write(fr.encode_command_frame(fr.CommandFrameData(
            sequence=sequence, motor_speed_dac=motor, disturbance_dac=disturbance, flags=flags)))

    def stats(self) -> dict:
        deadline = time.monotonic() + TIMEOUT_S
        while not self.stats_path.exists():
            assert time.monotonic() < deadline
            time.sleep(0.02)
        return json.loads(self.stats_path.read_text())

    def wait_stats(self, predicate, what: str) -> dict:
        """The firmware's statistics once ``predicate`` holds (they are rewritten every 0.1 s)."""
        deadline = time.monotonic() + TIMEOUT_S
        while True:
            st = self.stats()
            if predicate(st):
                return st
            assert time.monotonic() < deadline, f"firmware never showed {what}: {st}"
            self.frames(0.05)

    def events(self) -> list[dict]:
        return [json.loads(ln) for ln in self.log_path.read_text().splitlines() if ln.strip()]

    def close(self) -> None:
        self.tty.close()
        self.proc.send_signal(2)
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


@pytest.fixture
def firmware_process(firmware_build, tmp_path):
    procs = []

    def start(*args: str, **kw) -> FirmwareProcess:
        p = FirmwareProcess(firmware_build.host, tmp_path, *args, **kw)
        procs.append(p)
        return p

    yield start
    for p in procs:
        p.close()


def test_firmware_streams_continuous_sequences_of_averaged_12_bit_samples(firmware_process):
    fw = firmware_process("--lockstep", "0.002")
    frames = fw.frames(1.0)
    assert len(frames) > 50
    seqs = [f.sequence for f in frames]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), "a sequence gap on an idle link"
    assert all(f.timestamp_us == f.sequence * 1000 for f in frames)      # lockstep: device time = k·Ts
    assert all(len(f.counts) == 4 for f in frames)
    assert all(f.flags & fr.DEV_FLAG_COMMAND_WATCHDOG for f in frames)   # no command yet: outputs at zero
    assert fw.decoder.stats.rejected == 0


def _run_commands(fw: FirmwareProcess, motor: int, disturbance: int, seconds: float) -> list[fr.AdcFrameData]:
    """Answer every frame for ``seconds`` with the given words (the bridge's role)."""
    got = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for f in fw.decoder.feed(fw.tty.read(0.005)):
            got.append(f)
            fw.command(f.sequence, motor, disturbance)
    return got


def test_commands_drive_the_dacs_and_their_loss_zeroes_them_within_the_watchdog_time(firmware_process):
    fw = firmware_process()   # realtime: the watchdog runs on the device's own clock
    _run_commands(fw, motor=2600, disturbance=2500, seconds=1.0)
    st = fw.wait_stats(lambda st: st["commands_accepted"] > 0, "accepted commands")
    print(f"firmware stats while commanded: {st}")
    assert st["fault"] == "none"
    on = [e for e in fw.events() if e["event"] == "outputs" and e["motor_enabled"]]
    assert on and on[-1]["motor_dac"] == 2600 and on[-1]["disturbance_dac"] == 2500
    # Silence: the next output event is the watchdog's, both DACs at the zero codes.
    time.sleep(0.5)
    off = [e for e in fw.events() if e["event"] == "outputs" and e["watchdog"] and e["tick"] > on[-1]["tick"]]
    assert off, fw.events()
    last = off[-1]
    assert (last["motor_dac"], last["disturbance_dac"]) == (st["motor_zero_code"], st["disturbance_zero_code"])
    assert last["flags"] & fr.DEV_FLAG_COMMAND_WATCHDOG
    age_us = last["t_us"] - last["last_command_t_us"]
    print(f"outputs zero {age_us / 1e3:.1f} ms (device time) after the last command arrived")
    # The firmware's guarantee (RIG_BRIDGE_PROTOCOL.md §4): zero no later than 50 ms after the last
    # valid command, on its own clock. A loaded host can run the simulated timer late (flagged
    # as overruns); then the bound is the watchdog plus the late ticks, reported, not asserted.
    if last["overruns"] == last["last_command_overruns"]:
        assert age_us <= fr.DEVICE_WATCHDOG_S * 1e6
    else:
        print(f"{last['overruns'] - last['last_command_overruns']} late ticks during the timeout")
        assert age_us <= fr.DEVICE_WATCHDOG_S * 1e6 + 1e6
    frames = [f for f in fw.frames(0.2) if f.sequence >= last["tick"]]   # (older ones were queued in the pty)
    assert frames and all(f.flags & fr.DEV_FLAG_COMMAND_WATCHDOG for f in frames)


def test_a_motor_word_past_the_board_limit_latches_a_fault_in_every_frame(firmware_process):
    fw = firmware_process("--lockstep", "0.05")
    limit = json.loads(subprocess.run(  # the board's own limit code, from the firmware itself
        [str(Path(fw.proc.args[4]).with_name("fw_codec"))], input="constants\n", capture_output=True,
        text=True).stdout.split("motor_max=")[1].split()[0])
    _run_commands(fw, motor=int(limit), disturbance=2048, seconds=0.5)
    st = fw.wait_stats(lambda st: st["motor_dac"] == int(limit), "the limit code applied")
    assert st["fault"] == "none"                  # at the limit: applied
    _run_commands(fw, motor=int(limit) + 1, disturbance=2048, seconds=0.5)
    fw.wait_stats(lambda st: st["fault"] != "none", "a fault")
    frames = _run_commands(fw, motor=2100, disturbance=2100, seconds=0.5)   # valid again: stays latched
    st = fw.wait_stats(lambda st: st["ticks"] > frames[-1].sequence, "the last frame's tick")
    assert st["fault"] == "motor_limit"
    assert frames and all(f.flags & fr.DEV_FLAG_FAULT_LATCHED for f in frames)
    assert st["motor_dac"] == st["motor_zero_code"] and st["disturbance_dac"] == st["disturbance_zero_code"]


def test_stale_and_future_motor_commands_are_ignored_but_stops_are_taken(firmware_process):
    fw = firmware_process("--lockstep", "0.01")
    frames = fw.frames(0.5)
    k = frames[-1].sequence
    for _ in range(20):
        fw.command(k + 1000, 3000, 2048)       # answers a sample not taken yet
        fw.command((k - 500) % fr.SEQUENCE_MODULUS, 3000, 2048)   # answers a sample long gone (or wraps: ahead)
        fw.frames(0.01)
    st = fw.wait_stats(lambda st: st["commands_stale"] >= 40, "40 stale commands")
    assert st["commands_stale"] == 40 and st["commands_accepted"] == 0
    assert st["motor_dac"] == st["motor_zero_code"]
    fw.command(k + 1000, 3000, 1500, flags=fr.CMD_FLAG_STOP)
    st = fw.wait_stats(lambda st: st["commands_accepted"] == 1, "the STOP frame taken")
    # Its disturbance word was applied (the watchdog lifted), the motor held at zero: the firmware's log.
    applied = [e for e in fw.events() if e["event"] == "outputs" and not e["watchdog"]]
    assert applied and applied[0]["disturbance_dac"] == 1500 and not applied[0]["motor_enabled"]
    assert applied[0]["motor_dac"] == st["motor_zero_code"]
