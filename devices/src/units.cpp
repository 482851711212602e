#include "fogrig/devices/units.hpp"

#include <array>
#include <cmath>
#include <numbers>

namespace fogrig::devices {
namespace {

constexpr double kDegPerRad = 180.0 / std::numbers::pi;
constexpr double kRadPerDeg = std::numbers::pi / 180.0;

// x -> canonical: x * mul / div. The inverse is spelled out rather than computed, so that
// radians use exactly the constants of the hand-written KVH codec (z * 180/pi, v * pi/180).
constexpr Unit make(std::string_view name, Dimension d, double mul, double div) {
  return Unit{name, d, Factor{mul, div}, Factor{div, mul}};
}
constexpr Unit radian(std::string_view name, Dimension d, double per) {
  // `per` sub-units per radian (1, 1e3, 1e6).
  return Unit{name, d, Factor{kDegPerRad, per}, Factor{kRadPerDeg * per, 1.0}};
}

using enum Dimension;
constexpr std::array kUnits{
    make("", none, 1.0, 1.0),
    // angle
    make("deg", angle, 1.0, 1.0),
    make("mdeg", angle, 1.0, 1e3),
    make("udeg", angle, 1.0, 1e6),
    make("arcmin", angle, 1.0, 60.0),
    make("arcsec", angle, 1.0, 3600.0),
    make("rev", angle, 360.0, 1.0),
    radian("rad", angle, 1.0),
    radian("mrad", angle, 1e3),
    radian("urad", angle, 1e6),
    radian("nrad", angle, 1e9),
    // rate
    make("deg/s", rate, 1.0, 1.0),
    make("mdeg/s", rate, 1.0, 1e3),
    make("udeg/s", rate, 1.0, 1e6),
    make("deg/min", rate, 1.0, 60.0),
    make("deg/h", rate, 1.0, 3600.0),
    make("arcsec/s", rate, 1.0, 3600.0),
    make("rpm", rate, 6.0, 1.0),
    make("rev/s", rate, 360.0, 1.0),
    radian("rad/s", rate, 1.0),
    radian("mrad/s", rate, 1e3),
    radian("urad/s", rate, 1e6),
    // acceleration
    make("deg/s^2", accel, 1.0, 1.0),
    make("mdeg/s^2", accel, 1.0, 1e3),
    make("udeg/s^2", accel, 1.0, 1e6),
    radian("rad/s^2", accel, 1.0),
    // time
    make("s", time, 1.0, 1.0),
    make("ms", time, 1.0, 1e3),
    make("us", time, 1.0, 1e6),
    make("ns", time, 1.0, 1e9),
    make("min", time, 60.0, 1.0),
    // others
    make("degC", temperature, 1.0, 1.0),
    make("Hz", frequency, 1.0, 1.0),
    make("kHz", frequency, 1e3, 1.0),
    make("A", current, 1.0, 1.0),
    make("mA", current, 1.0, 1e3),
    make("V", voltage, 1.0, 1.0),
    make("mV", voltage, 1.0, 1e3),
};

}  // namespace

std::string_view to_string(Dimension d) noexcept {
  switch (d) {
    case none: return "count";
    case angle: return "angle";
    case rate: return "rate";
    case accel: return "acceleration";
    case time: return "time";
    case temperature: return "temperature";
    case frequency: return "frequency";
    case current: return "current";
    case voltage: return "voltage";
  }
  return "?";
}

std::string_view canonical_unit(Dimension d) noexcept {
  switch (d) {
    case none: return "";
    case angle: return "deg";
    case rate: return "deg/s";
    case accel: return "deg/s^2";
    case time: return "s";
    case temperature: return "degC";
    case frequency: return "Hz";
    case current: return "A";
    case voltage: return "V";
  }
  return "";
}

std::span<const Unit> units() noexcept { return kUnits; }

const Unit* find_unit(std::string_view name) noexcept {
  for (const auto& u : kUnits)
    if (u.name == name) return &u;
  return nullptr;
}

const Unit& unitless() noexcept { return kUnits[0]; }

Scale Scale::from(double scale, double offset) noexcept {
  Scale s;
  s.written = scale;
  s.offset = offset;
  if (scale != 0.0 && std::isfinite(scale)) {
    const double inv = 1.0 / scale;
    const double n = std::round(inv);
    if (n >= 2.0 && std::fabs(inv - n) <= 1e-9 * n) {
      s.factor = Factor{1.0, n};
      return s;
    }
  }
  s.factor = Factor{scale, 1.0};
  return s;
}

}  // namespace fogrig::devices
