#pragma once
/// Encoders and decoders for the turntable map v1 (docs/protocols.md §2): the register blocks a
/// client writes to command an axis, the telemetry blocks it reads, and the demand check that
/// both the controller (mock) and the client (driver, before sending) apply.
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "fogrig/protocols/turntable_map.hpp"

namespace fogrig::protocols::turntable {

/// One atomic write: FC16 "write multiple registers" (docs/protocols.md: a multi-register value is
/// always written in one FC16), or FC06 when a single register is meant.
struct RegisterWrite {
  std::uint16_t address = 0;
  std::vector<std::uint16_t> values;
  friend bool operator==(const RegisterWrite&, const RegisterWrite&) = default;
};

// ---- per-axis holding block ---------------------------------------------------------------

/// The 30 holding registers of one axis (offsets 0x00..0x1D), decoded.
struct AxisHolding {
  std::uint16_t control = 0;  ///< AXIS_CONTROL bits
  std::uint16_t mode = 0;     ///< MODE (raw; see Mode)
  std::int32_t demand_position_udeg = 0;
  float demand_rate_dps = 0.0f;
  float demand_accel_dps2 = 0.0f;
  float sine_amplitude_deg = 0.0f;
  float sine_frequency_hz = 0.0f;
  float sine_phase_deg = 0.0f;
  std::uint32_t sine_cycles = 0;  ///< 0 = continuous
  float limit_rate_dps = 0.0f;
  float limit_accel_dps2 = 0.0f;
  std::int32_t limit_pos_high_udeg = 0;
  std::int32_t limit_pos_low_udeg = 0;
  std::uint16_t limit_flags = 0;
  float at_rate_tol_dps = 0.0f;
  std::int32_t in_pos_tol_udeg = 0;
  std::uint16_t settle_ms = 0;
  friend bool operator==(const AxisHolding&, const AxisHolding&) = default;
};
using AxisHoldingRegs = std::array<std::uint16_t, hold::kAxisCount>;
[[nodiscard]] AxisHoldingRegs encode(const AxisHolding& h, WordOrder o) noexcept;
[[nodiscard]] AxisHolding decode_axis_holding(std::span<const std::uint16_t, hold::kAxisCount> r,
                                              WordOrder o) noexcept;

// ---- commands ----------------------------------------------------------------------------

/// MODE=RATE and DEMAND_RATE in one FC16 from MODE (5 registers: MODE, DEMAND_POSITION = 0,
/// DEMAND_RATE), or 7 with DEMAND_ACCEL. Raise GO afterwards (axis_control_write).
/// docs/protocols.md example: axis 1, 10 deg/s -> 5 registers from 0x0101.
[[nodiscard]] RegisterWrite rate_demand(int axis, double rate_dps, std::optional<double> accel_dps2,
                                        WordOrder o);
/// MODE=POSITION (absolute target) or RELATIVE_POSITION (step), slew rate and accel: 7 registers.
/// nullopt when the position does not fit int32 micro-degrees or `mode` is not a position mode.
[[nodiscard]] std::optional<RegisterWrite> position_demand(int axis, Mode mode, double position_deg,
                                                           double slew_dps, double accel_dps2,
                                                           WordOrder o);
/// MODE=SINE with amplitude, frequency, phase, cycles (and accel as the ramp): 15 registers
/// from MODE (DEMAND_POSITION and DEMAND_RATE written as 0).
[[nodiscard]] RegisterWrite sine_demand(int axis, double amplitude_deg, double frequency_hz,
                                        double phase_deg, std::uint32_t cycles, double accel_dps2,
                                        WordOrder o);
/// MODE only (OFF, HOME, PROFILE), one register.
[[nodiscard]] RegisterWrite mode_write(int axis, Mode mode);
/// AXIS_CONTROL, one register (FC06).
[[nodiscard]] RegisterWrite axis_control_write(int axis, std::uint16_t bits);
/// SYS_CONTROL, one register (FC06).
[[nodiscard]] RegisterWrite sys_control_write(std::uint16_t bits);
[[nodiscard]] RegisterWrite watchdog_write(std::uint16_t watchdog_ms);
[[nodiscard]] RegisterWrite heartbeat_write(std::uint16_t counter);

/// User limits of an axis (LIMIT_RATE..LIMIT_FLAGS).
struct AxisLimits {
  double rate_dps = 0.0;
  double accel_dps2 = 0.0;
  double position_high_deg = 0.0;
  double position_low_deg = 0.0;
  bool position_limits_active = false;  ///< false on slip-ring (continuous) axes
  friend bool operator==(const AxisLimits&, const AxisLimits&) = default;
};
/// LIMIT_RATE..LIMIT_FLAGS, 9 registers; nullopt if a position does not fit int32 udeg.
[[nodiscard]] std::optional<RegisterWrite> limits_write(int axis, const AxisLimits& l, WordOrder o);

/// AT_RATE / IN_POSITION windows (AT_RATE_TOL..SETTLE_MS).
struct AxisTolerances {
  double at_rate_tol_dps = 0.01;
  double in_position_tol_deg = 0.001;
  std::uint16_t settle_ms = 200;
  friend bool operator==(const AxisTolerances&, const AxisTolerances&) = default;
};
/// AT_RATE_TOL..SETTLE_MS, 5 registers; nullopt if the tolerance does not fit int32 udeg.
[[nodiscard]] std::optional<RegisterWrite> tolerances_write(int axis, const AxisTolerances& t,
                                                            WordOrder o);

// ---- telemetry ---------------------------------------------------------------------------

/// The 26 input registers of one axis (offsets 0x00..0x19): one FC04 read per axis.
struct AxisTelemetry {
  std::uint16_t status = 0;  ///< axis_status bits
  std::uint16_t mode_actual = 0;
  std::int32_t position_udeg = 0;  ///< 0..359999999 on continuous axes
  std::int32_t revolutions = 0;    ///< signed turn count
  float rate_dps = 0.0f;
  float accel_dps2 = 0.0f;
  float following_error_deg = 0.0f;
  std::uint16_t fault_code = 0;
  std::uint16_t reject_code = 0;
  std::uint32_t sample_counter = 0;  ///< +1 per controller update (stale-data detection)
  std::uint32_t timestamp_us = 0;    ///< controller clock, wraps
  float motor_current_a = 0.0f;
  float temperature_c = 0.0f;
  float factory_rate_max_dps = 0.0f;
  float factory_accel_max_dps2 = 0.0f;

