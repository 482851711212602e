#include "fogrig/protocols/turntable_codec.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace fogrig::protocols::turntable {
namespace {

// Typed accessors over a register block, so encode/decode read like the map table.
template <std::size_t N>
struct Block {
  std::array<std::uint16_t, N>& r;
  WordOrder o;
  void u16(std::uint16_t off, std::uint16_t v) { r[off] = v; }
  void u32(std::uint16_t off, std::uint32_t v) { put_u32(std::span<std::uint16_t, 2>(&r[off], 2), v, o); }
  void i32(std::uint16_t off, std::int32_t v) { put_i32(std::span<std::uint16_t, 2>(&r[off], 2), v, o); }
  void f32(std::uint16_t off, float v) { put_f32(std::span<std::uint16_t, 2>(&r[off], 2), v, o); }
};
template <std::size_t N>
struct View {
  std::span<const std::uint16_t, N> r;
  WordOrder o;
  std::uint16_t u16(std::uint16_t off) const { return r[off]; }
  std::uint32_t u32(std::uint16_t off) const { return get_u32(std::span<const std::uint16_t, 2>(&r[off], 2), o); }
  std::int32_t i32(std::uint16_t off) const { return get_i32(std::span<const std::uint16_t, 2>(&r[off], 2), o); }
  float f32(std::uint16_t off) const { return get_f32(std::span<const std::uint16_t, 2>(&r[off], 2), o); }
};

RegisterWrite slice(int axis, const AxisHoldingRegs& regs, std::uint16_t first, std::uint16_t count) {
  RegisterWrite w;
  w.address = static_cast<std::uint16_t>(axis_base(axis) + first);
  w.values.assign(regs.begin() + first, regs.begin() + first + count);
  return w;
}

}  // namespace

AxisHoldingRegs encode(const AxisHolding& h, WordOrder o) noexcept {
  AxisHoldingRegs regs{};
  Block<hold::kAxisCount> b{regs, o};
  b.u16(hold::AXIS_CONTROL, h.control);
  b.u16(hold::MODE, h.mode);
  b.i32(hold::DEMAND_POSITION, h.demand_position_udeg);
  b.f32(hold::DEMAND_RATE, h.demand_rate_dps);
  b.f32(hold::DEMAND_ACCEL, h.demand_accel_dps2);
  b.f32(hold::SINE_AMPLITUDE, h.sine_amplitude_deg);
  b.f32(hold::SINE_FREQUENCY, h.sine_frequency_hz);
  b.f32(hold::SINE_PHASE, h.sine_phase_deg);
  b.u32(hold::SINE_CYCLES, h.sine_cycles);
  b.f32(hold::LIMIT_RATE, h.limit_rate_dps);
  b.f32(hold::LIMIT_ACCEL, h.limit_accel_dps2);
  b.i32(hold::LIMIT_POS_HIGH, h.limit_pos_high_udeg);
  b.i32(hold::LIMIT_POS_LOW, h.limit_pos_low_udeg);
  b.u16(hold::LIMIT_FLAGS, h.limit_flags);
  b.f32(hold::AT_RATE_TOL, h.at_rate_tol_dps);
  b.i32(hold::IN_POS_TOL, h.in_pos_tol_udeg);
  b.u16(hold::SETTLE_MS, h.settle_ms);
  return regs;
}

AxisHolding decode_axis_holding(std::span<const std::uint16_t, hold::kAxisCount> r, WordOrder o) noexcept {
  const View<hold::kAxisCount> v{r, o};
  AxisHolding h;
  h.control = v.u16(hold::AXIS_CONTROL);
  h.mode = v.u16(hold::MODE);
  h.demand_position_udeg = v.i32(hold::DEMAND_POSITION);
  h.demand_rate_dps = v.f32(hold::DEMAND_RATE);
  h.demand_accel_dps2 = v.f32(hold::DEMAND_ACCEL);
  h.sine_amplitude_deg = v.f32(hold::SINE_AMPLITUDE);
  h.sine_frequency_hz = v.f32(hold::SINE_FREQUENCY);
  h.sine_phase_deg = v.f32(hold::SINE_PHASE);
  h.sine_cycles = v.u32(hold::SINE_CYCLES);
  h.limit_rate_dps = v.f32(hold::LIMIT_RATE);
  h.limit_accel_dps2 = v.f32(hold::LIMIT_ACCEL);
  h.limit_pos_high_udeg = v.i32(hold::LIMIT_POS_HIGH);
  h.limit_pos_low_udeg = v.i32(hold::LIMIT_POS_LOW);
  h.limit_flags = v.u16(hold::LIMIT_FLAGS);
  h.at_rate_tol_dps = v.f32(hold::AT_RATE_TOL);
  h.in_pos_tol_udeg = v.i32(hold::IN_POS_TOL);
  h.settle_ms = v.u16(hold::SETTLE_MS);
  return h;
}

