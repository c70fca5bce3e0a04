// The rig board's firmware logic, without any hardware: the 1 kHz sampling
// tick, ADC frames, the command decoder and gate, the DAC outputs and the
// board's own safety (RIG_BRIDGE_PROTOCOL.md §4). A board layer (board/due for
// the Arduino Due, host/ for the host build) only moves bytes and converter
// words in and out of this class.
//
// Two contexts call it, as on the microcontroller:
//   on_tick()     the timer interrupt, once per sampling period;
//   on_rx_bytes() the background loop, with whatever bytes the link delivered.
// They share only the double-buffered command slot and a few atomics, so the
// interrupt never waits for the background loop (the interrupt may preempt it
// anywhere). No dynamic allocation anywhere.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>

#include "ahis_fw/framing.hpp"
#include "ahis_fw/protocol.hpp"

namespace ahis_fw {

// A DAC channel's codes: the zero command and the board's own limits (inclusive).
struct DacLimits {
    uint16_t zero;
    uint16_t min;
    uint16_t max;
};

struct Config {
    uint8_t n_channels;            // ADC channels per frame, 4..8
    uint8_t oversample;            // conversions per channel per tick, averaged (1..16)
    uint32_t period_us;            // sampling period (1000: the 1 kHz tick)
    uint32_t watchdog_ticks;       // no valid command for this many periods -> zero outputs
    uint32_t max_command_lag_ticks;  // a motor-enabling command must answer a sample at most this old
    DacLimits motor;               // servo drive speed command
    DacLimits disturbance;         // roll-disturbance servo command
};

// The board's configuration generated from the host's definitions (board_config.hpp).
Config default_config();

// nullptr when the configuration is usable, else what is wrong with it.
const char* validate(const Config& cfg);

enum class Fault : uint8_t {
    kNone = 0,
    kMotorLimit = 1,        // a motor-enabling command's word outside [motor.min, motor.max]
    kDisturbanceLimit = 2,  // a disturbance word outside [disturbance.min, disturbance.max]
};
const char* fault_name(Fault f);

// What one tick did (valid until the next tick).
struct TickResult {
    uint32_t sequence = 0;
    uint32_t timestamp_us = 0;
    uint8_t flags = 0;             // the ADC frame's flags for this sample
    uint16_t motor_dac = 0;        // DAC codes written at this tick, held until the next
    uint16_t disturbance_dac = 0;
    bool motor_enabled = false;    // the motor word was applied (not the zero code by rule)
    const uint8_t* frame = nullptr;  // frame to transmit, or nullptr (transmitter busy: dropped)
    size_t frame_len = 0;
};

struct GateStats {
    uint32_t accepted = 0;         // command frames taken into the command slot
    uint32_t stale = 0;            // motor-enabling frames answering a sample too old, or not yet taken
    uint32_t last_lag_ticks = 0;   // age of the sample the last accepted enabling frame answered
};

struct TickStats {
    uint32_t ticks = 0;
    uint32_t frames_built = 0;
    uint32_t frames_dropped = 0;   // transmitter busy at the tick
    uint32_t overruns = 0;         // late ticks
    uint32_t watchdog_ticks = 0;   // ticks with the command watchdog active
    uint32_t fault_ticks = 0;
};

class Firmware {
public:
    explicit Firmware(const Config& cfg);

    // --- background loop -------------------------------------------------
    // Decode received bytes; valid command frames pass the gate into the command slot.
    void on_rx_bytes(const uint8_t* data, size_t n);

    // --- timer interrupt ---------------------------------------------------
    // One sampling tick at device time now_us: `conversions` holds oversample × n_channels
    // converter words, sequence by sequence (conversions[r * n_channels + ch]); `tx_free`
    // says whether the transmitter can take a frame now. Applies the latest valid command
    // (or the zero codes by the safety rules) and returns the DAC codes to write and the
    // frame to send.
    const TickResult& on_tick(uint32_t now_us, const uint16_t* conversions, bool tx_free);

    // --- state (for the board layer's telemetry and the tests) --------------
    uint16_t motor_dac() const { return result_.motor_dac; }
    uint16_t disturbance_dac() const { return result_.disturbance_dac; }
    Fault fault() const { return fault_; }
    bool watchdog_active() const { return watchdog_; }
    // Sequence of the last accepted command frame; false when none was accepted yet.
    bool last_command_sequence(uint32_t* seq) const;
    // Samples taken so far (the sequence of the next sample).
    uint32_t samples_taken() const { return next_sequence_.load(std::memory_order_acquire); }
    const Config& config() const { return cfg_; }
    const DecoderStats& decoder_stats() const { return decoder_.stats(); }
    const GateStats& gate_stats() const { return gate_; }
    const TickStats& tick_stats() const { return ticks_; }
    const TickResult& last_tick() const { return result_; }

private:
    void accept(const CommandFrame& cmd);

    Config cfg_;
    // background side
    FrameDecoder decoder_{kCommandFrameType};
    GateStats gate_;
    // shared: command slot, double-buffered; the background loop writes the inactive
    // one, then publishes it by storing its index and bumping the generation.
    CommandFrame slots_[2];
    std::atomic<uint8_t> active_{0};
    std::atomic<uint32_t> generation_{0};   // accepted commands; 0 = none yet
    std::atomic<uint32_t> next_sequence_{0};
    // interrupt side
    uint32_t seen_generation_ = 0;
    uint32_t command_seen_us_ = 0;          // device time of the first tick that saw the latest command
    bool command_expired_ = false;          // the latest command is older than the watchdog time
    bool has_prev_tick_ = false;
    uint32_t prev_tick_us_ = 0;
    bool tx_overflow_pending_ = false;
    bool watchdog_ = true;                  // power-up: no command yet, outputs at zero
    Fault fault_ = Fault::kNone;
    TickStats ticks_;
    TickResult result_;
    uint8_t frame_[kMaxAdcFrameSize] = {};
};

// Rounded mean of each channel's `oversample` conversions (12-bit words; anything
// above 4095 reads as 4095, as the converter's 12-bit data register would).
void average_conversions(const uint16_t* conversions, uint8_t n_channels, uint8_t oversample, uint16_t* counts);

}  // namespace ahis_fw
