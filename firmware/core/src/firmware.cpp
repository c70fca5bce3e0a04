#include "ahis_fw/firmware.hpp"

#include "ahis_fw/board_config.hpp"

namespace ahis_fw {

Config default_config() {
    Config c{};
    c.n_channels = board::kChannels;
    c.oversample = board::kOversample;
    c.period_us = board::kPeriodUs;
    c.watchdog_ticks = board::kWatchdogTicks;
    c.max_command_lag_ticks = board::kMaxCommandLagTicks;
    c.motor = {board::kMotorZeroCode, board::kMotorMinCode, board::kMotorMaxCode};
    c.disturbance = {board::kDisturbanceZeroCode, board::kDisturbanceMinCode, board::kDisturbanceMaxCode};
    return c;
}

const char* validate(const Config& c) {
    if (c.n_channels < kMinChannels || c.n_channels > kMaxChannels) return "n_channels must be 4..8";
    if (c.oversample < 1 || c.oversample > 16) return "oversample must be 1..16";
    if (c.period_us == 0) return "period_us must be > 0";
    if (c.watchdog_ticks < 1) return "watchdog_ticks must be >= 1";
    const DacLimits* dacs[] = {&c.motor, &c.disturbance};
    for (const DacLimits* d : dacs) {
        if (d->max > kCountsMax) return "a DAC limit is above 4095";
        if (!(d->min <= d->zero && d->zero <= d->max)) return "a DAC zero code is outside its limits";
    }
    return nullptr;
}

const char* fault_name(Fault f) {
    switch (f) {
        case Fault::kNone: return "none";
        case Fault::kMotorLimit: return "motor_limit";
        case Fault::kDisturbanceLimit: return "disturbance_limit";
    }
    return "unknown";
}

void average_conversions(const uint16_t* conv, uint8_t n, uint8_t os, uint16_t* counts) {
    for (uint8_t ch = 0; ch < n; ++ch) {
        uint32_t sum = 0;
        for (uint8_t r = 0; r < os; ++r) {
            uint16_t v = conv[r * n + ch];
            sum += v > kCountsMax ? kCountsMax : v;
        }
        counts[ch] = static_cast<uint16_t>((sum + os / 2) / os);
    }
}

Firmware::Firmware(const Config& cfg) : cfg_(cfg) {
    // Power-up and reset: the DACs at the zero codes before the first valid command (§4).
    result_.motor_dac = cfg_.motor.zero;
    result_.disturbance_dac = cfg_.disturbance.zero;
    result_.flags = kDevFlagCommandWatchdog;
}

bool Firmware::last_command_sequence(uint32_t* seq) const {
    if (generation_.load(std::memory_order_acquire) == 0) return false;
    *seq = slots_[active_.load(std::memory_order_acquire)].sequence;
    return true;
}

void Firmware::on_rx_bytes(const uint8_t* data, size_t n) {
    decoder_.feed(data, n, [this](const DecodedFrame& f) { accept(f.command); });
}

void Firmware::accept(const CommandFrame& cmd) {
    const bool enabling = (cmd.flags & kCmdFlagMotorEnable) && !(cmd.flags & kCmdFlagStop);
    if (enabling) {
        // The sequence gate: a command that may move the motor must answer a sample this
        // board took recently. One answering a sample not taken yet comes from before a
        // reset of the board; one answering an old sample comes from a host that lags or
        // replays. Frames that only stop the motor are always taken.
        const uint32_t taken = next_sequence_.load(std::memory_order_acquire);
        const uint32_t lag = taken - 1u - cmd.sequence;  // modulo 2^32: "ahead" is a huge lag
        if (taken == 0 || lag > cfg_.max_command_lag_ticks) {
            ++gate_.stale;
            return;
        }
        gate_.last_lag_ticks = lag;
    }
    const uint8_t w = static_cast<uint8_t>(1u - active_.load(std::memory_order_relaxed));
    slots_[w] = cmd;
    active_.store(w, std::memory_order_release);
    generation_.store(generation_.load(std::memory_order_relaxed) + 1u, std::memory_order_release);
    ++gate_.accepted;
}

const TickResult& Firmware::on_tick(uint32_t now_us, const uint16_t* conversions, bool tx_free) {
    const uint32_t k = next_sequence_.load(std::memory_order_relaxed);
    uint8_t flags = 0;

    // A tick later than 1.5 periods after the previous one: the timer interrupt was missed or delayed.
    if (has_prev_tick_ && now_us - prev_tick_us_ > cfg_.period_us + cfg_.period_us / 2) {
        flags |= kDevFlagSamplingOverrun;
        ++ticks_.overruns;
    }
    has_prev_tick_ = true;
    prev_tick_us_ = now_us;

    // The latest valid command and its age, in device time (so missed ticks do not stretch
    // it). A command arriving in (t_{k-1}, t_k] is first seen at tick k; its age is counted
    // from t_{k-1}, the earliest it can have arrived, so "age >= watchdog" zeroes the
    // outputs no later than the watchdog time after the command arrived.
    const uint32_t gen = generation_.load(std::memory_order_acquire);
    if (gen != seen_generation_) {
        seen_generation_ = gen;
        command_seen_us_ = now_us;
        command_expired_ = false;
    }
    const CommandFrame& cmd = slots_[active_.load(std::memory_order_acquire)];
    if (gen != 0 && !command_expired_ &&
        now_us - command_seen_us_ + cfg_.period_us >= cfg_.watchdog_ticks * cfg_.period_us)
        command_expired_ = true;  // latched until the next command, so the µs clock's wrap cannot revive it
    watchdog_ = gen == 0 || command_expired_;

    uint16_t motor = cfg_.motor.zero, disturbance = cfg_.disturbance.zero;
    bool enabled = false;
    if (watchdog_) {
        flags |= kDevFlagCommandWatchdog;
        ++ticks_.watchdog_ticks;
    } else if (fault_ == Fault::kNone) {
        enabled = (cmd.flags & kCmdFlagMotorEnable) && !(cmd.flags & kCmdFlagStop);
        // The board's own limits, independent of the host's: a word past them means the
        // host and the board disagree about the amplifiers or the host is broken, so the
        // board stops both outputs and latches the fault rather than guessing.
        if (enabled && (cmd.motor_speed_dac < cfg_.motor.min || cmd.motor_speed_dac > cfg_.motor.max))
            fault_ = Fault::kMotorLimit;
        else if (cmd.disturbance_dac < cfg_.disturbance.min || cmd.disturbance_dac > cfg_.disturbance.max)
            fault_ = Fault::kDisturbanceLimit;
        if (fault_ == Fault::kNone) {
            motor = enabled ? cmd.motor_speed_dac : cfg_.motor.zero;
            disturbance = cmd.disturbance_dac;
        } else {
            enabled = false;
        }
    }
    if (fault_ != Fault::kNone) {
        flags |= kDevFlagFaultLatched;
        ++ticks_.fault_ticks;
    }

    result_.sequence = k;
    result_.timestamp_us = now_us;
    result_.motor_dac = motor;
    result_.disturbance_dac = disturbance;
    result_.motor_enabled = enabled;
    result_.frame = nullptr;
    result_.frame_len = 0;

    // Never wait for the transmitter: a busy one costs this frame (flagged in the next), not the tick.
    if (tx_free) {
        if (tx_overflow_pending_) flags |= kDevFlagTxOverflow;
        AdcFrame f;
        f.flags = flags;
        f.sequence = k;
        f.timestamp_us = now_us;
        f.n_channels = cfg_.n_channels;
        average_conversions(conversions, cfg_.n_channels, cfg_.oversample, f.counts);
        result_.frame_len = encode_adc_frame(f, frame_, sizeof(frame_));
        result_.frame = frame_;
        tx_overflow_pending_ = false;
        ++ticks_.frames_built;
    } else {
        tx_overflow_pending_ = true;
        ++ticks_.frames_dropped;
    }
    result_.flags = flags;
    ++ticks_.ticks;
    // k advances on every tick, sent or not (§2: the sequence is never skipped).
    next_sequence_.store(k + 1u, std::memory_order_release);
    return result_;
}

}  // namespace ahis_fw