RegisterWrite rate_demand(int axis, double rate_dps, std::optional<double> accel_dps2, WordOrder o) {
  AxisHolding h;
  h.mode = static_cast<std::uint16_t>(Mode::rate);
  h.demand_rate_dps = static_cast<float>(rate_dps);
  h.demand_accel_dps2 = static_cast<float>(accel_dps2.value_or(0.0));
  const auto regs = encode(h, o);
  const std::uint16_t count = accel_dps2 ? 7 : 5;  // MODE .. DEMAND_RATE [.. DEMAND_ACCEL]
  return slice(axis, regs, hold::MODE, count);
}

std::optional<RegisterWrite> position_demand(int axis, Mode mode, double position_deg, double slew_dps,
                                             double accel_dps2, WordOrder o) {
  if (mode != Mode::position && mode != Mode::relative_position) return std::nullopt;
  const auto udeg = deg_to_udeg(position_deg);
  if (!udeg) return std::nullopt;
  AxisHolding h;
  h.mode = static_cast<std::uint16_t>(mode);
  h.demand_position_udeg = *udeg;
  h.demand_rate_dps = static_cast<float>(slew_dps);
  h.demand_accel_dps2 = static_cast<float>(accel_dps2);
  return slice(axis, encode(h, o), hold::MODE, 7);
}

RegisterWrite sine_demand(int axis, double amplitude_deg, double frequency_hz, double phase_deg,
                          std::uint32_t cycles, double accel_dps2, WordOrder o) {
  AxisHolding h;
  h.mode = static_cast<std::uint16_t>(Mode::sine);
  h.demand_accel_dps2 = static_cast<float>(accel_dps2);
  h.sine_amplitude_deg = static_cast<float>(amplitude_deg);
  h.sine_frequency_hz = static_cast<float>(frequency_hz);
  h.sine_phase_deg = static_cast<float>(phase_deg);
  h.sine_cycles = cycles;
  return slice(axis, encode(h, o), hold::MODE, hold::SINE_CYCLES + 2 - hold::MODE);
}

RegisterWrite mode_write(int axis, Mode mode) {
  return {static_cast<std::uint16_t>(axis_base(axis) + hold::MODE), {static_cast<std::uint16_t>(mode)}};
}
RegisterWrite axis_control_write(int axis, std::uint16_t bits) {
  return {static_cast<std::uint16_t>(axis_base(axis) + hold::AXIS_CONTROL), {bits}};
}
RegisterWrite sys_control_write(std::uint16_t bits) { return {hold::SYS_CONTROL, {bits}}; }
RegisterWrite watchdog_write(std::uint16_t watchdog_ms) { return {hold::WATCHDOG_MS, {watchdog_ms}}; }
RegisterWrite heartbeat_write(std::uint16_t counter) { return {hold::HEARTBEAT, {counter}}; }

std::optional<RegisterWrite> limits_write(int axis, const AxisLimits& l, WordOrder o) {
  const auto hi = deg_to_udeg(l.position_high_deg);
  const auto lo = deg_to_udeg(l.position_low_deg);
  if (!hi || !lo) return std::nullopt;
  AxisHolding h;
  h.limit_rate_dps = static_cast<float>(l.rate_dps);
  h.limit_accel_dps2 = static_cast<float>(l.accel_dps2);
  h.limit_pos_high_udeg = *hi;
  h.limit_pos_low_udeg = *lo;
  h.limit_flags = l.position_limits_active ? limit_flags::POSITION_LIMITS_ACTIVE : 0;
  return slice(axis, encode(h, o), hold::LIMIT_RATE, hold::LIMIT_FLAGS + 1 - hold::LIMIT_RATE);
}

