// CRC-16/CCITT-FALSE, the check word of every bridge frame (RIG_BRIDGE_PROTOCOL.md §2).
#pragma once

#include <cstddef>
#include <cstdint>

namespace ahis_fw {

constexpr uint16_t kCrcInit = 0xFFFF;
constexpr uint16_t kCrcPoly = 0x1021;
constexpr uint16_t kCrcCheckValue = 0x29B1;  // CRC of the ASCII bytes "123456789"

// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, xorout 0) of n bytes.
// `crc` continues a running CRC over several chunks. Table driven: a 512-byte
// table in flash costs less than the bit loop's 8 shifts per byte in the 1 kHz interrupt.
uint16_t crc16_ccitt_false(const uint8_t* data, size_t n, uint16_t crc = kCrcInit);

// The protocol document's 8-shift reference loop, kept to test the table against.
uint16_t crc16_ccitt_false_bitwise(const uint8_t* data, size_t n, uint16_t crc = kCrcInit);

}  // namespace ahis_fw
