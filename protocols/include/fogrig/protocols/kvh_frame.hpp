#pragma once
/// KVH "Format A" binary gyro frame (DSP-1750/1760/1775 family), single axis.
/// Specification: docs/protocols.md §1 (36-byte frame, big-endian, CRC-32/MPEG-2).
/// Pure codec: no I/O, no clock.
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string_view>

namespace fogrig::protocols::kvh {

inline constexpr std::array<std::uint8_t, 4> kHeader{0xFE, 0x81, 0xFF, 0x55};
inline constexpr std::size_t kFrameSize = 36;
inline constexpr std::size_t kCrcOffset = 32;
inline constexpr std::uint8_t kStatusZValid = 0x04;  ///< status bit 2: Z valid
inline constexpr unsigned kSequenceModulo = 128;      ///< sequence 0..127, wraps 127 -> 0
inline constexpr unsigned kWireBitsPerByte = 10;      ///< 8N1: start + 8 data + stop
inline constexpr unsigned kDefaultBaud = 921600;
inline constexpr double kMinRateHz = 1.0;
inline constexpr double kMaxRateHz = 10000.0;  ///< the mock's range; the device lists fewer rates
/// Data rates a real DSP-1760 accepts (`=dr`). The mock accepts any rate in [kMinRateHz, kMaxRateHz].
inline constexpr std::array<double, 12> kDeviceRatesHz{1,   5,   10,  25,   50,   100,
                                                       250, 500, 750, 1000, 3600, 5000};

/// What the rotation field (Z) holds; device state, not in the frame.
enum class RotFmt : std::uint8_t {
  delta,  ///< delta angle [rad] over one sample period (the device default)
  rate,   ///< angular rate [deg/s]
};
/// Temperature field units; device state, not in the frame.
enum class TempUnits : std::uint8_t {
  C,      ///< whole degC
  C_100,  ///< 1/100 degC (the mock's default)
};

[[nodiscard]] std::string_view to_string(RotFmt f) noexcept;
[[nodiscard]] std::string_view to_string(TempUnits u) noexcept;
/// Accepts the device spellings "delta" / "rate".
[[nodiscard]] std::optional<RotFmt> parse_rotfmt(std::string_view s) noexcept;
/// Accepts the device spellings "C" / "C_100".
[[nodiscard]] std::optional<TempUnits> parse_temp_units(std::string_view s) noexcept;

/// One frame, field by field (docs/protocols.md §1 table). Values are the raw wire values.
struct Frame {
  float x = 0.0f;  ///< 0.0 on a single-axis unit
  float y = 0.0f;  ///< 0.0 on a single-axis unit
  float z = 0.0f;  ///< the gyro's rotation value, units per RotFmt
  std::array<std::uint8_t, 12> reserved{};  ///< zero, or accelerometers on IMU models
  std::uint8_t status = kStatusZValid;
  std::uint8_t sequence = 0;   ///< 0..127
  std::int16_t temperature = 0;  ///< raw, units per TempUnits

  friend bool operator==(const Frame&, const Frame&) = default;
};

using FrameBytes = std::array<std::uint8_t, kFrameSize>;

/// Encodes a frame and appends its CRC.
[[nodiscard]] FrameBytes encode(const Frame& f) noexcept;
/// Decodes 36 bytes; nullopt when the header or the CRC is wrong.
[[nodiscard]] std::optional<Frame> decode(std::span<const std::uint8_t, kFrameSize> bytes) noexcept;

/// What the host must know about the device to interpret frames.
struct LinkConfig {
  RotFmt rotfmt = RotFmt::delta;
  double rate_hz = 1000.0;  ///< data rate [Hz]; converts delta angles to rates
  TempUnits temp_units = TempUnits::C_100;

  friend bool operator==(const LinkConfig&, const LinkConfig&) = default;
};

/// Z field -> deg/s. delta: rad per sample * rate_hz * 180/pi; rate: as is.
[[nodiscard]] double rotation_to_dps(float z, const LinkConfig& cfg) noexcept;
/// deg/s -> Z field (inverse of rotation_to_dps, rounded to float32).
[[nodiscard]] float dps_to_rotation(double rate_dps, const LinkConfig& cfg) noexcept;
/// Raw temperature field -> degC.
[[nodiscard]] double temperature_to_c(std::int16_t raw, TempUnits u) noexcept;
/// degC -> raw field, rounded to nearest and saturated to int16.
[[nodiscard]] std::int16_t c_to_temperature(double temperature_c, TempUnits u) noexcept;

/// Line budget of a free-running stream: 36 bytes a frame, 10 wire bits a byte.
struct LinkBudget {
  double bits_per_s = 0.0;   ///< what the stream needs
  double utilisation = 0.0;  ///< bits_per_s / baud
  bool feasible = false;     ///< utilisation <= 1 and the rate is within [kMinRateHz, kMaxRateHz]
};
[[nodiscard]] LinkBudget link_budget(double rate_hz, unsigned baud) noexcept;

/// Whether `rate_hz` is one of the real device's rates (kDeviceRatesHz).
[[nodiscard]] bool is_device_rate(double rate_hz) noexcept;

}  // namespace fogrig::protocols::kvh
