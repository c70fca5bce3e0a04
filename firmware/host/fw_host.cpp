// Host board layer: the firmware core on a Linux pty, with a simulated analog front end.
//
// The stand-in for board/due: a pseudo-terminal plays the native-USB serial port
// (the bridge opens the --link symlink, re-pointed like a udev name), a loop on
// CLOCK_MONOTONIC plays the 1 kHz timer interrupt, and the converters are a
// front-end process on this program's stdin/stdout (ahis_rig_bridge.analog_front_end:
// the emulated rig's models, amplifiers and ADC). Like board/due it only moves
// bytes and converter words; every decision is the core's (ahis_fw::Firmware).
//
// Front-end link (binary, little-endian), this program → front end:
//   'H' u8 n_channels u8 oversample u32 period_us   once; the front end answers 'h' and the words of sample 0
//   'D' u16 motor_speed_dac u16 disturbance_dac     the DAC codes written at tick k (held over [t_k, t_k+1));
//                                                   the front end steps the rig and answers with the
//                                                   oversample×n_channels u16 words of sample k+1
// so the next sample is waiting in the pipe when the next tick comes (no round trip in the tick).
// EOF on stdin ends the program.
//
// Clock modes: realtime (default; device time = µs since start, missed ticks are
// skipped as a real timer would miss them, and flagged by the core), or lockstep
// (--lockstep TIMEOUT_S: after frame k, wait up to TIMEOUT_S for a command answering
// k before the next tick; device time = k·period, for tests on a loaded machine).
//
// Telemetry (the firmware's own log, not logic): --log FILE gets one JSON line per
// change of the output state (watchdog, fault, motor enabled), --stats FILE a JSON
// snapshot of every counter every 100 ms.
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>

#include "ahis_fw/firmware.hpp"

using namespace ahis_fw;