  [[nodiscard]] bool has(std::uint16_t status_bit) const noexcept { return (status & status_bit) != 0; }
  [[nodiscard]] FaultCode fault() const noexcept { return static_cast<FaultCode>(fault_code); }
  [[nodiscard]] RejectCode reject() const noexcept { return static_cast<RejectCode>(reject_code); }
  [[nodiscard]] double position_deg() const noexcept { return udeg_to_deg(position_udeg); }
  /// revolutions * 360 + position [deg]: the unwrapped angle on a continuous axis.
  [[nodiscard]] double total_angle_deg() const noexcept {
    return static_cast<double>(revolutions) * 360.0 + position_deg();
  }
  friend bool operator==(const AxisTelemetry&, const AxisTelemetry&) = default;
};
using AxisTelemetryRegs = std::array<std::uint16_t, input::kAxisCount>;
[[nodiscard]] AxisTelemetryRegs encode(const AxisTelemetry& t, WordOrder o) noexcept;
[[nodiscard]] AxisTelemetry decode_axis_telemetry(std::span<const std::uint16_t, input::kAxisCount> r,
                                                  WordOrder o) noexcept;

/// Global input registers 0x0000..0x0007.
struct SystemStatus {
  std::uint16_t sys_status = 0;  ///< sys_status bits
  std::uint16_t protocol_version = kProtocolVersion;
  std::uint16_t axis_count = kAxisCount;
  std::uint16_t heartbeat_echo = 0;
  std::uint32_t uptime_s = 0;
  std::uint32_t sample_counter = 0;
  [[nodiscard]] bool has(std::uint16_t bit) const noexcept { return (sys_status & bit) != 0; }
  friend bool operator==(const SystemStatus&, const SystemStatus&) = default;
};
using SystemStatusRegs = std::array<std::uint16_t, input::kGlobalCount>;
[[nodiscard]] SystemStatusRegs encode(const SystemStatus& s, WordOrder o) noexcept;
[[nodiscard]] SystemStatus decode_system_status(std::span<const std::uint16_t, input::kGlobalCount> r,
                                                WordOrder o) noexcept;

// ---- the demand check (controller semantics) -----------------------------------------------

/// What a demand is checked against: the user limits capped by the factory limits.
struct DemandLimits {
  double rate_max_dps = 0.0;
  double accel_max_dps2 = 0.0;
  double position_low_deg = 0.0;
  double position_high_deg = 0.0;
  bool position_limits_active = false;
};
/// Effective limits of an axis: min(user, factory) for rate and accel (a zero user limit means
/// "not set", so the factory limit applies).
[[nodiscard]] DemandLimits effective_limits(const AxisHolding& h, double factory_rate_max_dps,
                                            double factory_accel_max_dps2) noexcept;
/// Checks the demand part of a holding block (MODE, demands, sine) as the controller does on GO:
/// bad mode, NaN/Inf, rate (or sine peak rate) over limit, accel over limit, position outside
/// the limits (for POSITION; RELATIVE_POSITION against `current_position_deg`). Magnitudes must
/// not be negative: DEMAND_ACCEL (accel over limit), the slew DEMAND_RATE of the position modes
/// (rate over limit), SINE_AMPLITUDE; SINE_FREQUENCY must be > 0 (bad mode). State checks
/// (remote, enabled, fault, moving) are the controller's; this is the value check only.
[[nodiscard]] RejectCode check_demand(const AxisHolding& h, const DemandLimits& lim,
                                      double current_position_deg) noexcept;

}  // namespace fogrig::protocols::turntable
