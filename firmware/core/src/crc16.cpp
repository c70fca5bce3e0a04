#include "ahis_fw/crc16.hpp"

#include <array>

namespace ahis_fw {
namespace {

constexpr std::array<uint16_t, 256> make_table() {
    std::array<uint16_t, 256> t{};
    for (unsigned byte = 0; byte < 256; ++byte) {
        uint16_t crc = static_cast<uint16_t>(byte << 8);
        for (int i = 0; i < 8; ++i)
            crc = (crc & 0x8000) ? static_cast<uint16_t>((crc << 1) ^ kCrcPoly) : static_cast<uint16_t>(crc << 1);
        t[byte] = crc;
    }
    return t;
}

// constexpr: computed by the compiler, placed in flash (.rodata), no start-up cost.
constexpr std::array<uint16_t, 256> kTable = make_table();
static_assert(kTable[1] == kCrcPoly, "CRC table: entry 1 is the polynomial");

}  // namespace

uint16_t crc16_ccitt_false(const uint8_t* data, size_t n, uint16_t crc) {
    while (n--) crc = static_cast<uint16_t>((crc << 8) ^ kTable[((crc >> 8) ^ *data++) & 0xFF]);
    return crc;
}

uint16_t crc16_ccitt_false_bitwise(const uint8_t* data, size_t n, uint16_t crc) {
    while (n--) {
        crc ^= static_cast<uint16_t>(static_cast<uint16_t>(*data++) << 8);
        for (int i = 0; i < 8; ++i)
            crc = (crc & 0x8000) ? static_cast<uint16_t>((crc << 1) ^ kCrcPoly) : static_cast<uint16_t>(crc << 1);
    }
    return crc;
}

}  // namespace ahis_fw
