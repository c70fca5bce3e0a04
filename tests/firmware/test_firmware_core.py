"""The firmware core (firmware/core, C++) against the protocol document and the host's framing (issue 19).

The core's own unit tests run under CTest; here the same core, through the
fw_codec tool, is cross-checked against ahis_rig_bridge.core.framing in both
directions, and both against the example frames in docs/RIG_BRIDGE_PROTOCOL.md.
"""
from __future__ import annotations

import random
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from ahis_rig_bridge.core import framing as fr
from ahis_rig_bridge.core.crc import CHECK_VALUE, crc16_ccitt_false

REPO = Path(__file__).resolve().parents[2]
PROTOCOL_DOC = REPO / "docs" / "RIG_BRIDGE_PROTOCOL.md"
GENERATOR = REPO / "firmware" / "tools" / "gen_board_config.py"

COMMON_STATS = ("frames", "bytes_in", "bytes_skipped", "crc_errors", "partial_frames", "bad_version",
                "bad_length", "bad_type", "bad_counts", "rejected")


def test_core_unit_tests_pass_under_ctest(firmware_build):
    res = subprocess.run(["ctest", "--test-dir", str(firmware_build.build_dir), "--output-on-failure"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
    out = subprocess.run([str(firmware_build.core_tests)], capture_output=True, text=True)
    print(out.stdout.splitlines()[-1])
    assert out.returncode == 0 and " 0 failures" in out.stdout, out.stdout


def test_core_library_uses_no_dynamic_allocation(firmware_build):
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm (binutils) not found")
    undefined = subprocess.run([nm, "-C", "-u", str(firmware_build.core_library)], capture_output=True,
                               text=True, check=True).stdout
    forbidden = [s for s in ("operator new", "operator delete", "malloc", "calloc", "realloc", "free",
                             "__cxa_allocate_exception", "__cxa_throw") if re.search(rf"\b{re.escape(s)}\b", undefined)]
    assert not forbidden, f"the firmware core references {forbidden}:\n{undefined}"


def test_protocol_constants_agree_with_the_host_framing(codec):
    c = {k: int(v) for k, v in (w.split("=") for w in codec.ask("constants").split())}
    assert bytes((c["sync0"], c["sync1"])) == fr.SYNC
    expected = {"version": fr.PROTOCOL_VERSION, "adc_type": fr.ADC_FRAME, "command_type": fr.COMMAND_FRAME,
                "header": fr.HEADER_SIZE, "crc": fr.CRC_SIZE, "adc_fixed": fr.ADC_FIXED,
                "command_payload": fr.COMMAND_PAYLOAD, "min_channels": fr.MIN_CHANNELS,
                "max_channels": fr.MAX_CHANNELS, "counts_max": fr.COUNTS_MAX,
                "command_frame_size": fr.COMMAND_FRAME_SIZE, "flag_watchdog": fr.DEV_FLAG_COMMAND_WATCHDOG,
                "flag_overrun": fr.DEV_FLAG_ADC_OVERRUN, "flag_tx_overflow": fr.DEV_FLAG_TX_OVERFLOW,
                "flag_fault_latched": fr.DEV_FLAG_FAULT_LATCHED, "cmd_enable": fr.CMD_FLAG_MOTOR_ENABLE,
                "cmd_stop": fr.CMD_FLAG_STOP, "crc_check": CHECK_VALUE, "oversample": fr.DEVICE_OVERSAMPLING,
                "watchdog_ticks": round(fr.DEVICE_WATCHDOG_S * 1000),
                "max_lag_ticks": round(fr.DEVICE_MAX_COMMAND_LAG_S * 1000), "period_us": 1000}
    assert {k: c[k] for k in expected} == expected


def test_board_limits_are_the_host_limits_through_the_amplifiers(codec):
    from ahis_common.limits import MAX_MOTOR_SPEED_RAD_S
    from ahis_rig_bridge.config import load_bridge_config
    from ahis_rig_bridge.fake_device import default_config_path
    c = {k: int(v) for k, v in (w.split("=") for w in codec.ask("constants").split())}
    md = load_bridge_config(default_config_path()).scaling.motor_drive
    assert c["motor_zero"] == md.zero_counts()
    assert c["motor_max"] == md.to_counts(MAX_MOTOR_SPEED_RAD_S)[0]
    assert c["motor_min"] == md.to_counts(-MAX_MOTOR_SPEED_RAD_S)[0]
    # every motor word the host's gate can send (it clamps at ±MAX) is inside the board's limits
    assert c["motor_min"] <= md.to_counts(-MAX_MOTOR_SPEED_RAD_S * 0.999)[0] <= md.to_counts(
        MAX_MOTOR_SPEED_RAD_S * 0.999)[0] <= c["motor_max"]


def test_generated_board_config_is_current():
    res = subprocess.run([sys.executable, str(GENERATOR), "--check"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def _doc_examples() -> list[tuple[str, dict[str, object], bytes]]:
    text = PROTOCOL_DOC.read_text()
    block = text.split("### Example frames", 1)[1].split("```text", 1)[1].split("```", 1)[0]
    lines = [ln.strip() for ln in block.strip().splitlines() if ln.strip()]
    out = []
    for desc, hexline in zip(lines[::2], lines[1::2]):
        kind, *fields = desc.split()
        values: dict[str, object] = {}
        for f in fields:
            k, v = f.split("=")
            values[k] = tuple(int(x) for x in v.split(",")) if "," in v else int(v, 0)
        out.append((kind, values, bytes.fromhex(hexline)))
    return out


def test_protocol_document_examples_are_byte_exact_in_firmware_and_host(codec):
    examples = _doc_examples()
    assert len(examples) >= 4 and {k for k, _, _ in examples} == {"adc", "cmd"}
    for kind, v, data in examples:
        if kind == "adc":
            host = fr.encode_adc_frame(fr.AdcFrameData(sequence=v["sequence"], timestamp_us=v["timestamp_us"],
                                                       counts=v["counts"], flags=v["flags"]))
            fw = codec.ask(f"adc {v['flags']} {v['sequence']} {v['timestamp_us']} {' '.join(map(str, v['counts']))}")
            want = ("adc", v["flags"], v["sequence"], v["timestamp_us"], *v["counts"])
        else:
            host = fr.encode_command_frame(fr.CommandFrameData(sequence=v["sequence"], flags=v["flags"],
                                                               motor_speed_dac=v["motor_speed_dac"],
                                                               disturbance_dac=v["disturbance_dac"]))
            fw = codec.ask(f"cmd {v['flags']} {v['sequence']} {v['motor_speed_dac']} {v['disturbance_dac']}")
            want = ("cmd", v["flags"], v["sequence"], v["motor_speed_dac"], v["disturbance_dac"])
        assert host == data, f"host encoder vs document: {host.hex(' ')} != {data.hex(' ')}"
        assert bytes.fromhex(fw) == data, f"firmware encoder vs document: {fw} != {data.hex()}"
        assert codec.ask(f"new {kind}") == "ok"
        assert codec.feed(data) == [want]
        assert crc16_ccitt_false(data[2:-2]) == int.from_bytes(data[-2:], "little")


def test_crc_vectors_agree(codec):
    rng = random.Random(3)
    vectors = [b"123456789", b"", b"\x00", b"\xff" * 32] + [rng.randbytes(rng.randrange(1, 40)) for _ in range(50)]
    for v in vectors:
        assert int(codec.ask(f"crc {v.hex()}")) == crc16_ccitt_false(v), v.hex()
    assert int(codec.ask(f"crc {b'123456789'.hex()}")) == CHECK_VALUE


def _random_adc(rng: random.Random) -> fr.AdcFrameData:
    n = rng.randint(fr.MIN_CHANNELS, fr.MAX_CHANNELS)
    return fr.AdcFrameData(sequence=rng.getrandbits(32), timestamp_us=rng.getrandbits(32),
                           counts=tuple(rng.randint(0, 4095) for _ in range(n)), flags=rng.getrandbits(8))


def _random_cmd(rng: random.Random) -> fr.CommandFrameData:
    return fr.CommandFrameData(sequence=rng.getrandbits(32), motor_speed_dac=rng.randint(0, 4095),
                               disturbance_dac=rng.randint(0, 4095), flags=rng.getrandbits(8))


def test_random_frames_encode_identically_and_decode_across_implementations(codec):
    rng = random.Random(19)
    adc = [_random_adc(rng) for _ in range(200)]
    cmd = [_random_cmd(rng) for _ in range(200)]
    fw_adc = [bytes.fromhex(codec.ask(f"adc {f.flags} {f.sequence} {f.timestamp_us} {' '.join(map(str, f.counts))}"))
              for f in adc]
    fw_cmd = [bytes.fromhex(codec.ask(f"cmd {f.flags} {f.sequence} {f.motor_speed_dac} {f.disturbance_dac}"))
              for f in cmd]
    assert fw_adc == [fr.encode_adc_frame(f) for f in adc]
    assert fw_cmd == [fr.encode_command_frame(f) for f in cmd]
    # host-encoded → firmware decoder, firmware-encoded → host decoder
    codec.ask("new adc")
    got = codec.feed(b"".join(fr.encode_adc_frame(f) for f in adc))
    assert got == [("adc", f.flags, f.sequence, f.timestamp_us, *f.counts) for f in adc]
    codec.ask("new cmd")
    got = codec.feed(b"".join(fr.encode_command_frame(f) for f in cmd))
    assert got == [("cmd", f.flags, f.sequence, f.motor_speed_dac, f.disturbance_dac) for f in cmd]
    host = fr.StreamDecoder(expect=fr.COMMAND_FRAME)
    assert host.feed(b"".join(fw_cmd)) == cmd
    host = fr.StreamDecoder(expect=fr.ADC_FRAME)
    assert [(f.sequence, f.timestamp_us, f.counts, f.flags) for f in host.feed(b"".join(fw_adc))] == \
        [(f.sequence, f.timestamp_us, f.counts, f.flags) for f in adc]


def test_encoders_refuse_the_same_frames(codec):
    bad_adc = [(0, 1, 2, (1, 2, 3)), (0, 1, 2, (1,) * 9), (0, 1, 2, (4096, 0, 0, 0))]
    for flags, seq, ts, counts in bad_adc:
        assert codec.ask(f"adc {flags} {seq} {ts} {' '.join(map(str, counts))}") == "error"
        with pytest.raises(fr.FramingError):
            fr.encode_adc_frame(fr.AdcFrameData(sequence=seq, timestamp_us=ts, counts=counts, flags=flags))
    assert codec.ask("cmd 1 0 4096 0") == "error"
    with pytest.raises(fr.FramingError):
        fr.encode_command_frame(fr.CommandFrameData(sequence=0, motor_speed_dac=4096, disturbance_dac=0))


def _hostile_stream(rng: random.Random, make, encode, n_frames: int) -> bytes:
    """Valid frames mixed with garbage (sync bytes included), truncated, corrupted and foreign frames."""
    out = bytearray()
    for _ in range(n_frames):
        frame = bytearray(encode(make(rng)))
        r = rng.random()
        if r < 0.15:
            frame = frame[: rng.randrange(1, len(frame))]                     # truncated
        elif r < 0.3:
            frame[rng.randrange(2, len(frame))] ^= 1 << rng.randrange(8)     # one flipped bit
        elif r < 0.35:
            frame[2] = 2                                                     # wrong version
        elif r < 0.4:
            frame[4] = rng.randrange(256)                                    # wrong length
        out += frame
        if rng.random() < 0.3:
            out += bytes(rng.choice((0xA5, 0x5A, 0x01, 0x02, rng.randrange(256))) for _ in range(rng.randrange(12)))
    return bytes(out)


@pytest.mark.parametrize("kind", ["adc", "cmd"])
def test_decoders_agree_frame_for_frame_and_count_for_count_on_hostile_streams(codec, kind):
    rng = random.Random(190 + len(kind))
    if kind == "adc":
        stream = _hostile_stream(rng, _random_adc, fr.encode_adc_frame, 600)
        stream += _hostile_stream(rng, _random_cmd, fr.encode_command_frame, 30)    # the other direction's frames
        host = fr.StreamDecoder(expect=fr.ADC_FRAME)
        as_tuple = lambda f: ("adc", f.flags, f.sequence, f.timestamp_us, *f.counts)  # noqa: E731
    else:
        stream = _hostile_stream(rng, _random_cmd, fr.encode_command_frame, 1500)
        stream += _hostile_stream(rng, _random_adc, fr.encode_adc_frame, 30)
        host = fr.StreamDecoder(expect=fr.COMMAND_FRAME)
        as_tuple = lambda f: ("cmd", f.flags, f.sequence, f.motor_speed_dac, f.disturbance_dac)  # noqa: E731
    codec.ask(f"new {kind}")
    fw_frames, host_frames = [], []
    pos = 0
    while pos < len(stream):
        n = rng.randint(1, 64)       # the same random chunking for both
        chunk = stream[pos: pos + n]
        pos += n
        fw_frames += codec.feed(chunk)
        host_frames += [as_tuple(f) for f in host.feed(chunk)]
    assert fw_frames == host_frames
    fw_stats, host_stats = codec.stats(), host.stats.as_dict()
    print({k: fw_stats[k] for k in COMMON_STATS})
    assert {k: fw_stats[k] for k in COMMON_STATS} == {k: host_stats[k] for k in COMMON_STATS}
    for counter in ("crc_errors", "partial_frames", "bad_version", "bad_length", "bad_type"):
        assert fw_stats[counter] > 0, f"the stream exercised no {counter}"
    assert fw_stats["frames"] > 0


def test_core_cross_compiles_for_the_cortex_m3_without_libcalls_or_allocation(tmp_path):
    """The board's compiler flags on the board's CPU (skipped where arm-none-eabi-g++ is not installed:
    apt-get install gcc-arm-none-eabi libstdc++-arm-none-eabi-newlib)."""
    cxx, nm = shutil.which("arm-none-eabi-g++"), shutil.which("arm-none-eabi-nm")
    if cxx is None or nm is None:
        pytest.skip("arm-none-eabi-g++ not installed")
    core = REPO / "firmware" / "core"
    objects = []
    for src in sorted((core / "src").glob("*.cpp")):
        obj = tmp_path / (src.stem + ".o")
        res = subprocess.run([cxx, "-std=c++17", "-mcpu=cortex-m3", "-mthumb", "-Os", "-fno-exceptions",
                              "-fno-rtti", "-ffunction-sections", "-Wall", "-Wextra", "-Wconversion", "-Werror",
                              f"-I{core / 'include'}", "-c", str(src), "-o", str(obj)], capture_output=True, text=True)
        assert res.returncode == 0, f"{src.name}:\n{res.stderr}"
        objects.append(str(obj))
    undefined = subprocess.run([nm, "-C", "-u", *objects], capture_output=True, text=True, check=True).stdout
    # __atomic_* calls would mean atomics that are not lock-free on the M3 (unusable from an interrupt)
    bad = [ln.strip() for ln in undefined.splitlines()
           if re.search(r"__atomic_|__sync_|operator new|operator delete|\bmalloc\b|\bfree\b|__cxa_", ln)]
    assert not bad, f"the core needs {bad} on the Cortex-M3"
    size = shutil.which("arm-none-eabi-size")
    if size:
        print(subprocess.run([size, "-t", *objects], capture_output=True, text=True).stdout)
