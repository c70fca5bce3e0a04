"""Pure tests of the device-time → host-time stamping."""
from __future__ import annotations

from ahis_rig_bridge.core.clock import DeviceClock

MS = 1_000_000


def test_stamps_follow_the_device_clock_not_the_arrival_jitter():
    clk = DeviceClock(resync_s=0.05)
    host0 = 10_000 * MS
    arrivals = [0, 3, 1, 2, 5, 1, 1]          # ms of delivery jitter per frame
    stamps = [clk.stamp_ns(k * 1000, host0 + k * MS + j * MS) for k, j in enumerate(arrivals)]
    steps = [b - a for a, b in zip(stamps, stamps[1:])]
    assert steps == [MS] * len(steps)


def test_a_late_first_frame_is_corrected_by_a_faster_one_and_order_is_kept():
    clk = DeviceClock(resync_s=0.05)
    stamps = [clk.stamp_ns(0, 100 * MS + 20 * MS)]       # first frame 20 ms late
    for k in range(1, 40):                               # then every frame on time
        stamps.append(clk.stamp_ns(k * 1000, 100 * MS + k * MS))
    assert clk.resyncs == 1                              # the anchor moved once, to the on-time delivery
    assert all(b > a for a, b in zip(stamps, stamps[1:]))  # never backwards, even across the move
    assert stamps[-1] == 100 * MS + 39 * MS              # and then it is the sample time again


def test_drift_beyond_the_resync_limit_reanchors_and_wraparound_is_continuous():
    clk = DeviceClock(resync_s=0.05)
    top = (1 << 32) - 1000
    a = clk.stamp_ns(top, 5_000 * MS)
    b = clk.stamp_ns(0, 5_000 * MS + MS + 296)       # device µs counter wrapped (2^32 µs)
    assert 0 < b - a <= MS
    # from here every frame arrives 78 ms behind its stamp: drift once it lasts DRIFT_HOLD_S
    hold_ms = int(DeviceClock.DRIFT_HOLD_S * 1000)
    stamps = [clk.stamp_ns(k * 1000, 5_000 * MS + (k + 79) * MS) for k in range(1, hold_ms + 2)]
    assert clk.resyncs == 1                          # not at the first lagging frame: at the hold's end
    assert [y - x for x, y in zip(stamps[:-1], stamps[1:-1])] == [MS] * (len(stamps) - 2)   # sample times held
    assert stamps[-1] == 5_000 * MS + (hold_ms + 1 + 79) * MS                              # then re-anchored


def test_frames_read_late_in_one_batch_keep_their_sample_spacing():
    # the host stalls 200 ms and then reads 200 frames at once: they were sampled 1 ms apart,
    # and their stamps say so; a stall is not drift, so the anchor stays
    clk = DeviceClock(resync_s=0.05)
    host0 = 10_000 * MS
    on_time = [clk.stamp_ns(k * 1000, host0 + k * MS) for k in range(100)]
    late = clk.stamps_ns([k * 1000 for k in range(100, 300)], host0 + 300 * MS + 200 * MS)
    after = clk.stamps_ns([300 * 1000], host0 + 300 * MS + 201 * MS)
    stamps = on_time + late + after
    assert [b - a for a, b in zip(stamps, stamps[1:])] == [MS] * (len(stamps) - 1)
    assert clk.resyncs == 0


def test_device_time_stamps_are_the_device_clock_itself():
    clk = DeviceClock(resync_s=0.05)
    assert [clk.device_ns(k * 1000) for k in range(3)] == [0, MS, 2 * MS]


def test_device_and_host_stamps_keep_separate_orders():
    # one clock asked for both time bases: a host stamp (~1.7e18 ns) must not push the
    # device stamps, which start at 0, to "last host stamp + 1 ns", nor the other way round
    clk = DeviceClock(resync_s=0.05)
    host = 1_700_000_000 * 1000 * MS
    assert clk.stamp_ns(1000, host) == host
    assert clk.device_ns(2000) == 2 * MS
    assert clk.stamp_ns(3000, host + 2 * MS) == host + 2 * MS
    clk.reset()
    assert clk.device_ns(0) == 0
