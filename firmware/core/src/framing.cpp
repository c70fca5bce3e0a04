#include "ahis_fw/framing.hpp"

#include "ahis_fw/crc16.hpp"

namespace ahis_fw {
namespace {

// Sync word, version, type, length; payload already at out[5..5+L); appends the CRC.
size_t wrap(uint8_t* out, uint8_t type, size_t payload_len) {
    out[0] = kSync0;
    out[1] = kSync1;
    out[2] = kProtocolVersion;
    out[3] = type;
    out[4] = static_cast<uint8_t>(payload_len);
    // CRC over version .. end of payload: not the sync word (§2).
    put_u16(out + kHeaderSize + payload_len, crc16_ccitt_false(out + 2, 3 + payload_len));
    return kHeaderSize + payload_len + kCrcSize;
}

bool valid_length(uint8_t type, uint8_t length) {
    if (type == kAdcFrameType) {
        if (length < kAdcFixedPayload) return false;
        size_t extra = length - kAdcFixedPayload;
        return extra % 2 == 0 && extra / 2 >= kMinChannels && extra / 2 <= kMaxChannels;
    }
    if (type == kCommandFrameType) return length == kCommandPayload;
    return false;
}

}  // namespace

size_t encode_adc_frame(const AdcFrame& f, uint8_t* out, size_t cap) {
    if (f.n_channels < kMinChannels || f.n_channels > kMaxChannels) return 0;
    size_t payload = kAdcFixedPayload + 2u * f.n_channels;
    if (cap < kHeaderSize + payload + kCrcSize) return 0;
    for (size_t i = 0; i < f.n_channels; ++i)
        if (f.counts[i] > kCountsMax) return 0;
    uint8_t* p = out + kHeaderSize;
    p[0] = f.flags;
    put_u32(p + 1, f.sequence);
    put_u32(p + 5, f.timestamp_us);
    for (size_t i = 0; i < f.n_channels; ++i) put_u16(p + kAdcFixedPayload + 2 * i, f.counts[i]);
    return wrap(out, kAdcFrameType, payload);
}

size_t encode_command_frame(const CommandFrame& f, uint8_t* out, size_t cap) {
    if (cap < kCommandFrameSize || f.motor_speed_dac > kCountsMax || f.disturbance_dac > kCountsMax) return 0;
    uint8_t* p = out + kHeaderSize;
    p[0] = f.flags;
    put_u32(p + 1, f.sequence);
    put_u16(p + 5, f.motor_speed_dac);
    put_u16(p + 7, f.disturbance_dac);
    return wrap(out, kCommandFrameType, kCommandPayload);
}

void FrameDecoder::consume(size_t n) {
    for (size_t i = n; i < len_; ++i) buf_[i - n] = buf_[i];
    len_ -= n;
}

bool FrameDecoder::next(DecodedFrame& out) {
    for (;;) {
        // Hunt for the sync word; a trailing first sync byte is kept (it may start the next word).
        size_t idx = 0;
        while (idx + 1 < len_ && !(buf_[idx] == kSync0 && buf_[idx + 1] == kSync1)) ++idx;
        if (idx + 1 >= len_) {
            size_t keep = (len_ > 0 && buf_[len_ - 1] == kSync0) ? 1 : 0;
            stats_.bytes_skipped += static_cast<uint32_t>(len_ - keep);
            consume(len_ - keep);
            return false;
        }
        stats_.bytes_skipped += static_cast<uint32_t>(idx);
        consume(idx);
        if (len_ < kHeaderSize) return false;
        const uint8_t version = buf_[2], type = buf_[3], length = buf_[4];
        if (version != kProtocolVersion) { ++stats_.bad_version; consume(1); continue; }
        if ((type != kAdcFrameType && type != kCommandFrameType) || type != expected_) {
            ++stats_.bad_type; consume(1); continue;
        }
        if (!valid_length(type, length)) { ++stats_.bad_length; consume(1); continue; }
        const size_t end = kHeaderSize + length + kCrcSize;
        if (end > len_) return false;  // wait for the rest
        if (crc16_ccitt_false(buf_ + 2, 3u + length) != get_u16(buf_ + end - kCrcSize)) {
            // A sync word inside the frame's span: this frame was cut short and a new one began.
            bool resync_inside = false;
            for (size_t i = 1; i + 1 < end; ++i)
                if (buf_[i] == kSync0 && buf_[i + 1] == kSync1) { resync_inside = true; break; }
            if (resync_inside) ++stats_.partial_frames; else ++stats_.crc_errors;
            consume(1);
            continue;
        }
        const uint8_t* p = buf_ + kHeaderSize;
        out.type = type;
        if (type == kAdcFrameType) {
            out.adc.flags = p[0];
            out.adc.sequence = get_u32(p + 1);
            out.adc.timestamp_us = get_u32(p + 5);
            out.adc.n_channels = static_cast<uint8_t>((length - kAdcFixedPayload) / 2);
            bool ok = true;
            for (size_t i = 0; i < out.adc.n_channels; ++i) {
                out.adc.counts[i] = get_u16(p + kAdcFixedPayload + 2 * i);
                ok = ok && out.adc.counts[i] <= kCountsMax;
            }
            if (!ok) { ++stats_.bad_counts; consume(1); continue; }
        } else {
            out.command.flags = p[0];
            out.command.sequence = get_u32(p + 1);
            out.command.motor_speed_dac = get_u16(p + 5);
            out.command.disturbance_dac = get_u16(p + 7);
            if (out.command.motor_speed_dac > kCountsMax || out.command.disturbance_dac > kCountsMax) {
                ++stats_.bad_counts; consume(1); continue;
            }
        }
        consume(end);
        ++stats_.frames;
        return true;
    }
}

}  // namespace ahis_fw
