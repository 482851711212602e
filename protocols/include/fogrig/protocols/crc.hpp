#pragma once
/// CRCs of the two wire protocols (docs/protocols.md §1 and Modbus over serial line
/// V1.02 §6.2.2). Pure functions, table-driven, no I/O.
#include <cstddef>
#include <cstdint>
#include <span>

namespace fogrig::protocols {

/// CRC-32/MPEG-2: poly 0x04C11DB7, init 0xFFFFFFFF, no reflection, no final XOR.
/// Check value: "123456789" -> 0x0376E6E7. Running it over a whole good KVH frame gives 0.
/// `init` lets a caller continue a CRC over several chunks.
[[nodiscard]] std::uint32_t crc32_mpeg2(std::span<const std::uint8_t> bytes,
                                        std::uint32_t init = 0xFFFFFFFFu) noexcept;

/// CRC-16/MODBUS: poly 0xA001 (reflected 0x8005), init 0xFFFF. Transmitted low byte first.
/// Check value: "123456789" -> 0x4B37.
[[nodiscard]] std::uint16_t crc16_modbus(std::span<const std::uint8_t> bytes) noexcept;

/// CRC-16/CCITT-FALSE (also CRC-16/IBM-3740): poly 0x1021, init 0xFFFF, no reflection, no
/// final XOR. Check value: "123456789" -> 0x29B1.
[[nodiscard]] std::uint16_t crc16_ccitt_false(std::span<const std::uint8_t> bytes) noexcept;

}  // namespace fogrig::protocols
