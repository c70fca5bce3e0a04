"""Pure tests of the bridge framing: CRC, encode/decode, resynchronisation, rejection counters."""
from __future__ import annotations

import random

import pytest

from ahis_rig_bridge.core import framing as fr
from ahis_rig_bridge.core.crc import CHECK_VALUE, crc16_ccitt_false


def adc(seq: int, counts=(100, 2048, 1000, 4095)) -> bytes:
    return fr.encode_adc_frame(fr.AdcFrameData(sequence=seq, timestamp_us=seq * 1000, counts=counts))


def test_crc_is_ccitt_false_by_its_check_value():
    assert crc16_ccitt_false(b"123456789") == CHECK_VALUE == 0x29B1


def test_adc_frame_round_trips_through_the_decoder_in_any_chunking():
    stream = b"".join(adc(k, (k % 4096, 4095 - k % 4096, 7, 4000)) for k in range(200))
    rng = random.Random(1)
    dec = fr.StreamDecoder()
    got, pos = [], 0
    while pos < len(stream):
        step = rng.randint(1, 60)
        got += dec.feed(stream[pos:pos + step])
        pos += step
    assert [f.sequence for f in got] == list(range(200))
    assert got[17].counts == (17, 4095 - 17, 7, 4000)
    assert got[17].timestamp_us == 17000
    assert dec.stats.rejected == 0 and dec.stats.bytes_skipped == 0 and dec.stats.sequence_gaps == 0


def test_command_frame_round_trips_and_is_rejected_by_the_host_side_decoder():
    data = fr.encode_command_frame(fr.CommandFrameData(sequence=42, motor_speed_dac=3000, disturbance_dac=2048,
                                                       flags=fr.CMD_FLAG_MOTOR_ENABLE))
    (cmd,) = fr.StreamDecoder(expect=fr.COMMAND_FRAME).feed(data)
    assert (cmd.sequence, cmd.motor_speed_dac, cmd.disturbance_dac, cmd.flags) == (42, 3000, 2048, 1)
    host = fr.StreamDecoder(expect=fr.ADC_FRAME)
    assert host.feed(data) == [] and host.stats.bad_type == 1
    assert len(data) == fr.COMMAND_FRAME_SIZE


def test_frames_with_eight_channels_are_accepted():
    data = fr.encode_adc_frame(fr.AdcFrameData(1, 0, tuple(range(8))))
    (f,) = fr.StreamDecoder().feed(data)
    assert f.counts == tuple(range(8)) and len(data) == fr.adc_frame_size(8)


@pytest.mark.parametrize("bad", [dict(counts=(1, 2, 3)), dict(counts=(0, 0, 0, 4096)), dict(counts=(0, 0, 0, -1))])
def test_encoder_refuses_what_the_format_cannot_carry(bad):
    with pytest.raises(fr.FramingError):
        fr.encode_adc_frame(fr.AdcFrameData(sequence=0, timestamp_us=0, **bad))


def test_corrupted_byte_rejects_that_frame_only_and_counts_a_crc_error():
    frames = [bytearray(adc(k)) for k in range(10)]
    frames[4][fr.HEADER_SIZE + 6] ^= 0x5A        # timestamp byte: header still plausible
    dec = fr.StreamDecoder()
    got = dec.feed(b"".join(frames))
    assert [f.sequence for f in got] == [0, 1, 2, 3, 5, 6, 7, 8, 9]
    assert dec.stats.crc_errors == 1 and dec.stats.rejected == 1
    # the lost sample is also a sequence gap of one frame
    assert dec.stats.sequence_gaps == 1 and dec.stats.frames_lost == 1


def test_partial_frame_followed_by_a_whole_one_counts_as_partial_and_resynchronises():
    whole = [adc(k) for k in range(6)]
    stream = whole[0] + whole[1] + whole[2][:11] + whole[3] + whole[4] + whole[5]
    dec = fr.StreamDecoder()
    got = dec.feed(stream)
    assert [f.sequence for f in got] == [0, 1, 3, 4, 5]
    assert dec.stats.partial_frames == 1 and dec.stats.crc_errors == 0


def test_bad_version_and_bad_length_are_counted_and_skipped():
    good = adc(1)
    v = bytearray(adc(0)); v[2] = 9                  # version 9
    ln = bytearray(adc(2)); ln[4] = 10               # impossible ADC payload length
    dec = fr.StreamDecoder()
    got = dec.feed(bytes(v) + good + bytes(ln) + adc(3))
    assert [f.sequence for f in got] == [1, 3]
    assert dec.stats.bad_version == 1 and dec.stats.bad_length == 1


def test_counts_above_twelve_bits_are_rejected_even_with_a_good_crc():
    import struct
    body = bytes((fr.PROTOCOL_VERSION, fr.ADC_FRAME, 17)) + struct.pack("<BII4H", 0, 5, 0, 1, 2, 3, 0x1000)
    data = fr.SYNC + body + struct.pack("<H", crc16_ccitt_false(body))
    dec = fr.StreamDecoder()
    assert dec.feed(data) == [] and dec.stats.bad_counts == 1


def test_garbage_between_frames_is_skipped_without_losing_frames():
    rng = random.Random(7)
    parts = []
    for k in range(50):
        parts.append(bytes(rng.randrange(256) for _ in range(rng.randint(0, 9))).replace(b"\xa5", b"\x00"))
        parts.append(adc(k))
    dec = fr.StreamDecoder()
    got = dec.feed(b"".join(parts))
    assert [f.sequence for f in got] == list(range(50))
    assert dec.stats.bytes_skipped == sum(len(p) for p in parts[0::2])


def test_random_corruption_never_yields_a_frame_that_was_not_sent():
    """A flipped byte anywhere must never produce a wrong frame (CRC-16 catches single-byte errors)."""
    rng = random.Random(3)
    sent = {k: adc(k, (k, k + 1, k + 2, k + 3)) for k in range(300)}
    stream = bytearray()
    for k, data in sent.items():
        data = bytearray(data)
        if k % 3 == 0:
            i = rng.randrange(len(data))
            data[i] ^= rng.randrange(1, 256)
        stream += data
    dec = fr.StreamDecoder()
    got = dec.feed(bytes(stream))
    for f in got:
        assert f.counts == (f.sequence, f.sequence + 1, f.sequence + 2, f.sequence + 3)
    # every untouched frame is delivered: resync loses nothing beyond the corrupted frame
    assert {f.sequence for f in got} >= {k for k in sent if k % 3}
    assert dec.stats.rejected >= 1


def test_sequence_gaps_wraparound_and_resets_are_counted():
    dec = fr.StreamDecoder()
    seqs = [2**32 - 2, 2**32 - 1, 0, 1, 5, 6, 2]
    dec.feed(b"".join(adc(s) for s in seqs))
    assert dec.stats.sequence_gaps == 1 and dec.stats.frames_lost == 3
    assert dec.stats.sequence_resets == 1


def test_flush_counts_a_pending_frame_as_partial():
    dec = fr.StreamDecoder()
    dec.feed(adc(0) + adc(1)[:10])
    assert dec.pending == 10
    dec.flush()
    assert dec.stats.partial_frames == 1 and dec.pending == 0
