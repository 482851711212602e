#pragma once
/// The data types of register values and frame fields, and their byte and word orders, as a
/// description spells them (docs/devices.md, "Types and orders").
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string_view>

namespace fogrig::devices {

enum class ValueType : std::uint8_t { u8, i8, u16, i16, u32, i32, u64, i64, f32, f64, bit };

[[nodiscard]] std::string_view to_string(ValueType t) noexcept;
[[nodiscard]] std::optional<ValueType> parse_value_type(std::string_view s) noexcept;
/// Bytes the type occupies in a frame (bit: 0, it lives in a coil or discrete input).
[[nodiscard]] std::size_t byte_size(ValueType t) noexcept;
/// 16-bit registers a value of the type occupies (u8/i8: not a register type; bit: 1 coil).
[[nodiscard]] std::uint16_t register_count(ValueType t) noexcept;
[[nodiscard]] bool is_float(ValueType t) noexcept;
[[nodiscard]] bool is_signed(ValueType t) noexcept;
/// Integer types (bit included): the ones a bit, a mask or a code may be read from.
[[nodiscard]] bool is_integer(ValueType t) noexcept;
/// Smallest and largest value an integer type holds (as doubles; u64/i64 rounded).
[[nodiscard]] double min_value(ValueType t) noexcept;
[[nodiscard]] double max_value(ValueType t) noexcept;

/// Order of the 16-bit registers of a 32- or 64-bit value, and of the bytes in each register.
/// ABCD: most significant register first, bytes as Modbus sends them (big-endian), the usual
/// choice; CDAB: registers swapped (least significant first); BADC: bytes swapped in each
/// register; DCBA: both (little-endian). For 64-bit values the same rule extends to 4 registers.
enum class WordOrder : std::uint8_t { abcd, cdab, badc, dcba };
[[nodiscard]] std::string_view to_string(WordOrder o) noexcept;
/// "abcd"/"ABCD", "cdab", "badc", "dcba".
[[nodiscard]] std::optional<WordOrder> parse_word_order(std::string_view s) noexcept;
[[nodiscard]] constexpr bool words_swapped(WordOrder o) noexcept {
  return o == WordOrder::cdab || o == WordOrder::dcba;
}
[[nodiscard]] constexpr bool bytes_swapped(WordOrder o) noexcept {
  return o == WordOrder::badc || o == WordOrder::dcba;
}

/// Byte order of a multi-byte frame field.
enum class Endian : std::uint8_t { big, little };
[[nodiscard]] std::string_view to_string(Endian e) noexcept;
[[nodiscard]] std::optional<Endian> parse_endian(std::string_view s) noexcept;

}  // namespace fogrig::devices