std::optional<RegisterWrite> tolerances_write(int axis, const AxisTolerances& t, WordOrder o) {
  const auto tol = deg_to_udeg(t.in_position_tol_deg);
  if (!tol) return std::nullopt;
  AxisHolding h;
  h.at_rate_tol_dps = static_cast<float>(t.at_rate_tol_dps);
  h.in_pos_tol_udeg = *tol;
  h.settle_ms = t.settle_ms;
  return slice(axis, encode(h, o), hold::AT_RATE_TOL, hold::SETTLE_MS + 1 - hold::AT_RATE_TOL);
}

AxisTelemetryRegs encode(const AxisTelemetry& t, WordOrder o) noexcept {
  AxisTelemetryRegs regs{};
  Block<input::kAxisCount> b{regs, o};
  b.u16(input::STATUS, t.status);
  b.u16(input::MODE_ACTUAL, t.mode_actual);
  b.i32(input::POSITION, t.position_udeg);
  b.i32(input::REVOLUTIONS, t.revolutions);
  b.f32(input::RATE, t.rate_dps);
  b.f32(input::ACCEL, t.accel_dps2);
  b.f32(input::FOLLOWING_ERROR, t.following_error_deg);
  b.u16(input::FAULT_CODE, t.fault_code);
  b.u16(input::REJECT_CODE, t.reject_code);
  b.u32(input::AXIS_SAMPLE_COUNTER, t.sample_counter);
  b.u32(input::TIMESTAMP_US, t.timestamp_us);
  b.f32(input::MOTOR_CURRENT, t.motor_current_a);
  b.f32(input::TEMPERATURE, t.temperature_c);
  b.f32(input::FACTORY_RATE_MAX, t.factory_rate_max_dps);
  b.f32(input::FACTORY_ACCEL_MAX, t.factory_accel_max_dps2);
  return regs;
}

AxisTelemetry decode_axis_telemetry(std::span<const std::uint16_t, input::kAxisCount> r,
                                    WordOrder o) noexcept {
  const View<input::kAxisCount> v{r, o};
  AxisTelemetry t;
  t.status = v.u16(input::STATUS);
  t.mode_actual = v.u16(input::MODE_ACTUAL);
  t.position_udeg = v.i32(input::POSITION);
  t.revolutions = v.i32(input::REVOLUTIONS);
  t.rate_dps = v.f32(input::RATE);
  t.accel_dps2 = v.f32(input::ACCEL);
  t.following_error_deg = v.f32(input::FOLLOWING_ERROR);
  t.fault_code = v.u16(input::FAULT_CODE);
  t.reject_code = v.u16(input::REJECT_CODE);
  t.sample_counter = v.u32(input::AXIS_SAMPLE_COUNTER);
  t.timestamp_us = v.u32(input::TIMESTAMP_US);
  t.motor_current_a = v.f32(input::MOTOR_CURRENT);
  t.temperature_c = v.f32(input::TEMPERATURE);
  t.factory_rate_max_dps = v.f32(input::FACTORY_RATE_MAX);
  t.factory_accel_max_dps2 = v.f32(input::FACTORY_ACCEL_MAX);
  return t;
}

SystemStatusRegs encode(const SystemStatus& s, WordOrder o) noexcept {
  SystemStatusRegs regs{};
  Block<input::kGlobalCount> b{regs, o};
  b.u16(input::SYS_STATUS, s.sys_status);
  b.u16(input::PROTOCOL_VERSION, s.protocol_version);
  b.u16(input::AXIS_COUNT, s.axis_count);
  b.u16(input::HEARTBEAT_ECHO, s.heartbeat_echo);
  b.u32(input::UPTIME_S, s.uptime_s);
  b.u32(input::SAMPLE_COUNTER, s.sample_counter);
  return regs;
}

