// Frame encoding and the streaming decoder (RIG_BRIDGE_PROTOCOL.md §2, §4).
//
// Both directions are implemented so the host build and the tests can check the
// firmware against the host's ahis_rig_bridge.core.framing byte for byte; the
// board itself encodes ADC frames and decodes command frames. No allocation:
// every buffer is a fixed member or the caller's.
#pragma once

#include <cstddef>
#include <cstdint>

#include "ahis_fw/protocol.hpp"

namespace ahis_fw {

// One ADC frame: the device's sample k.
struct AdcFrame {
    uint8_t flags = 0;
    uint32_t sequence = 0;      // sample counter k, +1 per timer tick, wraps at 2^32
    uint32_t timestamp_us = 0;  // device clock at the sampling tick [µs], wraps at 2^32
    uint8_t n_channels = kMinChannels;
    uint16_t counts[kMaxChannels] = {};  // 12-bit ADC counts
};

// One command frame: the DAC words the device writes from its next tick on.
struct CommandFrame {
    uint8_t flags = 0;
    uint32_t sequence = 0;      // the ADC sequence this command answers
    uint16_t motor_speed_dac = 0;
    uint16_t disturbance_dac = 0;
};

// Bytes of one ADC frame into out[0..cap); returns the frame's size, or 0 when
// the frame cannot be encoded (channel count outside 4..8, a count above 4095,
// or cap too small). Never writes past cap.
size_t encode_adc_frame(const AdcFrame& frame, uint8_t* out, size_t cap);

// Bytes of one command frame (16) into out[0..cap); 0 when a DAC word is above 4095 or cap < 16.
size_t encode_command_frame(const CommandFrame& frame, uint8_t* out, size_t cap);

// What the decoder saw. Every rejected frame lands in exactly one counter
// (the same classes, with the same rules, as the host's DecoderStats).
struct DecoderStats {
    uint32_t frames = 0;          // valid frames delivered
    uint32_t bytes_in = 0;
    uint32_t bytes_skipped = 0;   // bytes discarded while hunting for a sync word
    uint32_t crc_errors = 0;      // complete frame, CRC mismatch
    uint32_t partial_frames = 0;  // CRC mismatch with a new sync word inside the frame: cut short
    uint32_t bad_version = 0;
    uint32_t bad_length = 0;      // length field impossible for the frame type
    uint32_t bad_type = 0;        // unknown type, or the other direction's
    uint32_t bad_counts = 0;      // a 12-bit word with bits above bit 11 set
    uint32_t rejected() const {
        return crc_errors + partial_frames + bad_version + bad_length + bad_type + bad_counts;
    }
};

// A decoded frame of the decoder's expected type.
struct DecodedFrame {
    uint8_t type = 0;
    AdcFrame adc;          // valid when type == kAdcFrameType
    CommandFrame command;  // valid when type == kCommandFrameType
};

// Streaming decoder of one direction's frames, resynchronising on the sync word.
//
// Feed it bytes in any chunking. It hunts for 0xA5 0x5A, checks version, type
// (== expected), length and CRC; on any failure it drops one byte and hunts
// again, so a corrupt byte costs at most the frame it lands in. The pending
// bytes never exceed one frame, so a fixed buffer of two frames suffices.
class FrameDecoder {
public:
    explicit FrameDecoder(uint8_t expected_type) : expected_(expected_type) {}

    // Append n bytes; every valid frame completed by them is passed to sink(frame)
    // in order. Returns the number of frames delivered.
    template <typename Sink>
    size_t feed(const uint8_t* data, size_t n, Sink&& sink) {
        size_t delivered = 0;
        while (n > 0) {
            size_t room = sizeof(buf_) - len_;
            size_t take = n < room ? n : room;
            for (size_t i = 0; i < take; ++i) buf_[len_ + i] = data[i];
            len_ += take;
            stats_.bytes_in += static_cast<uint32_t>(take);
            data += take;
            n -= take;
            DecodedFrame frame;
            while (next(frame)) {
                sink(static_cast<const DecodedFrame&>(frame));
                ++delivered;
            }
        }
        return delivered;
    }

    const DecoderStats& stats() const { return stats_; }
    size_t pending() const { return len_; }
    uint8_t expected_type() const { return expected_; }

private:
    // Decode the next frame from the buffer; false when more bytes are needed.
    bool next(DecodedFrame& out);
    void consume(size_t n);

    uint8_t expected_;
    uint8_t buf_[2 * kMaxFrameSize] = {};
    size_t len_ = 0;
    DecoderStats stats_;
};

// Little-endian field access (the Cortex-M3's order, but written out so the
// code does not depend on the host's byte order or on alignment).
inline void put_u16(uint8_t* p, uint16_t v) { p[0] = uint8_t(v); p[1] = uint8_t(v >> 8); }
inline void put_u32(uint8_t* p, uint32_t v) {
    p[0] = uint8_t(v); p[1] = uint8_t(v >> 8); p[2] = uint8_t(v >> 16); p[3] = uint8_t(v >> 24);
}
inline uint16_t get_u16(const uint8_t* p) { return uint16_t(p[0] | (p[1] << 8)); }
inline uint32_t get_u32(const uint8_t* p) {
    return uint32_t(p[0]) | (uint32_t(p[1]) << 8) | (uint32_t(p[2]) << 16) | (uint32_t(p[3]) << 24);
}

}  // namespace ahis_fw
