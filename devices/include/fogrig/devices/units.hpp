#pragma once
/// Units a device description may name, and the linear conversions from a raw wire value to
/// fogrig's canonical units (STYLE.md §3.4: deg, deg/s, deg/s^2, s, degC, Hz, A, V).
///
/// Every conversion keeps the exact arithmetic of the hand-written codecs it replaces: a factor
/// whose reciprocal is a whole number (0.01, 1e-6, a micro-degree) is applied as a division by
/// that number, so decimal units decode to the nearest double of the true quotient (the
/// micro-degree position of register map v1 decodes as `udeg / 1e6`, as
/// protocols::turntable::udeg_to_deg does), and radians use 180/pi one way and pi/180 the other.
#include <cstdint>
#include <optional>
#include <span>
#include <string_view>

namespace fogrig::devices {

/// What a value measures; decides the canonical unit and what a role accepts.
enum class Dimension : std::uint8_t {
  none,         ///< a count, a code, a ratio (unit "")
  angle,        ///< canonical deg
  rate,         ///< canonical deg/s
  accel,        ///< canonical deg/s^2
  time,         ///< canonical s
  temperature,  ///< canonical degC
  frequency,    ///< canonical Hz
  current,      ///< canonical A
  voltage,      ///< canonical V
};
[[nodiscard]] std::string_view to_string(Dimension d) noexcept;
/// "deg", "deg/s", "deg/s^2", "s", "degC", "Hz", "A", "V", "".
[[nodiscard]] std::string_view canonical_unit(Dimension d) noexcept;

/// y = x * mul / div (either may be 1). Multiplying or dividing by 1 is exact, so a plain factor
/// costs nothing in precision.
struct Factor {
  double mul = 1.0;
  double div = 1.0;
  [[nodiscard]] double apply(double x) const noexcept { return x * mul / div; }
  friend bool operator==(const Factor&, const Factor&) = default;
};

/// One unit: its spelling in descriptions, dimension and the two directions of its conversion.
struct Unit {
  std::string_view name;
  Dimension dimension = Dimension::none;
  Factor to_canonical;    ///< value in this unit -> canonical unit
  Factor from_canonical;  ///< canonical unit -> value in this unit
  [[nodiscard]] double to(double x) const noexcept { return to_canonical.apply(x); }
  [[nodiscard]] double from(double x) const noexcept { return from_canonical.apply(x); }
};

/// Every unit a description may name (docs/devices.md, "Units").
[[nodiscard]] std::span<const Unit> units() noexcept;
/// The unit spelled `name` (exact spelling), or nullptr.
[[nodiscard]] const Unit* find_unit(std::string_view name) noexcept;
/// The dimensionless unit "".
[[nodiscard]] const Unit& unitless() noexcept;

/// The `scale` and `offset` of a field: engineering value = raw * scale + offset. A scale whose
/// reciprocal is a whole number N >= 2 (within 1e-9) is kept as a division by N (see above).
struct Scale {
  Factor factor;        ///< raw -> engineering, before the offset
  double offset = 0.0;  ///< added after the factor
  double written = 1.0; ///< the scale as written (for summaries)

  [[nodiscard]] static Scale from(double scale, double offset = 0.0) noexcept;
  [[nodiscard]] bool identity() const noexcept {
    return factor.mul == 1.0 && factor.div == 1.0 && offset == 0.0;
  }
  /// raw -> engineering value. The identity adds nothing (so -0.0 stays -0.0).
  [[nodiscard]] double apply(double raw) const noexcept {
    if (identity()) return raw;
    const double v = factor.apply(raw);
    return offset == 0.0 ? v : v + offset;
  }
  /// engineering value -> raw (unrounded).
  [[nodiscard]] double invert(double eng) const noexcept {
    if (identity()) return eng;
    const double v = offset == 0.0 ? eng : eng - offset;
    return v * factor.div / factor.mul;
  }
  friend bool operator==(const Scale&, const Scale&) = default;
};

}  // namespace fogrig::devices
