// The core's framing and decoder driven line by line from stdin, so the Python
// tests can cross-check them against ahis_rig_bridge.core.framing (host build only).
//
//   crc HEX                        -> CRC-16/CCITT-FALSE of the bytes, decimal
//   adc FLAGS SEQ TS C0 C1 ...     -> the ADC frame's bytes in hex ("error" if not encodable)
//   cmd FLAGS SEQ MOTOR DIST       -> the command frame's bytes in hex
//   new adc|cmd                    -> a fresh decoder expecting that frame type
//   feed HEX                       -> one line per frame completed: "frame adc|cmd FLAGS SEQ ..." then "end"
//   stats                          -> "stats frames=.. bytes_in=.. ..." of the current decoder
//   constants                      -> the protocol constants, "name=value" separated by spaces
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "ahis_fw/crc16.hpp"
#include "ahis_fw/firmware.hpp"
#include "ahis_fw/framing.hpp"

using namespace ahis_fw;

namespace {

std::vector<uint8_t> from_hex(const std::string& s) {
    std::vector<uint8_t> out;
    for (size_t i = 0; i + 1 < s.size(); i += 2) out.push_back(uint8_t(std::strtoul(s.substr(i, 2).c_str(), nullptr, 16)));
    return out;
}

std::string to_hex(const uint8_t* p, size_t n) {
    std::string s;
    char b[3];
    for (size_t i = 0; i < n; ++i) { std::snprintf(b, sizeof b, "%02x", p[i]); s += b; }
    return s;
}

void print_stats(const DecoderStats& s) {
    std::printf("stats frames=%u bytes_in=%u bytes_skipped=%u crc_errors=%u partial_frames=%u bad_version=%u "
                "bad_length=%u bad_type=%u bad_counts=%u rejected=%u\n",
                s.frames, s.bytes_in, s.bytes_skipped, s.crc_errors, s.partial_frames, s.bad_version,
                s.bad_length, s.bad_type, s.bad_counts, s.rejected());
}

}  // namespace

int main() {
    FrameDecoder* dec = new FrameDecoder(kAdcFrameType);  // the tool may allocate; the core does not
    std::string line;
    while (std::getline(std::cin, line)) {
        std::istringstream in(line);
        std::string op;
        in >> op;
        if (op == "crc") {
            std::string hex;
            in >> hex;
            auto b = from_hex(hex);
            std::printf("%u\n", crc16_ccitt_false(b.data(), b.size()));
        } else if (op == "adc") {
            AdcFrame f;
            unsigned long flags, seq, ts, c;
            in >> flags >> seq >> ts;
            f.flags = uint8_t(flags); f.sequence = uint32_t(seq); f.timestamp_us = uint32_t(ts);
            size_t n = 0;
            bool too_many = false;
            while (in >> c) { if (n < kMaxChannels) f.counts[n] = uint16_t(c > 0xFFFF ? 0xFFFF : c); else too_many = true; ++n; }
            f.n_channels = uint8_t(n > 255 ? 255 : n);
            uint8_t out[64];
            size_t len = too_many ? 0 : encode_adc_frame(f, out, sizeof out);
            std::printf("%s\n", len ? to_hex(out, len).c_str() : "error");
        } else if (op == "cmd") {
            CommandFrame f;
            unsigned long flags, seq, m, d;
            in >> flags >> seq >> m >> d;
            f.flags = uint8_t(flags); f.sequence = uint32_t(seq);
            f.motor_speed_dac = uint16_t(m > 0xFFFF ? 0xFFFF : m); f.disturbance_dac = uint16_t(d > 0xFFFF ? 0xFFFF : d);
            uint8_t out[32];
            size_t len = encode_command_frame(f, out, sizeof out);
            std::printf("%s\n", len ? to_hex(out, len).c_str() : "error");
        } else if (op == "new") {
            std::string t;
            in >> t;
            delete dec;
            dec = new FrameDecoder(t == "cmd" ? kCommandFrameType : kAdcFrameType);
            std::printf("ok\n");
        } else if (op == "feed") {
            std::string hex;
            in >> hex;
            auto b = from_hex(hex);
            dec->feed(b.data(), b.size(), [](const DecodedFrame& f) {
                if (f.type == kAdcFrameType) {
                    std::printf("frame adc %u %u %u", f.adc.flags, f.adc.sequence, f.adc.timestamp_us);
                    for (size_t i = 0; i < f.adc.n_channels; ++i) std::printf(" %u", f.adc.counts[i]);
                    std::printf("\n");
                } else {
                    std::printf("frame cmd %u %u %u %u\n", f.command.flags, f.command.sequence,
                                f.command.motor_speed_dac, f.command.disturbance_dac);
                }
            });
            std::printf("end\n");
        } else if (op == "stats") {
            print_stats(dec->stats());
        } else if (op == "constants") {
            Config c = default_config();
            std::printf("sync0=%u sync1=%u version=%u adc_type=%u command_type=%u header=%zu crc=%zu "
                        "adc_fixed=%zu command_payload=%zu min_channels=%zu max_channels=%zu counts_max=%u "
                        "command_frame_size=%zu flag_watchdog=%u flag_overrun=%u flag_tx_overflow=%u "
                        "flag_fault_latched=%u cmd_enable=%u cmd_stop=%u crc_check=%u "
                        "channels=%u oversample=%u period_us=%u watchdog_ticks=%u max_lag_ticks=%u "
                        "motor_zero=%u motor_min=%u motor_max=%u dist_zero=%u dist_min=%u dist_max=%u\n",
                        kSync0, kSync1, kProtocolVersion, kAdcFrameType, kCommandFrameType, kHeaderSize, kCrcSize,
                        kAdcFixedPayload, kCommandPayload, kMinChannels, kMaxChannels, kCountsMax,
                        kCommandFrameSize, kDevFlagCommandWatchdog, kDevFlagSamplingOverrun, kDevFlagTxOverflow,
                        kDevFlagFaultLatched, kCmdFlagMotorEnable, kCmdFlagStop, kCrcCheckValue,
                        c.n_channels, c.oversample, c.period_us, c.watchdog_ticks, c.max_command_lag_ticks,
                        c.motor.zero, c.motor.min, c.motor.max, c.disturbance.zero, c.disturbance.min,
                        c.disturbance.max);
        } else if (!op.empty()) {
            std::printf("unknown %s\n", op.c_str());
        }
        std::fflush(stdout);
    }
    delete dec;
    return 0;
}
