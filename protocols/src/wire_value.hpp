#pragma once
// Typed values in bytes and in 16-bit registers, for the description-driven codecs (private to
// protocols/src): byte and word orders, sign extension, masks, and the encoding of a double into
// an integer or float field (rounded half away from zero, as std::round; integers saturated or
// refused).
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>

#include "fogrig/devices/value_types.hpp"

namespace fogrig::protocols::desc::detail {

using devices::Endian;
using devices::ValueType;
using devices::WordOrder;

[[nodiscard]] inline std::uint64_t read_bytes(const std::uint8_t* p, std::size_t n, Endian e) noexcept {
  std::uint64_t v = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint8_t b = e == Endian::big ? p[i] : p[n - 1 - i];
    v = (v << 8) | b;
  }
  return v;
}

inline void write_bytes(std::uint8_t* p, std::size_t n, Endian e, std::uint64_t v) noexcept {
  for (std::size_t i = 0; i < n; ++i) {
    const auto b = static_cast<std::uint8_t>(v >> (8 * (n - 1 - i)));
    if (e == Endian::big)
      p[i] = b;
    else
      p[n - 1 - i] = b;
  }
}

/// Bits of the value held in `words` registers, in `o` order (ABCD: most significant first).
[[nodiscard]] inline std::uint64_t read_words(std::span<const std::uint16_t> words, WordOrder o) noexcept {
  std::uint64_t v = 0;
  const std::size_t n = words.size();
  for (std::size_t i = 0; i < n; ++i) {
    std::uint16_t w = devices::words_swapped(o) ? words[n - 1 - i] : words[i];
    if (devices::bytes_swapped(o)) w = static_cast<std::uint16_t>((w >> 8) | (w << 8));
    v = (v << 16) | w;
  }
  return v;
}

inline void write_words(std::span<std::uint16_t> words, WordOrder o, std::uint64_t v) noexcept {
  const std::size_t n = words.size();
  for (std::size_t i = 0; i < n; ++i) {
    auto w = static_cast<std::uint16_t>(v >> (16 * (n - 1 - i)));
    if (devices::bytes_swapped(o)) w = static_cast<std::uint16_t>((w >> 8) | (w << 8));
    words[devices::words_swapped(o) ? n - 1 - i : i] = w;
  }
}

/// Width in bits of the value: the mask's bits, or the whole type.
[[nodiscard]] inline unsigned width_of(ValueType t, std::uint64_t mask) noexcept {
  if (mask != 0) return static_cast<unsigned>(std::popcount(mask));
  if (t == ValueType::bit) return 1;
  return static_cast<unsigned>(8 * devices::byte_size(t));
}

/// Applies a mask: the masked bits shifted down to bit 0.
[[nodiscard]] inline std::uint64_t masked(std::uint64_t raw, std::uint64_t mask) noexcept {
  if (mask == 0) return raw;
  return (raw & mask) >> std::countr_zero(mask);
}

/// The numeric value of `bits` (width bits wide) as type `t`.
[[nodiscard]] inline double value_of(ValueType t, std::uint64_t bits, unsigned width) noexcept {
  switch (t) {
    case ValueType::f32: return static_cast<double>(std::bit_cast<float>(static_cast<std::uint32_t>(bits)));
    case ValueType::f64: return std::bit_cast<double>(bits);
    default: break;
  }
  if (devices::is_signed(t) && width < 64 && ((bits >> (width - 1)) & 1u) != 0)
    return static_cast<double>(static_cast<std::int64_t>(bits | (~std::uint64_t{0} << width)));
  if (devices::is_signed(t)) return static_cast<double>(static_cast<std::int64_t>(bits));
  return static_cast<double>(bits);
}

/// Range of a `width`-bit integer type: [lo, hi], hi the largest double that fits.
struct IntRange {
  double lo;
  double hi;
};
[[nodiscard]] inline IntRange int_range(ValueType t, unsigned width) noexcept {
  const bool sign = devices::is_signed(t);
  const int bits = static_cast<int>(width) - (sign ? 1 : 0);
  const double excl = std::ldexp(1.0, bits);  // 2^bits, exact
  return {sign ? -excl : 0.0, bits < 53 ? excl - 1.0 : std::nextafter(excl, 0.0)};
}

/// Bits of `v` as type `t` (width bits), rounded; nullopt when an integer cannot hold it (NaN,
/// infinite, out of range).
[[nodiscard]] inline std::optional<std::uint64_t> bits_checked(ValueType t, double v,
                                                               unsigned width) noexcept {
  if (t == ValueType::f32) return std::bit_cast<std::uint32_t>(static_cast<float>(v));
  if (t == ValueType::f64) return std::bit_cast<std::uint64_t>(v);
  if (!std::isfinite(v)) return std::nullopt;
  const double r = std::round(v);
  const auto range = int_range(t, width);
  if (r < range.lo || r > range.hi) return std::nullopt;
  const std::uint64_t m = width >= 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << width) - 1u;
  if (devices::is_signed(t)) return static_cast<std::uint64_t>(static_cast<std::int64_t>(r)) & m;
  return static_cast<std::uint64_t>(r) & m;
}

/// As bits_checked, but integers saturate and NaN writes 0 (what a device clamps to).
[[nodiscard]] inline std::uint64_t bits_saturated(ValueType t, double v, unsigned width) noexcept {
  if (devices::is_float(t)) return *bits_checked(t, v, width);
  if (std::isnan(v)) return 0;
  const auto range = int_range(t, width);
  const double r = std::fmin(std::fmax(std::round(v), range.lo), range.hi);
  return *bits_checked(t, r, width);
}

}  // namespace fogrig::protocols::desc::detail