namespace {

volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

int64_t mono_ns() {
    timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return int64_t(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}
int64_t wall_ns() {
    timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return int64_t(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

[[noreturn]] void die(const char* what) {
    std::fprintf(stderr, "ahis_fw_host: %s: %s\n", what, std::strerror(errno));
    std::exit(2);
}

bool read_exact(int fd, void* buf, size_t n) {
    auto* p = static_cast<uint8_t*>(buf);
    while (n > 0) {
        ssize_t r = ::read(fd, p, n);
        if (r == 0) return false;
        if (r < 0) { if (errno == EINTR) continue; return false; }
        p += r; n -= size_t(r);
    }
    return true;
}
bool write_all(int fd, const void* buf, size_t n) {
    auto* p = static_cast<const uint8_t*>(buf);
    while (n > 0) {
        ssize_t r = ::write(fd, p, n);
        if (r < 0) { if (errno == EINTR) continue; return false; }
        p += r; n -= size_t(r);
    }
    return true;
}

struct Options {
    std::string link, log_path, stats_path;
    double lockstep_s = 0.0;
    long max_lag = -1;
    int channels = 0;
};

void usage() {
    std::fprintf(stderr,
                 "usage: ahis_fw_host --link PATH [--lockstep TIMEOUT_S] [--log FILE] [--stats FILE]\n"
                 "                    [--channels N] [--max-command-lag TICKS]\n"
                 "  the analog front end on stdin/stdout (see ahis_rig_bridge.analog_front_end)\n");
}

class Host {
public:
    Host(const Options& opt, const Config& cfg) : opt_(opt), fw_(cfg), cfg_(cfg) {}

    void open_pty() {
        master_ = posix_openpt(O_RDWR | O_NOCTTY);
        if (master_ < 0 || grantpt(master_) != 0 || unlockpt(master_) != 0) die("posix_openpt");
        const char* name = ptsname(master_);
        if (!name) die("ptsname");
        slave_path_ = name;
        // Hold the slave open (as a plugged-in USB device is always there): the master
        // then never reads EIO while the bridge is away, and the slave is raw like a CDC port.
        slave_ = ::open(name, O_RDWR | O_NOCTTY);
        if (slave_ < 0) die("open pty slave");
        termios t;
        for (int fd : {slave_, master_}) {
            if (tcgetattr(fd, &t) == 0) { cfmakeraw(&t); tcsetattr(fd, TCSANOW, &t); }
        }
        fcntl(master_, F_SETFL, fcntl(master_, F_GETFL) | O_NONBLOCK);
        std::string tmp = opt_.link + ".tmp";
        ::unlink(tmp.c_str());
        if (symlink(name, tmp.c_str()) != 0 || rename(tmp.c_str(), opt_.link.c_str()) != 0) die("symlink --link");
    }

    void hello() {
        uint8_t h[7] = {'H', cfg_.n_channels, cfg_.oversample, 0, 0, 0, 0};
        std::memcpy(h + 3, &cfg_.period_us, 4);  // the host is little-endian (x86-64/aarch64)
        uint8_t ack = 0;
        if (!write_all(1, h, sizeof h) || !read_exact(0, &ack, 1) || ack != 'h' || !read_sample()) {
            std::fprintf(stderr, "ahis_fw_host: the analog front end did not answer on stdin/stdout\n");
            std::exit(2);
        }
    }

    int run() {
        start_ns_ = mono_ns();
        log_event("start");
        int64_t next_stats = start_ns_;
        const int64_t period_ns = int64_t(cfg_.period_us) * 1000;
        int64_t due = start_ns_;
        while (!g_stop) {
            if (opt_.lockstep_s > 0) {
                if (!tick(uint32_t(uint64_t(fw_.samples_taken()) * cfg_.period_us))) break;
                wait_for_answer(fw_.samples_taken() - 1);
            } else {
                int64_t now = mono_ns();
                if (now < due) {
                    receive(due - now);
                    continue;
                }
                // A tick far behind (process descheduled): skip the missed ones, as a timer
                // interrupt held off for longer than its period is lost; the core flags the late sample.
                if (now - due > period_ns) due += ((now - due) / period_ns) * period_ns;
                if (!tick(uint32_t(uint64_t((due - start_ns_) / 1000)))) break;
                due += period_ns;
            }
            int64_t now = mono_ns();
            if (now >= next_stats) { write_stats(); next_stats = now + 100000000; }
        }
        write_stats();
        log_event("stop");
        ::unlink(opt_.link.c_str());
        return 0;
    }

private:
    // Bytes from the bridge into the core's receive path (the background loop).
    void receive(int64_t timeout_ns) {
        pollfd p{master_, POLLIN, 0};
        timespec ts{time_t(timeout_ns / 1000000000), long(timeout_ns % 1000000000)};
        if (ppoll(&p, 1, &ts, nullptr) <= 0) return;
        uint8_t buf[4096];
        for (;;) {
            ssize_t n = ::read(master_, buf, sizeof buf);
            if (n <= 0) break;
            uint32_t before = fw_.gate_stats().accepted;
            fw_.on_rx_bytes(buf, size_t(n));
            if (fw_.gate_stats().accepted != before) {
                last_cmd_tick_ = fw_.samples_taken();
                last_cmd_wall_ns_ = wall_ns();
                last_cmd_overruns_ = fw_.tick_stats().overruns;
                last_cmd_t_us_ = opt_.lockstep_s > 0 ? (long long)fw_.samples_taken() * cfg_.period_us
                                                     : (mono_ns() - start_ns_) / 1000;
            }
        }
    }

    void wait_for_answer(uint32_t k) {
        const int64_t deadline = mono_ns() + int64_t(opt_.lockstep_s * 1e9);
        while (!g_stop) {
            uint32_t seq;
            if (fw_.last_command_sequence(&seq) && int32_t(seq - k) >= 0) return;
            int64_t left = deadline - mono_ns();
            if (left <= 0) { ++lockstep_timeouts_; return; }
            receive(left);
        }
    }

    // One timer interrupt: convert, let the core decide, write the DACs, hand the frame to the "DMA".
    bool read_sample() { return read_exact(0, conv_, size_t(cfg_.n_channels) * cfg_.oversample * 2); }

    bool tick(uint32_t now_us) {
        // The words of this sample were sent by the front end after the previous tick's 'D'.
        if (sample_pending_ && !read_sample()) return false;
        flush_tx();
        const TickResult& r = fw_.on_tick(now_us, conv_, tx_len_ == 0);
        if (r.frame) {
            std::memcpy(tx_, r.frame, r.frame_len);
            tx_len_ = r.frame_len;
            tx_off_ = 0;
            flush_tx();
        }
        uint8_t d[5] = {'D', uint8_t(r.motor_dac), uint8_t(r.motor_dac >> 8), uint8_t(r.disturbance_dac),
                        uint8_t(r.disturbance_dac >> 8)};
        if (!write_all(1, d, sizeof d)) return false;
        sample_pending_ = true;
        const int state = (fw_.watchdog_active() ? 1 : 0) | (r.motor_enabled ? 2 : 0) |
                          (fw_.fault() != Fault::kNone ? 4 : 0);
        if (state != last_state_) {
            last_state_ = state;
            log_event("outputs");
        }
        return true;
    }

    // The transmitter: a frame in flight blocks the next (the core then drops it and flags it).
    void flush_tx() {
        while (tx_off_ < tx_len_) {
            ssize_t n = ::write(master_, tx_ + tx_off_, tx_len_ - tx_off_);
            if (n <= 0) return;  // pty buffer full (nobody reading): still busy at the next tick
            tx_off_ += size_t(n);
        }
        tx_len_ = tx_off_ = 0;
    }

    void log_event(const char* what) {
        if (opt_.log_path.empty()) return;
        if (!log_) {
            log_ = std::fopen(opt_.log_path.c_str(), "a");
            if (!log_) die("open --log");
        }
        const TickResult& r = fw_.last_tick();
        std::fprintf(log_,
                     "{\"event\": \"%s\", \"wall_ns\": %lld, \"tick\": %u, \"t_us\": %u, \"motor_dac\": %u, "
                     "\"disturbance_dac\": %u, \"motor_enabled\": %s, \"watchdog\": %s, \"fault\": \"%s\", "
                     "\"flags\": %u, \"overruns\": %u, \"last_command_tick\": %lld, \"last_command_t_us\": %lld, "
                     "\"last_command_overruns\": %u, \"last_command_wall_ns\": %lld, \"pty\": \"%s\"}\n",
                     what, (long long)wall_ns(), r.sequence, r.timestamp_us, r.motor_dac, r.disturbance_dac,
                     r.motor_enabled ? "true" : "false", fw_.watchdog_active() ? "true" : "false",
                     fault_name(fw_.fault()), r.flags, fw_.tick_stats().overruns, last_cmd_tick_, last_cmd_t_us_,
                     last_cmd_overruns_, last_cmd_wall_ns_,
                     slave_path_.c_str());
        std::fflush(log_);
    }

    void write_stats() {
        if (opt_.stats_path.empty()) return;
        std::string tmp = opt_.stats_path + ".tmp";
        FILE* f = std::fopen(tmp.c_str(), "w");
        if (!f) return;
        const DecoderStats& d = fw_.decoder_stats();
        const GateStats& g = fw_.gate_stats();
        const TickStats& t = fw_.tick_stats();
        const TickResult& r = fw_.last_tick();
        uint32_t seq = 0;
        bool have = fw_.last_command_sequence(&seq);
        std::fprintf(f,
                     "{\"wall_ns\": %lld, \"ticks\": %u, \"frames_built\": %u, \"frames_dropped\": %u, "
                     "\"overruns\": %u, \"watchdog_ticks\": %u, \"fault_ticks\": %u, \"fault\": \"%s\", "
                     "\"watchdog\": %s, \"motor_dac\": %u, \"disturbance_dac\": %u, \"motor_enabled\": %s, "
                     "\"flags\": %u, \"commands_accepted\": %u, \"commands_stale\": %u, \"last_lag_ticks\": %u, "
                     "\"last_command_sequence\": %lld, \"lockstep_timeouts\": %u, "
                     "\"decoder_frames\": %u, \"decoder_bytes_in\": %u, \"decoder_bytes_skipped\": %u, "
                     "\"decoder_crc_errors\": %u, \"decoder_partial_frames\": %u, \"decoder_bad_version\": %u, "
                     "\"decoder_bad_length\": %u, \"decoder_bad_type\": %u, \"decoder_bad_counts\": %u, "
                     "\"motor_zero_code\": %u, \"disturbance_zero_code\": %u}\n",
                     (long long)wall_ns(), t.ticks, t.frames_built, t.frames_dropped, t.overruns, t.watchdog_ticks,
                     t.fault_ticks, fault_name(fw_.fault()), fw_.watchdog_active() ? "true" : "false", r.motor_dac,
                     r.disturbance_dac, r.motor_enabled ? "true" : "false", r.flags, g.accepted, g.stale,
                     g.last_lag_ticks, have ? (long long)seq : -1LL, lockstep_timeouts_, d.frames, d.bytes_in,
                     d.bytes_skipped, d.crc_errors, d.partial_frames, d.bad_version, d.bad_length, d.bad_type,
                     d.bad_counts, cfg_.motor.zero, cfg_.disturbance.zero);
        std::fclose(f);
        rename(tmp.c_str(), opt_.stats_path.c_str());
    }

    Options opt_;
    Firmware fw_;
    Config cfg_;
    int master_ = -1, slave_ = -1;
    std::string slave_path_;
    uint8_t tx_[kMaxAdcFrameSize] = {};
    uint16_t conv_[kMaxChannels * 16] = {};
    bool sample_pending_ = false;   // the front end owes the words of the next sample
    size_t tx_len_ = 0, tx_off_ = 0;
    int64_t start_ns_ = 0;
    int last_state_ = -1;
    long long last_cmd_tick_ = -1, last_cmd_wall_ns_ = -1, last_cmd_t_us_ = -1;
    uint32_t last_cmd_overruns_ = 0;
    uint32_t lockstep_timeouts_ = 0;
    FILE* log_ = nullptr;
};

}  // namespace

int main(int argc, char** argv) {
    Options opt;
    for (int i = 1; i < argc; ++i) {
        std::string a = argv[i];
        auto value = [&]() -> std::string {
            if (i + 1 >= argc) { usage(); std::exit(2); }
            return argv[++i];
        };
        if (a == "--link") opt.link = value();
        else if (a == "--lockstep") opt.lockstep_s = std::atof(value().c_str());
        else if (a == "--log") opt.log_path = value();
        else if (a == "--stats") opt.stats_path = value();
        else if (a == "--max-command-lag") opt.max_lag = std::atol(value().c_str());
        else if (a == "--channels") opt.channels = std::atoi(value().c_str());
        else { usage(); return 2; }
    }
    if (opt.link.empty()) { usage(); return 2; }
    Config cfg = default_config();
    if (opt.max_lag >= 0) cfg.max_command_lag_ticks = uint32_t(opt.max_lag);
    if (opt.channels) cfg.n_channels = uint8_t(opt.channels);
    if (const char* err = validate(cfg)) {
        std::fprintf(stderr, "ahis_fw_host: bad configuration: %s\n", err);
        return 2;
    }
    struct sigaction sa {};
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
    signal(SIGPIPE, SIG_IGN);
    Host host(opt, cfg);
    host.hello();
    host.open_pty();
    std::fprintf(stderr, "ahis_fw_host: firmware streaming on %s via %s (%s)\n", "pty", opt.link.c_str(),
                 opt.lockstep_s > 0 ? "lockstep" : "realtime");
    return host.run();
}
