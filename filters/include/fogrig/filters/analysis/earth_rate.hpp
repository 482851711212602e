#pragma once
/// Earth's rate along a gyro's input axis: the one constant and the one geometry rule of the
/// rig (the plans' mounting, the calibration, the segment truth all use these).
#include <cstdint>

namespace fogrig::filters::analysis {

/// Earth's rotation rate [deg/h]: 7.292115e-5 rad/s (WGS 84; docs/protocols.md §3's 15.041 deg/h
/// to more digits). The mock bench simulates the same value (docs/mock.md, "Geometry").
inline constexpr double kEarthRateDegH = 15.041067;
/// The same in deg/s.
inline constexpr double kEarthRateDps = kEarthRateDegH / 3600.0;

/// Orientation of the gyro's input axis (positive sense) in the local level frame.
enum class InputAxis : std::uint8_t { up, down, north, south, east, west };

/// Where the rig stands and how the gyro's input axis points: Earth's rate along the input axis
/// is kEarthRateDegH times sin(latitude) for up (minus for down), cos(latitude) for north (minus
/// for south), and 0 for east and west.
struct EarthRateSetup {
  double latitude_deg = 0.0;
  InputAxis axis = InputAxis::up;
};

/// Earth's rate along the input axis [deg/h].
[[nodiscard]] double earth_rate_along_axis_deg_h(const EarthRateSetup& setup) noexcept;

}  // namespace fogrig::filters::analysis
