#include "fogrig/protocols/crc.hpp"

#include <array>

namespace fogrig::protocols {
namespace {

constexpr std::array<std::uint32_t, 256> make_crc32_table() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i << 24;
    for (int b = 0; b < 8; ++b) c = (c & 0x80000000u) ? (c << 1) ^ 0x04C11DB7u : (c << 1);
    t[i] = c;
  }
  return t;
}

constexpr std::array<std::uint16_t, 256> make_crc16_table() {
  std::array<std::uint16_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint16_t c = static_cast<std::uint16_t>(i);
    for (int b = 0; b < 8; ++b)
      c = (c & 1u) ? static_cast<std::uint16_t>((c >> 1) ^ 0xA001u) : static_cast<std::uint16_t>(c >> 1);
    t[i] = c;
  }
  return t;
}

constexpr std::array<std::uint16_t, 256> make_crc16_ccitt_table() {
  std::array<std::uint16_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    auto c = static_cast<std::uint16_t>(i << 8);
    for (int b = 0; b < 8; ++b)
      c = (c & 0x8000u) ? static_cast<std::uint16_t>((c << 1) ^ 0x1021u) : static_cast<std::uint16_t>(c << 1);
    t[i] = c;
  }
  return t;
}

constexpr auto kCrc32Table = make_crc32_table();
constexpr auto kCrc16CcittTable = make_crc16_ccitt_table();
constexpr auto kCrc16Table = make_crc16_table();

}  // namespace

std::uint32_t crc32_mpeg2(std::span<const std::uint8_t> bytes, std::uint32_t init) noexcept {
  std::uint32_t crc = init;
  for (const std::uint8_t b : bytes) crc = (crc << 8) ^ kCrc32Table[((crc >> 24) ^ b) & 0xFFu];
  return crc;
}

std::uint16_t crc16_modbus(std::span<const std::uint8_t> bytes) noexcept {
  std::uint16_t crc = 0xFFFF;
  for (const std::uint8_t b : bytes)
    crc = static_cast<std::uint16_t>((crc >> 8) ^ kCrc16Table[(crc ^ b) & 0xFFu]);
  return crc;
}

std::uint16_t crc16_ccitt_false(std::span<const std::uint8_t> bytes) noexcept {
  std::uint16_t crc = 0xFFFF;
  for (const std::uint8_t b : bytes)
    crc = static_cast<std::uint16_t>((crc << 8) ^ kCrc16CcittTable[((crc >> 8) ^ b) & 0xFFu]);
  return crc;
}

}  // namespace fogrig::protocols
