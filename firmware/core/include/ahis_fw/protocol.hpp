// Bridge protocol version 1: the constants of docs/RIG_BRIDGE_PROTOCOL.md §2 and §4.
//
// This firmware is the device-side reference of that document; the host-side
// reference is ahis_rig_bridge/core/framing.py. tests/firmware checks that the
// two agree on every constant and every byte.
#pragma once

#include <cstddef>
#include <cstdint>

namespace ahis_fw {

constexpr uint8_t kSync0 = 0xA5;
constexpr uint8_t kSync1 = 0x5A;
constexpr uint8_t kProtocolVersion = 1;
constexpr uint8_t kAdcFrameType = 0x01;      // device -> host
constexpr uint8_t kCommandFrameType = 0x02;  // host -> device

constexpr size_t kHeaderSize = 5;       // sync(2) + version + type + length
constexpr size_t kCrcSize = 2;
constexpr size_t kAdcFixedPayload = 9;  // flags + sequence + timestamp_us
constexpr size_t kCommandPayload = 9;   // flags + sequence + two DAC words
constexpr size_t kMinChannels = 4;
constexpr size_t kMaxChannels = 8;
constexpr uint16_t kCountsMax = 4095;   // 12-bit converters (RIG.md §1, §9)

constexpr size_t adc_frame_size(size_t n_channels) {
    return kHeaderSize + kAdcFixedPayload + 2 * n_channels + kCrcSize;
}
constexpr size_t kMaxAdcFrameSize = adc_frame_size(kMaxChannels);   // 32 bytes
constexpr size_t kCommandFrameSize = kHeaderSize + kCommandPayload + kCrcSize;  // 16 bytes
constexpr size_t kMaxFrameSize = kMaxAdcFrameSize;

// ADC-frame flags (device status, §2).
constexpr uint8_t kDevFlagCommandWatchdog = 0x01;  // no valid command for the watchdog time: outputs at zero
constexpr uint8_t kDevFlagSamplingOverrun = 0x02;  // this sample was taken late (a timer tick was missed)
constexpr uint8_t kDevFlagTxOverflow = 0x04;       // a previous frame was dropped (a sequence gap precedes this one)
constexpr uint8_t kDevFlagFaultLatched = 0x08;     // board safety fault latched: outputs at zero until reset

// Command-frame flags (§2).
constexpr uint8_t kCmdFlagMotorEnable = 0x01;
constexpr uint8_t kCmdFlagStop = 0x02;

}  // namespace ahis_fw
