// Unit tests of the firmware core (host build; run by CTest and by tests/firmware via pytest).
// Self-contained (no test framework to download): each TEST is a function, CHECK counts failures.
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <random>
#include <vector>

#include "ahis_fw/crc16.hpp"
#include "ahis_fw/firmware.hpp"
#include "ahis_fw/framing.hpp"

using namespace ahis_fw;

static int g_failures = 0;
static int g_checks = 0;
#define CHECK(cond)                                                                 \
    do {                                                                            \
        ++g_checks;                                                                 \
        if (!(cond)) {                                                              \
            ++g_failures;                                                           \
            std::printf("  FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);           \
        }                                                                           \
    } while (0)
#define CHECK_EQ(a, b)                                                              \
    do {                                                                            \
        ++g_checks;                                                                 \
        long long va_ = (long long)(a), vb_ = (long long)(b);                       \
        if (va_ != vb_) {                                                           \
            ++g_failures;                                                           \
            std::printf("  FAIL %s:%d: %s == %s (%lld vs %lld)\n", __FILE__, __LINE__, #a, #b, va_, vb_); \
        }                                                                           \
    } while (0)

struct TestCase { const char* name; void (*fn)(); };
static std::vector<TestCase>& registry() { static std::vector<TestCase> r; return r; }
struct Register { Register(const char* n, void (*f)()) { registry().push_back({n, f}); } };
#define TEST(name) static void name(); static Register reg_##name(#name, name); static void name()

// ---------------------------------------------------------------- helpers
static std::vector<uint8_t> adc_bytes(uint32_t seq, uint32_t ts, std::vector<uint16_t> counts, uint8_t flags = 0) {
    AdcFrame f;
    f.flags = flags; f.sequence = seq; f.timestamp_us = ts; f.n_channels = uint8_t(counts.size());
    for (size_t i = 0; i < counts.size(); ++i) f.counts[i] = counts[i];
    uint8_t out[kMaxAdcFrameSize];
    size_t n = encode_adc_frame(f, out, sizeof out);
    return std::vector<uint8_t>(out, out + n);
}

static std::vector<uint8_t> cmd_bytes(uint8_t flags, uint32_t seq, uint16_t motor, uint16_t dist) {
    CommandFrame f{flags, seq, motor, dist};
    uint8_t out[kCommandFrameSize];
    size_t n = encode_command_frame(f, out, sizeof out);
    return std::vector<uint8_t>(out, out + n);
}

struct Collected { std::vector<DecodedFrame> frames; };
static Collected feed_all(FrameDecoder& d, const std::vector<uint8_t>& bytes, size_t chunk = 0) {
    Collected c;
    auto sink = [&](const DecodedFrame& f) { c.frames.push_back(f); };
    if (chunk == 0) { d.feed(bytes.data(), bytes.size(), sink); return c; }
    for (size_t i = 0; i < bytes.size(); i += chunk) d.feed(bytes.data() + i, std::min(chunk, bytes.size() - i), sink);
    return c;
}

// A board test bench: ticks the firmware with constant conversions, the transmitter always free.
struct Bench {
    Config cfg = default_config();
    Firmware fw{cfg};
    uint32_t now_us = 0;
    std::vector<uint16_t> conv;
    Bench() : conv(size_t(cfg.n_channels) * cfg.oversample, 2048) {}
    explicit Bench(const Config& c) : cfg(c), fw(c), conv(size_t(c.n_channels) * c.oversample, 2048) {}
    const TickResult& tick(bool tx_free = true) {
        const TickResult& r = fw.on_tick(now_us, conv.data(), tx_free);
        now_us += cfg.period_us;
        return r;
    }
    void send(uint8_t flags, uint32_t seq, uint16_t motor, uint16_t dist) {
        auto b = cmd_bytes(flags, seq, motor, dist);
        fw.on_rx_bytes(b.data(), b.size());
    }
    // A command answering the latest sample.
    void answer(uint16_t motor, uint16_t dist, uint8_t flags = kCmdFlagMotorEnable) {
        send(flags, fw.samples_taken() - 1, motor, dist);
    }
};

// ---------------------------------------------------------------- CRC
TEST(crc_check_value_of_123456789_is_0x29b1) {
    const uint8_t s[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
    CHECK_EQ(crc16_ccitt_false(s, 9), 0x29B1);
    CHECK_EQ(crc16_ccitt_false_bitwise(s, 9), 0x29B1);
    CHECK_EQ(crc16_ccitt_false(s, 0), 0xFFFF);  // init value, no bytes
}

TEST(crc_table_matches_the_documents_bit_loop_and_chains_over_chunks) {
    std::mt19937 rng(1);
    for (int trial = 0; trial < 200; ++trial) {
        std::vector<uint8_t> b(rng() % 64);
        for (auto& x : b) x = uint8_t(rng());
        uint16_t whole = crc16_ccitt_false(b.data(), b.size());
        CHECK_EQ(whole, crc16_ccitt_false_bitwise(b.data(), b.size()));
        size_t cut = b.empty() ? 0 : rng() % b.size();
        CHECK_EQ(crc16_ccitt_false(b.data() + cut, b.size() - cut, crc16_ccitt_false(b.data(), cut)), whole);
    }
}

// ---------------------------------------------------------------- framing
TEST(adc_frame_layout_is_little_endian_with_crc_over_version_to_payload_end) {
    auto b = adc_bytes(0x04030201u, 0x08070605u, {1, 2, 3, 4095}, 0x05);
    CHECK_EQ(b.size(), 24u);
    CHECK_EQ(b[0], 0xA5); CHECK_EQ(b[1], 0x5A); CHECK_EQ(b[2], 1); CHECK_EQ(b[3], 1); CHECK_EQ(b[4], 17);
    CHECK_EQ(b[5], 0x05);
    CHECK_EQ(b[6], 0x01); CHECK_EQ(b[9], 0x04); CHECK_EQ(b[10], 0x05); CHECK_EQ(b[13], 0x08);
    CHECK_EQ(b[14], 1); CHECK_EQ(b[15], 0); CHECK_EQ(b[20], 0xFF); CHECK_EQ(b[21], 0x0F);
    CHECK_EQ(get_u16(&b[22]), crc16_ccitt_false(&b[2], 20));
}

TEST(encoders_refuse_what_the_format_cannot_carry) {
    uint8_t out[64];
    AdcFrame f;
    f.n_channels = 3;
    CHECK_EQ(encode_adc_frame(f, out, sizeof out), 0u);
    f.n_channels = 9;
    CHECK_EQ(encode_adc_frame(f, out, sizeof out), 0u);
    f.n_channels = 8;
    CHECK_EQ(encode_adc_frame(f, out, sizeof out), 32u);
    CHECK_EQ(encode_adc_frame(f, out, 31), 0u);  // never past the caller's buffer
    f.counts[7] = 4096;
    CHECK_EQ(encode_adc_frame(f, out, sizeof out), 0u);
    CommandFrame c{0, 0, 4096, 0};
    CHECK_EQ(encode_command_frame(c, out, sizeof out), 0u);
    c.motor_speed_dac = 4095;
    CHECK_EQ(encode_command_frame(c, out, 15), 0u);
    CHECK_EQ(encode_command_frame(c, out, 16), 16u);
}

TEST(decoder_round_trips_both_frame_types_in_any_chunking) {
    std::vector<uint8_t> stream;
    for (uint32_t k = 0; k < 20; ++k) {
        auto b = adc_bytes(k, k * 1000, {uint16_t(k), 4095, 0, uint16_t(100 + k), 7}, uint8_t(k & 7));
        stream.insert(stream.end(), b.begin(), b.end());
    }
    for (size_t chunk : {0, 1, 3, 7, 64}) {
        FrameDecoder d(kAdcFrameType);
        auto c = feed_all(d, stream, chunk);
        CHECK_EQ(c.frames.size(), 20u);
        for (uint32_t k = 0; k < c.frames.size(); ++k) {
            CHECK_EQ(c.frames[k].adc.sequence, k);
            CHECK_EQ(c.frames[k].adc.n_channels, 5);
            CHECK_EQ(c.frames[k].adc.counts[3], 100 + k);
            CHECK_EQ(c.frames[k].adc.flags, k & 7);
        }
        CHECK_EQ(d.stats().rejected(), 0u);
        CHECK_EQ(d.stats().bytes_skipped, 0u);
    }
    FrameDecoder d(kCommandFrameType);
    auto c = feed_all(d, cmd_bytes(3, 77, 4095, 0), 1);
    CHECK_EQ(c.frames.size(), 1u);
    CHECK_EQ(c.frames[0].command.sequence, 77u);
    CHECK_EQ(c.frames[0].command.motor_speed_dac, 4095);
}

TEST(decoder_resyncs_after_random_garbage_and_counts_what_it_dropped) {
    std::mt19937 rng(7);
    int expected = 0;
    std::vector<uint8_t> stream;
    for (int i = 0; i < 300; ++i) {
        size_t junk = rng() % 40;
        for (size_t j = 0; j < junk; ++j) {
            uint8_t x = uint8_t(rng());
            stream.push_back(x == 0xA5 ? 0x00 : x);  // no sync byte in the garbage: every frame must survive
        }
        auto b = cmd_bytes(uint8_t(rng() & 3), uint32_t(i), uint16_t(rng() % 4096), uint16_t(rng() % 4096));
        stream.insert(stream.end(), b.begin(), b.end());
        ++expected;
    }
    FrameDecoder d(kCommandFrameType);
    auto c = feed_all(d, stream, 5);
    CHECK_EQ(c.frames.size(), size_t(expected));
    for (size_t i = 0; i < c.frames.size(); ++i) CHECK_EQ(c.frames[i].command.sequence, i);
    CHECK_EQ(d.stats().bytes_skipped + d.stats().frames * kCommandFrameSize, stream.size());
    CHECK(d.pending() <= kMaxFrameSize);
}

TEST(decoder_survives_garbage_full_of_sync_words_without_overflowing) {
    std::mt19937 rng(11);
    std::vector<uint8_t> junk(20000);
    for (auto& x : junk) { uint32_t r = rng() % 4; x = r == 0 ? 0xA5 : r == 1 ? 0x5A : r == 2 ? 1 : uint8_t(rng()); }
    auto good = cmd_bytes(1, 42, 2048, 2048);
    junk.insert(junk.end(), good.begin(), good.end());
    FrameDecoder d(kCommandFrameType);
    auto c = feed_all(d, junk, 13);
    CHECK(!c.frames.empty());
    CHECK_EQ(c.frames.back().command.sequence, 42u);
    CHECK(d.pending() <= kMaxFrameSize);
}

TEST(decoder_counts_truncated_frames_as_partial_and_keeps_the_next_frame) {
    auto a = cmd_bytes(1, 1, 100, 200), b = cmd_bytes(1, 2, 300, 400);
    for (size_t cut = 6; cut < a.size(); ++cut) {  // cut after the header: the length is known
        std::vector<uint8_t> s(a.begin(), a.begin() + long(cut));
        s.insert(s.end(), b.begin(), b.end());
        FrameDecoder d(kCommandFrameType);
        auto c = feed_all(d, s, 1);
        CHECK_EQ(c.frames.size(), 1u);
        if (!c.frames.empty()) CHECK_EQ(c.frames[0].command.sequence, 2u);
        // "Partial" needs the whole new sync word inside the cut frame's 16-byte span; a frame
        // missing only its last byte has just 0xA5 of it there and counts as a CRC error (as on the host).
        const bool sync_inside = cut + 2 <= a.size();
        CHECK_EQ(d.stats().partial_frames, sync_inside ? 1u : 0u);
        CHECK_EQ(d.stats().crc_errors, sync_inside ? 0u : 1u);
        CHECK_EQ(d.stats().rejected(), 1u);
    }
}

TEST(decoder_classifies_each_rejection_exactly_once) {
    auto good = cmd_bytes(1, 5, 10, 20);
    struct Case { const char* what; int offset; uint8_t value; uint32_t DecoderStats::*counter; };
    const Case cases[] = {
        {"crc", 8, 0x77, &DecoderStats::crc_errors},
        {"version", 2, 2, &DecoderStats::bad_version},
        {"type", 3, 0x01, &DecoderStats::bad_type},   // an ADC frame sent to the device
        {"type", 3, 0x09, &DecoderStats::bad_type},
        {"length", 4, 10, &DecoderStats::bad_length},
    };
    for (const Case& k : cases) {
        auto bad = good;
        bad[size_t(k.offset)] = k.value;
        std::vector<uint8_t> s = bad;
        s.insert(s.end(), good.begin(), good.end());
        FrameDecoder d(kCommandFrameType);
        auto c = feed_all(d, s);
        CHECK_EQ(c.frames.size(), 1u);
        CHECK_EQ(d.stats().*k.counter, 1u);
        CHECK_EQ(d.stats().rejected(), 1u);
    }
    // A word above 12 bits with a valid CRC: bad counts.
    uint8_t raw[kCommandFrameSize];
    CommandFrame f{1, 5, 0, 0};
    encode_command_frame(f, raw, sizeof raw);
    put_u16(raw + 5 + 5, 0x1000);
    put_u16(raw + 14, crc16_ccitt_false(raw + 2, 12));
    FrameDecoder d(kCommandFrameType);
    d.feed(raw, sizeof raw, [](const DecodedFrame&) {});
    CHECK_EQ(d.stats().bad_counts, 1u);
    CHECK_EQ(d.stats().frames, 0u);
}

// ---------------------------------------------------------------- sampling
TEST(oversampled_conversions_average_to_the_rounded_mean_per_channel) {
    const uint16_t conv[] = {10, 0, 4095, 100,  11, 0, 4095, 101,  11, 1, 4095, 102,  11, 1, 4095, 102};
    uint16_t counts[4];
    average_conversions(conv, 4, 4, counts);
    CHECK_EQ(counts[0], 11);    // 43/4 = 10.75
    CHECK_EQ(counts[1], 1);     // 2/4 = 0.5 rounds up
    CHECK_EQ(counts[2], 4095);  // saturation survives averaging (the host flags 4095 as saturated)
    CHECK_EQ(counts[3], 101);   // 405/4 = 101.25
    const uint16_t over[] = {0xFFFF, 0, 0, 0};
    average_conversions(over, 4, 1, counts);
    CHECK_EQ(counts[0], 4095);
}

TEST(each_tick_sends_sample_k_with_its_time_and_averaged_counts) {
    Bench b;
    for (size_t r = 0; r < b.cfg.oversample; ++r) b.conv[r * b.cfg.n_channels + 2] = uint16_t(800 + r);  // mean 801.5
    for (uint32_t k = 0; k < 5; ++k) {
        const TickResult& r = b.tick();
        CHECK_EQ(r.sequence, k);
        CHECK(r.frame != nullptr);
        FrameDecoder d(kAdcFrameType);
        std::vector<DecodedFrame> got;
        d.feed(r.frame, r.frame_len, [&](const DecodedFrame& f) { got.push_back(f); });
        CHECK_EQ(got.size(), 1u);
        CHECK_EQ(got[0].adc.sequence, k);
        CHECK_EQ(got[0].adc.timestamp_us, k * 1000);
        CHECK_EQ(got[0].adc.counts[2], 802);
        CHECK_EQ(got[0].adc.n_channels, b.cfg.n_channels);
    }
}

// ---------------------------------------------------------------- outputs and safety
TEST(power_up_outputs_are_the_zero_codes_with_the_watchdog_flag) {
    Bench b;
    CHECK_EQ(b.fw.motor_dac(), b.cfg.motor.zero);
    CHECK_EQ(b.fw.disturbance_dac(), b.cfg.disturbance.zero);
    for (int i = 0; i < 100; ++i) {
        const TickResult& r = b.tick();
        CHECK_EQ(r.motor_dac, b.cfg.motor.zero);
        CHECK_EQ(r.disturbance_dac, b.cfg.disturbance.zero);
        CHECK(r.flags & kDevFlagCommandWatchdog);
    }
}

TEST(a_valid_command_is_applied_from_the_next_tick) {
    Bench b;
    b.tick();
    b.answer(2500, 1000);
    const TickResult& r = b.tick();
    CHECK_EQ(r.motor_dac, 2500);
    CHECK_EQ(r.disturbance_dac, 1000);
    CHECK(r.motor_enabled);
    CHECK_EQ(r.flags & kDevFlagCommandWatchdog, 0);
}

TEST(command_timeout_zeroes_both_outputs_within_the_watchdog_time) {
    Bench b;
    b.tick();
    b.answer(3000, 3000);  // arrives in (t_0, t_1]
    const uint32_t first = b.fw.samples_taken();  // the first tick that applies it
    int applied = 0;
    uint32_t zero_at = 0;
    for (int i = 0; i < 200; ++i) {
        const TickResult& r = b.tick();
        if (r.motor_dac == 3000) ++applied;
        if (r.motor_dac == b.cfg.motor.zero && r.disturbance_dac == b.cfg.disturbance.zero) { zero_at = r.sequence; break; }
    }
    // Zero at tick first + W - 1 = t_1 + 49 ms: at most 50 ms after the command arrived, never earlier than 49 ms.
    CHECK_EQ(zero_at, first + b.cfg.watchdog_ticks - 1);
    CHECK_EQ(applied, int(b.cfg.watchdog_ticks) - 1);
    CHECK(b.fw.last_tick().flags & kDevFlagCommandWatchdog);
    // ...and stays at zero, watchdog flagged, until a valid command comes back.
    for (int i = 0; i < 10; ++i) CHECK(b.tick().flags & kDevFlagCommandWatchdog);
    b.answer(3000, 3000);
    CHECK_EQ(b.tick().motor_dac, 3000);
}

TEST(command_timeout_counts_device_time_not_ticks_when_ticks_are_missed) {
    Bench b;
    b.tick();
    b.answer(3000, 3000);
    const uint32_t arrived_before_us = b.now_us;  // the next tick's time; it arrived in the period before
    b.tick();
    b.now_us += 30000;  // 30 missed timer periods
    CHECK_EQ(b.tick().motor_dac, 3000);
    uint32_t zero_at_us = 0;
    for (int i = 0; i < 100 && !zero_at_us; ++i) {
        const TickResult& r = b.tick();
        if (r.motor_dac == b.cfg.motor.zero) zero_at_us = r.timestamp_us;
    }
    CHECK_EQ(zero_at_us, arrived_before_us + (b.cfg.watchdog_ticks - 1) * b.cfg.period_us);
}

TEST(commands_every_10_ms_keep_the_outputs_up) {
    Bench b;
    b.tick();
    for (int i = 0; i < 500; ++i) {
        if (i % 10 == 0) b.answer(2100, 2000);
        const TickResult& r = b.tick();
        CHECK_EQ(r.motor_dac, 2100);
    }
}

TEST(corrupted_commands_do_not_feed_the_watchdog) {
    Bench b;
    b.tick();
    b.answer(2600, 2048);
    b.tick();
    for (int i = 0; i < 100; ++i) {
        auto bytes = cmd_bytes(kCmdFlagMotorEnable, b.fw.samples_taken() - 1, 2600, 2048);
        bytes[9] ^= 0x10;  // CRC fails
        b.fw.on_rx_bytes(bytes.data(), bytes.size());
        b.tick();
    }
    CHECK(b.fw.watchdog_active());
    CHECK_EQ(b.fw.motor_dac(), b.cfg.motor.zero);
    CHECK_EQ(b.fw.decoder_stats().crc_errors, 100u);
}

TEST(stop_or_no_enable_writes_zero_speed_but_keeps_the_disturbance_word) {
    Bench b;
    b.tick();
    b.answer(3000, 1234, kCmdFlagMotorEnable | kCmdFlagStop);
    const TickResult& r = b.tick();
    CHECK_EQ(r.motor_dac, b.cfg.motor.zero);
    CHECK_EQ(r.disturbance_dac, 1234);
    CHECK(!r.motor_enabled);
    b.answer(3000, 1500, 0);
    const TickResult& r2 = b.tick();
    CHECK_EQ(r2.motor_dac, b.cfg.motor.zero);
    CHECK_EQ(r2.disturbance_dac, 1500);
}

TEST(motor_word_past_the_board_limits_latches_a_fault_reported_in_every_frame) {
    Bench b;
    b.tick();
    b.answer(b.cfg.motor.max, 2048);
    CHECK_EQ(b.tick().motor_dac, b.cfg.motor.max);   // at the limit: allowed
    b.answer(uint16_t(b.cfg.motor.max + 1), 2048);
    const TickResult& r = b.tick();
    CHECK_EQ(r.motor_dac, b.cfg.motor.zero);
    CHECK_EQ(r.disturbance_dac, b.cfg.disturbance.zero);
    CHECK(r.flags & kDevFlagFaultLatched);
    CHECK(b.fw.fault() == Fault::kMotorLimit);
    for (int i = 0; i < 300; ++i) {  // valid commands afterwards do not clear it; nor does the watchdog
        if (i < 100) b.answer(2500, 2500);
        const TickResult& t = b.tick();
        CHECK(t.flags & kDevFlagFaultLatched);
        CHECK_EQ(t.motor_dac, b.cfg.motor.zero);
        CHECK_EQ(t.disturbance_dac, b.cfg.disturbance.zero);
    }
    Bench low;
    low.tick();
    low.answer(uint16_t(low.cfg.motor.min - 1), 2048);
    CHECK(low.tick().flags & kDevFlagFaultLatched);
    // A word past the limit in a frame that does not enable the motor is not applied, so no fault.
    Bench off;
    off.tick();
    off.answer(4095, 2048, kCmdFlagStop);
    CHECK_EQ(off.tick().flags & kDevFlagFaultLatched, 0);
}

TEST(disturbance_word_past_its_limits_latches_a_fault) {
    Config c = default_config();
    c.disturbance = {2048, 1000, 3000};
    Bench b(c);
    b.tick();
    b.answer(2048, 3001);
    const TickResult& r = b.tick();
    CHECK(r.flags & kDevFlagFaultLatched);
    CHECK(b.fw.fault() == Fault::kDisturbanceLimit);
    CHECK_EQ(r.disturbance_dac, 2048);
}

TEST(enabling_commands_must_answer_a_recent_sample) {
    Bench b;
    b.answer(3000, 2048);  // nothing sampled yet: cannot be an answer
    CHECK_EQ(b.fw.gate_stats().stale, 1u);
    for (int i = 0; i < 100; ++i) b.tick();
    const uint32_t last = b.fw.samples_taken() - 1;
    b.send(kCmdFlagMotorEnable, last + 5, 3000, 2048);                             // ahead: from before a reset
    b.send(kCmdFlagMotorEnable, last - b.cfg.max_command_lag_ticks - 1, 3000, 2048);  // too old
    CHECK_EQ(b.fw.gate_stats().stale, 3u);
    CHECK_EQ(b.fw.gate_stats().accepted, 0u);
    CHECK_EQ(b.tick().motor_dac, b.cfg.motor.zero);
    b.send(kCmdFlagMotorEnable, b.fw.samples_taken() - 1 - b.cfg.max_command_lag_ticks, 3000, 2048);  // oldest allowed
    CHECK_EQ(b.tick().motor_dac, 3000);
    CHECK_EQ(b.fw.gate_stats().last_lag_ticks, b.cfg.max_command_lag_ticks);
    b.send(kCmdFlagStop, 12345678, 3000, 1111);  // a stopping frame is always taken
    const TickResult& r = b.tick();
    CHECK_EQ(r.motor_dac, b.cfg.motor.zero);
    CHECK_EQ(r.disturbance_dac, 1111);
}

TEST(busy_transmitter_drops_the_frame_flags_the_next_and_keeps_counting) {
    Bench b;
    CHECK(b.tick(true).frame != nullptr);
    const TickResult& dropped = b.tick(false);
    CHECK(dropped.frame == nullptr);
    CHECK_EQ(dropped.sequence, 1u);
    const TickResult& next = b.tick(true);
    CHECK_EQ(next.sequence, 2u);
    CHECK(next.flags & kDevFlagTxOverflow);
    CHECK_EQ(b.tick(true).flags & kDevFlagTxOverflow, 0);
    CHECK_EQ(b.fw.tick_stats().frames_dropped, 1u);
}

TEST(a_late_tick_is_flagged_as_sampling_overrun) {
    Bench b;
    b.tick();
    b.tick();
    b.now_us += 1000;  // one timer period missed
    CHECK(b.tick().flags & kDevFlagSamplingOverrun);
    CHECK_EQ(b.tick().flags & kDevFlagSamplingOverrun, 0);
    b.now_us += 400;   // jitter below half a period is not an overrun
    CHECK_EQ(b.tick().flags & kDevFlagSamplingOverrun, 0);
}

TEST(default_configuration_is_valid_and_bad_ones_are_named) {
    CHECK(validate(default_config()) == nullptr);
    Config c = default_config();
    c.n_channels = 9;
    CHECK(validate(c) != nullptr);
    c = default_config();
    c.motor.zero = uint16_t(c.motor.max + 1);
    CHECK(validate(c) != nullptr);
    c = default_config();
    c.oversample = 0;
    CHECK(validate(c) != nullptr);
}

int main() {
    for (const TestCase& t : registry()) {
        int before = g_failures;
        t.fn();
        std::printf("%s %s\n", g_failures == before ? "ok  " : "FAIL", t.name);
    }
    std::printf("%zu tests, %d checks, %d failures\n", registry().size(), g_checks, g_failures);
    return g_failures == 0 ? 0 : 1;
}