SystemStatus decode_system_status(std::span<const std::uint16_t, input::kGlobalCount> r,
                                  WordOrder o) noexcept {
  const View<input::kGlobalCount> v{r, o};
  SystemStatus s;
  s.sys_status = v.u16(input::SYS_STATUS);
  s.protocol_version = v.u16(input::PROTOCOL_VERSION);
  s.axis_count = v.u16(input::AXIS_COUNT);
  s.heartbeat_echo = v.u16(input::HEARTBEAT_ECHO);
  s.uptime_s = v.u32(input::UPTIME_S);
  s.sample_counter = v.u32(input::SAMPLE_COUNTER);
  return s;
}

DemandLimits effective_limits(const AxisHolding& h, double factory_rate_max_dps,
                              double factory_accel_max_dps2) noexcept {
  DemandLimits l;
  const auto cap = [](float user, double factory) {
    return (user > 0.0f && std::isfinite(user)) ? std::min(static_cast<double>(user), factory) : factory;
  };
  l.rate_max_dps = cap(h.limit_rate_dps, factory_rate_max_dps);
  l.accel_max_dps2 = cap(h.limit_accel_dps2, factory_accel_max_dps2);
  l.position_low_deg = udeg_to_deg(h.limit_pos_low_udeg);
  l.position_high_deg = udeg_to_deg(h.limit_pos_high_udeg);
  l.position_limits_active = (h.limit_flags & limit_flags::POSITION_LIMITS_ACTIVE) != 0;
  return l;
}

RejectCode check_demand(const AxisHolding& h, const DemandLimits& lim,
                        double current_position_deg) noexcept {
  const auto mode = mode_from_u16(h.mode);
  if (!mode) return RejectCode::bad_mode;
  const auto finite = [](float v) { return std::isfinite(v); };
  if (!finite(h.demand_rate_dps) || !finite(h.demand_accel_dps2) || !finite(h.sine_amplitude_deg) ||
      !finite(h.sine_frequency_hz) || !finite(h.sine_phase_deg))
    return RejectCode::not_finite;
  // DEMAND_ACCEL is a magnitude in [0, limit] (0: the effective LIMIT_ACCEL); a negative one is
  // out of that range (a controller must not read it as "0, use the limit").
  if (h.demand_accel_dps2 < 0.0f || h.demand_accel_dps2 > lim.accel_max_dps2)
    return RejectCode::accel_over_limit;
  switch (*mode) {
    case Mode::rate:  // a signed rate: its sign is the direction
      if (std::fabs(h.demand_rate_dps) > lim.rate_max_dps) return RejectCode::rate_over_limit;
      break;
    case Mode::position:
    case Mode::relative_position: {
      // DEMAND_RATE is the slew here, a magnitude in [0, limit] (0: LIMIT_RATE).
      if (h.demand_rate_dps < 0.0f || h.demand_rate_dps > lim.rate_max_dps)
        return RejectCode::rate_over_limit;
      if (lim.position_limits_active) {
        const double target = *mode == Mode::position
                                  ? udeg_to_deg(h.demand_position_udeg)
                                  : current_position_deg + udeg_to_deg(h.demand_position_udeg);
        if (target < lim.position_low_deg || target > lim.position_high_deg)
          return RejectCode::position_out_of_limits;
      }
      break;
    }
    case Mode::sine: {
      // A sine needs a frequency > 0 (0 Hz is no sine: it would hold a constant offset forever)
      // and an amplitude >= 0.
      if (!(h.sine_frequency_hz > 0.0f) || h.sine_amplitude_deg < 0.0f) return RejectCode::bad_mode;
      // Peak rate A*2*pi*f and peak acceleration A*(2*pi*f)^2 of the sine must fit the limits.
      const double w = 2.0 * std::numbers::pi * h.sine_frequency_hz;
      if (h.sine_amplitude_deg * w > lim.rate_max_dps) return RejectCode::rate_over_limit;
      if (h.sine_amplitude_deg * w * w > lim.accel_max_dps2) return RejectCode::accel_over_limit;
      if (lim.position_limits_active &&
          (current_position_deg + h.sine_amplitude_deg > lim.position_high_deg ||
           current_position_deg - h.sine_amplitude_deg < lim.position_low_deg))
        return RejectCode::position_out_of_limits;
      break;
    }
    case Mode::off:
    case Mode::profile:
    case Mode::home:
      break;
  }
  return RejectCode::ok;
}

}  // namespace fogrig::protocols::turntable
