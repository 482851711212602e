#include "fogrig/devices/value_types.hpp"

#include <array>
#include <cctype>
#include <limits>

namespace fogrig::devices {
namespace {

struct TypeInfo {
  ValueType type;
  std::string_view name;
  std::size_t bytes;
};
constexpr std::array<TypeInfo, 11> kTypes{{
    {ValueType::u8, "u8", 1},
    {ValueType::i8, "i8", 1},
    {ValueType::u16, "u16", 2},
    {ValueType::i16, "i16", 2},
    {ValueType::u32, "u32", 4},
    {ValueType::i32, "i32", 4},
    {ValueType::u64, "u64", 8},
    {ValueType::i64, "i64", 8},
    {ValueType::f32, "f32", 4},
    {ValueType::f64, "f64", 8},
    {ValueType::bit, "bit", 0},
}};

bool iequal(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(a[i])) != std::tolower(static_cast<unsigned char>(b[i])))
      return false;
  return true;
}

}  // namespace

std::string_view to_string(ValueType t) noexcept { return kTypes[static_cast<std::size_t>(t)].name; }

std::optional<ValueType> parse_value_type(std::string_view s) noexcept {
  for (const auto& t : kTypes)
    if (t.name == s) return t.type;
  return std::nullopt;
}

std::size_t byte_size(ValueType t) noexcept { return kTypes[static_cast<std::size_t>(t)].bytes; }

std::uint16_t register_count(ValueType t) noexcept {
  if (t == ValueType::bit) return 1;
  return static_cast<std::uint16_t>((byte_size(t) + 1) / 2);
}

bool is_float(ValueType t) noexcept { return t == ValueType::f32 || t == ValueType::f64; }

bool is_signed(ValueType t) noexcept {
  return t == ValueType::i8 || t == ValueType::i16 || t == ValueType::i32 || t == ValueType::i64 ||
         is_float(t);
}

bool is_integer(ValueType t) noexcept { return !is_float(t); }

double min_value(ValueType t) noexcept {
  switch (t) {
    case ValueType::i8: return std::numeric_limits<std::int8_t>::min();
    case ValueType::i16: return std::numeric_limits<std::int16_t>::min();
    case ValueType::i32: return std::numeric_limits<std::int32_t>::min();
    case ValueType::i64: return static_cast<double>(std::numeric_limits<std::int64_t>::min());
    case ValueType::f32: return -std::numeric_limits<float>::max();
    case ValueType::f64: return -std::numeric_limits<double>::max();
    default: return 0.0;
  }
}

double max_value(ValueType t) noexcept {
  switch (t) {
    case ValueType::u8: return std::numeric_limits<std::uint8_t>::max();
    case ValueType::i8: return std::numeric_limits<std::int8_t>::max();
    case ValueType::u16: return std::numeric_limits<std::uint16_t>::max();
    case ValueType::i16: return std::numeric_limits<std::int16_t>::max();
    case ValueType::u32: return std::numeric_limits<std::uint32_t>::max();
    case ValueType::i32: return std::numeric_limits<std::int32_t>::max();
    case ValueType::u64: return static_cast<double>(std::numeric_limits<std::uint64_t>::max());
    case ValueType::i64: return static_cast<double>(std::numeric_limits<std::int64_t>::max());
    case ValueType::f32: return std::numeric_limits<float>::max();
    case ValueType::f64: return std::numeric_limits<double>::max();
    case ValueType::bit: return 1.0;
  }
  return 0.0;
}

std::string_view to_string(WordOrder o) noexcept {
  switch (o) {
    case WordOrder::abcd: return "ABCD";
    case WordOrder::cdab: return "CDAB";
    case WordOrder::badc: return "BADC";
    case WordOrder::dcba: return "DCBA";
  }
  return "?";
}

std::optional<WordOrder> parse_word_order(std::string_view s) noexcept {
  for (const auto o : {WordOrder::abcd, WordOrder::cdab, WordOrder::badc, WordOrder::dcba})
    if (iequal(s, to_string(o))) return o;
  return std::nullopt;
}

std::string_view to_string(Endian e) noexcept { return e == Endian::big ? "big" : "little"; }

std::optional<Endian> parse_endian(std::string_view s) noexcept {
  if (s == "big") return Endian::big;
  if (s == "little") return Endian::little;
  return std::nullopt;
}

}  // namespace fogrig::devices
