// Arduino Due board layer: the firmware core (../../core) on the SAM3X8E.
//
// Only hardware here: the 1 kHz timer interrupt (TC0 channel 0), the ADC in
// software-started sequence mode, the two DACs, the native-USB serial port and a
// byte ring between the interrupt and the USB stack. Every decision (what to
// sample, what to write, when to stop) is ahis_fw::Firmware's, which the host
// build runs unchanged against the emulated rig (firmware/host, tests/firmware).
//
// Build and flash: firmware/README.md (PlatformIO; not buildable offline).
#include <Arduino.h>

#include "ahis_fw/firmware.hpp"

namespace {

// Analog inputs in the protocol's channel order (RIG_BRIDGE_PROTOCOL.md §2):
// 0 left LVDT, 1 right LVDT, 2 left HIS pressure, 3 right HIS pressure, 4..7 spare.
const uint8_t kInputPins[ahis_fw::kMaxChannels] = {A0, A1, A2, A3, A4, A5, A6, A7};
const uint8_t kMotorDacPin = DAC0;        // servo drive speed command (through its amplifier)
const uint8_t kDisturbanceDacPin = DAC1;  // roll-disturbance servo command

// Static storage, constructed before setup() (the constructor touches no hardware): no heap.
ahis_fw::Firmware g_firmware(ahis_fw::default_config());
ahis_fw::Firmware* const g_fw = &g_firmware;

uint32_t g_adc_mask = 0;
uint8_t g_adc_channel[ahis_fw::kMaxChannels];

// Frames from the interrupt to the USB stack (whose write must not run in an interrupt).
// Single producer (the tick) / single consumer (loop): indices are only written by their owner.
constexpr uint32_t kRingSize = 512;       // 16 frames of 32 bytes: 16 ms of stream
uint8_t g_ring[kRingSize];
volatile uint32_t g_head = 0;             // written by the interrupt
volatile uint32_t g_tail = 0;             // written by loop()

uint32_t ring_free() { return kRingSize - 1 - ((g_head - g_tail) & (kRingSize - 1)); }

void sample(uint16_t* conv, uint8_t n, uint8_t oversample) {
    // One START converts every enabled channel once, lowest channel number first; the
    // data registers are per channel, so the order of kInputPins does not matter here.
    for (uint8_t r = 0; r < oversample; ++r) {
        ADC->ADC_CR = ADC_CR_START;
        while ((ADC->ADC_ISR & g_adc_mask) != g_adc_mask) {
        }
        for (uint8_t ch = 0; ch < n; ++ch)
            conv[r * n + ch] = static_cast<uint16_t>(ADC->ADC_CDR[g_adc_channel[ch]] & 0x0FFF);
    }
}

}  // namespace

// The timer interrupt: sample, let the core decide, write the DACs, queue the frame.
extern "C" void TC0_Handler() {
    TC_GetStatus(TC0, 0);  // acknowledge
    const uint32_t now_us = micros();
    const ahis_fw::Config& cfg = g_fw->config();
    uint16_t conv[ahis_fw::kMaxChannels * 16];
    sample(conv, cfg.n_channels, cfg.oversample);
    const ahis_fw::TickResult& r = g_fw->on_tick(now_us, conv, ring_free() >= ahis_fw::kMaxAdcFrameSize);
    analogWrite(kMotorDacPin, r.motor_dac);
    analogWrite(kDisturbanceDacPin, r.disturbance_dac);
    uint32_t head = g_head;
    for (size_t i = 0; i < r.frame_len; ++i) {
        g_ring[head] = r.frame[i];
        head = (head + 1) & (kRingSize - 1);
    }
    g_head = head;
}

void setup() {
    const ahis_fw::Config& cfg = g_fw->config();

    // DACs at the zero codes before anything else (power-up rule, §4).
    analogWriteResolution(12);
    analogWrite(kMotorDacPin, g_fw->motor_dac());
    analogWrite(kDisturbanceDacPin, g_fw->disturbance_dac());

    analogReadResolution(12);
    for (uint8_t ch = 0; ch < cfg.n_channels; ++ch) {
        g_adc_channel[ch] = static_cast<uint8_t>(g_APinDescription[kInputPins[ch]].ulADCChannelNumber);
        g_adc_mask |= 1u << g_adc_channel[ch];
    }
    ADC->ADC_CHDR = 0xFFFF;
    ADC->ADC_CHER = g_adc_mask;

    SerialUSB.begin(0);  // native USB CDC: the baud rate is ignored

    // TC0 channel 0: MCK/2 = 42 MHz, up to RC, interrupt on RC compare -> 1 kHz.
    pmc_set_writeprotect(false);
    pmc_enable_periph_clk(ID_TC0);
    TC_Configure(TC0, 0, TC_CMR_WAVE | TC_CMR_WAVSEL_UP_RC | TC_CMR_TCCLKS_TIMER_CLOCK1);
    TC_SetRC(TC0, 0, (VARIANT_MCK / 2 / 1000000) * cfg.period_us);
    TC0->TC_CHANNEL[0].TC_IER = TC_IER_CPCS;
    TC0->TC_CHANNEL[0].TC_IDR = ~TC_IER_CPCS;
    NVIC_SetPriority(TC0_IRQn, 1);  // above USB, so the USB stack never delays a sample
    NVIC_EnableIRQ(TC0_IRQn);
    TC_Start(TC0, 0);
}

// The background loop: received bytes to the core, queued frames to the USB stack.
void loop() {
    uint8_t rx[64];
    int n = SerialUSB.available();
    if (n > 0) {
        if (n > static_cast<int>(sizeof rx)) n = sizeof rx;
        n = SerialUSB.readBytes(reinterpret_cast<char*>(rx), static_cast<size_t>(n));
        g_fw->on_rx_bytes(rx, static_cast<size_t>(n));
    }
    uint32_t tail = g_tail;
    const uint32_t head = g_head;
    if (tail != head && SerialUSB) {  // only while a host has the port open; else the ring fills and frames drop
        const uint32_t run = head > tail ? head - tail : kRingSize - tail;  // contiguous bytes
        const size_t sent = SerialUSB.write(&g_ring[tail], run);
        g_tail = (tail + sent) & (kRingSize - 1);
    }
}
