#include "fogrig/mocks/turntable_sim.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>

namespace fogrig::mocks {
namespace {

namespace tt = protocols::turntable;
using tt::FaultCode;
using tt::Mode;
using tt::RejectCode;

constexpr double kMovingDps = 1e-4;  // below this an axis counts as at rest
constexpr double kRad = std::numbers::pi / 180.0;
constexpr double kDeg = 180.0 / std::numbers::pi;

double approach(double v, double goal, double max_step) {
  if (goal > v) return std::min(goal, v + max_step);
  return std::max(goal, v - max_step);
}
double sign(double v) {
  return v < 0.0 ? -1.0 : 1.0;
}
double mod360(double deg) {
  const double m = std::fmod(deg, 360.0);
  return m < 0.0 ? m + 360.0 : m;
}

}  // namespace

TurntableSim::TurntableSim(const TableConfig& cfg, WallTime wall_start)
    : cfg_(cfg), dt_(1.0 / cfg.update_hz), last_heartbeat_(wall_start) {
  for (int n = 1; n <= 3; ++n) {
    Axis& a = ax(n);
    a.cfg = cfg.axes[static_cast<std::size_t>(n - 1)];
    a.theta = a.cfg.initial_position_deg;
    a.ref_theta = a.theta;
    a.homed = a.cfg.homed;
    a.ripple = a.cfg.ripple_ppm * 1e-6;
    a.ripple_phase = a.cfg.ripple_phase_deg * kRad;
    tt::AxisHolding h;
    h.limit_rate_dps = static_cast<float>(a.cfg.limit_rate_dps);
    h.limit_accel_dps2 = static_cast<float>(a.cfg.limit_accel_dps2);
    h.limit_pos_high_udeg = tt::deg_to_udeg(a.cfg.limit_pos_high_deg).value_or(0);
    h.limit_pos_low_udeg = tt::deg_to_udeg(a.cfg.limit_pos_low_deg).value_or(0);
    h.limit_flags = a.cfg.position_limits_active ? tt::limit_flags::POSITION_LIMITS_ACTIVE : 0;
    h.at_rate_tol_dps = static_cast<float>(a.cfg.at_rate_tol_dps);
    h.in_pos_tol_udeg = tt::deg_to_udeg(a.cfg.in_pos_tol_deg).value_or(0);
    h.settle_ms = a.cfg.settle_ms;
    axis_hold_[static_cast<std::size_t>(n - 1)] = tt::encode(h, cfg_.word_order);
    refresh_block(n);
  }
  if (cfg.remote_at_start) {
    global_hold_[tt::hold::SYS_CONTROL] = tt::sys_control::REQUEST_REMOTE;
    remote_ = !local_;
  }
}

// ---- kinematics ------------------------------------------------------------------------------

double TurntableSim::true_angle(const Axis& a, double servo_deg) const noexcept {
  // The ripple rate*e*sin(angle + phase) integrates to -e cos(angle + phase) [rad].
  return servo_deg +
         a.ripple * kDeg * (std::cos(a.ripple_phase) - std::cos(servo_deg * kRad + a.ripple_phase));
}

TurntableSim::Kinematics TurntableSim::kinematics(int axis, double tau) const noexcept {
  const Axis& a = ax(axis);
  const double servo = a.theta + a.omega * tau + 0.5 * a.accel * tau * tau;
  const double rate = a.omega + a.accel * tau;
  return {true_angle(a, servo), rate * (1.0 + a.ripple * std::sin(servo * kRad + a.ripple_phase))};
}

double TurntableSim::angle_increment_deg(int axis, double ta, double tb) const noexcept {
  const Axis& a = ax(axis);
  const double servo_a = a.omega * ta + 0.5 * a.accel * ta * ta;
  const double servo_b = a.omega * tb + 0.5 * a.accel * tb * tb;
  const double d = servo_b - servo_a;  // without subtracting two large absolute angles
  if (a.ripple == 0.0) return d;
  const double pa = (a.theta + servo_a) * kRad + a.ripple_phase;
  const double pb = (a.theta + servo_b) * kRad + a.ripple_phase;
  return d + a.ripple * kDeg * (std::cos(pa) - std::cos(pb));
}

// ---- registers -------------------------------------------------------------------------------

std::uint16_t TurntableSim::holding(std::uint16_t address) const noexcept {
  const int axis = address >> 8;
  if (axis == 0) return address < global_hold_.size() ? global_hold_[address] : 0;
  const std::uint16_t off = static_cast<std::uint16_t>(address - tt::axis_base(axis));
  return off < tt::hold::kAxisCount ? axis_hold_[static_cast<std::size_t>(axis - 1)][off] : 0;
}

bool TurntableSim::accepts_write(std::uint16_t address,
                                 std::span<const std::uint16_t> values) const {
  for (int n = 1; n <= 3; ++n) {
    const std::uint16_t base = tt::axis_base(n);
    const auto touched = [&](std::uint16_t reg) {  // a 32-bit value is always written whole
      const std::size_t first = address, at = std::size_t{base} + reg;
      return first <= at && at < first + values.size();
    };
    bool any = false;
    for (const std::uint16_t reg : {tt::hold::LIMIT_RATE, tt::hold::LIMIT_ACCEL,
                                    tt::hold::LIMIT_FLAGS, tt::hold::AT_RATE_TOL,
                                    tt::hold::IN_POS_TOL})
      any = any || touched(reg);
    if (!any) continue;
    tt::AxisHoldingRegs regs = axis_hold_[static_cast<std::size_t>(n - 1)];
    for (std::size_t i = 0; i < values.size(); ++i) {
      const int off = address + static_cast<int>(i) - base;
      if (off >= 0 && off < tt::hold::kAxisCount) regs[static_cast<std::size_t>(off)] = values[i];
    }
    const tt::AxisHolding h = tt::decode_axis_holding(regs, cfg_.word_order);
    const auto usable = [](float v) { return std::isfinite(v) && v >= 0.0f; };
    if (touched(tt::hold::LIMIT_RATE) && !usable(h.limit_rate_dps)) return false;
    if (touched(tt::hold::LIMIT_ACCEL) && !usable(h.limit_accel_dps2)) return false;
    if (touched(tt::hold::AT_RATE_TOL) && !usable(h.at_rate_tol_dps)) return false;
    if (touched(tt::hold::IN_POS_TOL) && h.in_pos_tol_udeg < 0) return false;
    if (touched(tt::hold::LIMIT_FLAGS) &&
        (h.limit_flags & ~tt::limit_flags::POSITION_LIMITS_ACTIVE) != 0)
      return false;
  }
  return true;
}

void TurntableSim::write_holding(std::uint16_t address, std::span<const std::uint16_t> values,
                                 WallTime now) {
  // Store everything first, then act: an FC16 carrying AXIS_CONTROL together with the demands
  // acts on the demands it carries.
  std::array<std::uint16_t, 125> old{};
  for (std::size_t i = 0; i < values.size() && i < old.size(); ++i) {
    const auto addr = static_cast<std::uint16_t>(address + i);
    old[i] = holding(addr);
    const int axis = addr >> 8;
    if (axis == 0) {
      if (addr < global_hold_.size()) global_hold_[addr] = values[i];
    } else if (tt::valid_axis(axis) && addr - tt::axis_base(axis) < tt::hold::kAxisCount) {
      axis_hold_[static_cast<std::size_t>(axis - 1)][addr - tt::axis_base(axis)] = values[i];
    }
  }
  for (int n = 1; n <= 3; ++n) refresh_block(n);
  for (std::size_t i = 0; i < values.size() && i < old.size(); ++i) {
    const auto addr = static_cast<std::uint16_t>(address + i);
    const std::uint16_t v = values[i];
    const int axis = addr >> 8;
    if (axis == 0) {
      if (addr == tt::hold::SYS_CONTROL) {
        on_sys_control(old[i], now);
      } else if (addr == tt::hold::HEARTBEAT) {
        if (v != old[i]) last_heartbeat_ = now;
      } else if (addr == tt::hold::WATCHDOG_MS) {
        if (old[i] == 0 && v != 0) last_heartbeat_ = now;  // arming starts the clock
      }
    } else if (tt::valid_axis(axis) && addr - tt::axis_base(axis) == tt::hold::AXIS_CONTROL) {
      on_axis_control(axis, v, now);
    }
  }
}

void TurntableSim::refresh_block(int axis) {
  const std::size_t i = static_cast<std::size_t>(axis - 1);
  blocks_[i] = tt::decode_axis_holding(axis_hold_[i], cfg_.word_order);
  limits_[i] = tt::effective_limits(blocks_[i], axes_[i].cfg.factory_rate_max_dps,
                                    axes_[i].cfg.factory_accel_max_dps2);
}

tt::AxisTelemetry TurntableSim::telemetry(int axis) const {
  const Axis& a = ax(axis);
  namespace st = tt::axis_status;
  tt::AxisTelemetry t;
  const double follow =
      (a.motion == Motion::move || a.motion == Motion::sine) ? a.ref_theta - a.theta : 0.0;
  std::uint16_t s = 0;
  if (a.enabled) s |= st::ENABLED;
  if (moving(a)) s |= st::MOVING;
  if (a.at_rate) s |= st::AT_RATE;
  if (a.in_position) s |= st::IN_POSITION;
  if (a.homed) s |= st::HOMED;
  if (a.fault != FaultCode::none) s |= st::FAULT;
  if (std::fabs(follow) > 1.0) s |= st::WARNING;
  if (a.limit_high) s |= st::LIMIT_HIGH;
  if (a.limit_low) s |= st::LIMIT_LOW;
  if (a.rate_limited) s |= st::RATE_LIMITED;
  if (a.accel_limited) s |= st::ACCEL_LIMITED;
  if (estop_active() || a.fault == FaultCode::estop) s |= st::ESTOP;
  if (remote_) s |= st::REMOTE;
  if (a.rejected) s |= st::CMD_REJECTED;
  if (a.motion == Motion::profile) s |= st::PROFILE_ACTIVE;
  if (watchdog_tripped_ || a.fault == FaultCode::watchdog) s |= st::WATCHDOG;
  t.status = s;
  t.mode_actual = static_cast<std::uint16_t>(a.mode_actual);
  const Kinematics k = kinematics(axis, 0.0);
  if (a.cfg.continuous) {
    auto rev = static_cast<std::int64_t>(std::floor(k.angle_deg / 360.0));
    auto udeg = std::llround((k.angle_deg - 360.0 * static_cast<double>(rev)) * 1e6);
    if (udeg >= 360000000) {
      udeg -= 360000000;
      ++rev;
    }
    t.position_udeg = static_cast<std::int32_t>(udeg);
    t.revolutions = static_cast<std::int32_t>(rev);
  } else {
    const double u = std::clamp(std::round(k.angle_deg * 1e6), -2147483648.0, 2147483647.0);
    t.position_udeg = static_cast<std::int32_t>(u);
    t.revolutions = 0;
  }
  t.rate_dps = static_cast<float>(k.rate_dps);
  t.accel_dps2 = static_cast<float>(a.accel);
  t.following_error_deg = static_cast<float>(follow);
  t.fault_code = static_cast<std::uint16_t>(a.fault);
  t.reject_code = static_cast<std::uint16_t>(a.reject);
  t.sample_counter = static_cast<std::uint32_t>(steps_);
  t.timestamp_us = static_cast<std::uint32_t>(static_cast<std::uint64_t>(time_s() * 1e6));
  const double current =
      a.cfg.current_per_accel_a * a.accel +
      (std::fabs(a.omega) > kMovingDps ? a.cfg.friction_current_a * sign(a.omega) : 0.0);
  t.motor_current_a = static_cast<float>(current);
  t.temperature_c = static_cast<float>(a.cfg.ambient_c + 0.5 * current * current);
  t.factory_rate_max_dps = static_cast<float>(a.cfg.factory_rate_max_dps);
  t.factory_accel_max_dps2 = static_cast<float>(a.cfg.factory_accel_max_dps2);
  return t;
}

tt::SystemStatus TurntableSim::system_status() const {
  namespace ss = tt::sys_status;
  tt::SystemStatus s;
  std::uint16_t b = ss::SIMULATION;
  if (remote_) b |= ss::REMOTE;
  if (hw_estop_) b |= ss::HW_ESTOP_OPEN;
  if (guard_open_) b |= ss::GUARD_OPEN;
  if (!estop_active()) b |= ss::AMP_POWER_OK;
  if (watchdog_tripped_) b |= ss::WATCHDOG_TRIPPED;
  for (const Axis& a : axes_)
    if (a.fault != FaultCode::none) b |= ss::ANY_AXIS_FAULT;
  s.sys_status = b;
  s.heartbeat_echo = global_hold_[tt::hold::HEARTBEAT];
  s.uptime_s = static_cast<std::uint32_t>(time_s());
  s.sample_counter = static_cast<std::uint32_t>(steps_);
  return s;
}

void TurntableSim::read_input(std::uint16_t address, std::span<std::uint16_t> out) const {
  std::optional<tt::SystemStatusRegs> sys;
  std::array<std::optional<tt::AxisTelemetryRegs>, 3> axis;
  for (std::size_t i = 0; i < out.size(); ++i) {
    const auto addr = static_cast<std::uint16_t>(address + i);
    const int n = addr >> 8;
    if (n == 0) {
      if (!sys) sys = tt::encode(system_status(), cfg_.word_order);
      out[i] = addr < sys->size() ? (*sys)[addr] : 0;
    } else if (tt::valid_axis(n)) {
      auto& regs = axis[static_cast<std::size_t>(n - 1)];
      if (!regs) regs = tt::encode(telemetry(n), cfg_.word_order);
      const std::size_t off = addr - tt::axis_base(n);
      out[i] = off < regs->size() ? (*regs)[off] : 0;
    } else {
      out[i] = 0;
    }
  }
}

// ---- commands --------------------------------------------------------------------------------

void TurntableSim::on_sys_control(std::uint16_t old, WallTime now) {
  namespace sc = tt::sys_control;
  const std::uint16_t v = global_hold_[tt::hold::SYS_CONTROL];
  const auto rising = static_cast<std::uint16_t>(v & ~old);
  if (rising & sc::ESTOP) sw_estop_ = true;
  if (rising & sc::FAULT_RESET) {
    if (!(v & sc::ESTOP)) sw_estop_ = false;  // the latch holds while its request bit stays set
    if (watchdog_tripped_) {
      watchdog_tripped_ = false;
      last_heartbeat_ = now;
    }
    for (int n = 1; n <= 3; ++n) reset_fault(n, now);
  }
  if (rising & sc::STOP_ALL)
    for (Axis& a : axes_) controlled_stop(a);
  const bool remote = (v & sc::REQUEST_REMOTE) && !local_;
  if (remote_ && !remote)
    for (Axis& a : axes_) controlled_stop(a);
  remote_ = remote;
}

void TurntableSim::on_axis_control(int axis, std::uint16_t v, WallTime now) {
  namespace ac = tt::axis_control;
  Axis& a = ax(axis);
  const auto rising = static_cast<std::uint16_t>(v & ~a.control_prev);
  const auto falling = static_cast<std::uint16_t>(a.control_prev & ~v);
  a.control_prev = v;
  if (rising & ac::FAULT_RESET) reset_fault(axis, now);
  if (rising & ac::ENABLE) {
    if (!remote_) {
      reject(axis, RejectCode::not_remote);
    } else if (a.fault != FaultCode::none) {
      reject(axis, RejectCode::fault_active);
    } else {
      a.enabled = true;
      accept_reject_clear(a);
    }
  }
  if ((falling & ac::ENABLE) && a.enabled) {
    a.enabled = false;
    controlled_stop(a);
  }
  if (rising & ac::STOP) controlled_stop(a);
  if (rising & ac::HOME) go(axis, true);
  if (rising & ac::GO) go(axis, false);
}

void TurntableSim::reject(int axis, RejectCode code) {
  Axis& a = ax(axis);
  a.reject = code;
  a.rejected = true;
}

void TurntableSim::accept_reject_clear(Axis& a) {
  a.reject = RejectCode::ok;
  a.rejected = false;
}

void TurntableSim::go(int axis, bool home_request) {
  Axis& a = ax(axis);
  tt::AxisHolding h = holding_block(axis);  // a copy: the profile check edits it
  if (!remote_) return reject(axis, RejectCode::not_remote);
  if (a.fault != FaultCode::none) return reject(axis, RejectCode::fault_active);
  if (!a.enabled) return reject(axis, RejectCode::not_enabled);
  const auto mode = home_request ? std::optional<Mode>(Mode::home) : tt::mode_from_u16(h.mode);
  if (!mode) return reject(axis, RejectCode::bad_mode);
  if (moving(a) && *mode != a.mode_actual && *mode != Mode::off)
    return reject(axis, RejectCode::mode_change_while_moving);
  const tt::DemandLimits& lim = limits(axis);
  if (!home_request) {
    RejectCode code = tt::check_demand(h, lim, a.theta);
    if (code == RejectCode::ok && *mode == Mode::profile) {
      if (cfg_.profile.empty()) code = RejectCode::bad_mode;
      for (const ProfileSegment& seg : cfg_.profile) {
        tt::AxisHolding seg_h = h;
        seg_h.mode = static_cast<std::uint16_t>(Mode::rate);
        seg_h.demand_rate_dps = static_cast<float>(seg.rate_dps);
        if (code == RejectCode::ok) code = tt::check_demand(seg_h, lim, a.theta);
      }
    }
    if (code != RejectCode::ok) return reject(axis, code);
  }
  accept_reject_clear(a);
  const double accel =
      h.demand_accel_dps2 > 0.0f ? static_cast<double>(h.demand_accel_dps2) : lim.accel_max_dps2;
  a.window_since = -1.0;
  a.at_rate = a.in_position = false;
  const auto start_move = [&](double target, double slew, double acc) {
    if (a.motion != Motion::move) {
      a.ref_theta = a.theta;
      a.ref_omega = a.omega;
    }
    a.target = target;
    a.demand_rate = slew;
    a.demand_accel = acc;
    a.move_done = false;
    a.motion = Motion::move;
  };
  switch (*mode) {
    case Mode::off:
      controlled_stop(a);
      return;  // MODE_ACTUAL goes to OFF once the axis is at rest
    case Mode::rate:
      if (a.motion != Motion::rate) a.ref_omega = a.omega;
      a.demand_rate = h.demand_rate_dps;
      a.demand_accel = accel;
      a.motion = Motion::rate;
      a.homing = false;
      break;
    case Mode::position:
    case Mode::relative_position: {
      const double demand = tt::udeg_to_deg(h.demand_position_udeg);
      const double slew = h.demand_rate_dps != 0.0f
                              ? std::fabs(static_cast<double>(h.demand_rate_dps))
                              : lim.rate_max_dps;
      double target = 0.0;
      if (*mode == Mode::relative_position) {
        // Steps add to the last commanded target when the axis holds one, as a controller does.
        const bool holding_target =
            a.motion == Motion::move &&
            (a.mode_actual == Mode::position || a.mode_actual == Mode::relative_position);
        target = (holding_target ? a.target : a.theta) + demand;
      } else if (lim.position_limits_active || !a.cfg.continuous) {
        target = demand;
      } else {
        // Continuous axis: the demand is a position on the circle; go the short way.
        double d = mod360(demand) - mod360(a.theta);
        if (d > 180.0) d -= 360.0;
        if (d < -180.0) d += 360.0;
        target = a.theta + d;
      }
      start_move(target, slew, accel);
      a.homing = false;
      break;
    }
    case Mode::sine: {
      a.sine_amp = h.sine_amplitude_deg;
      a.sine_w = 2.0 * std::numbers::pi * h.sine_frequency_hz;
      a.sine_phase = h.sine_phase_deg * kRad;
      a.sine_t0 = time_s();
      a.sine_end = (h.sine_cycles > 0 && h.sine_frequency_hz > 0.0f)
                       ? static_cast<double>(h.sine_cycles) / h.sine_frequency_hz
                       : 0.0;
      // DEMAND_ACCEL, when given, ramps the amplitude up so the start is smooth.
      const double peak_rate = a.sine_amp * a.sine_w;
      a.sine_ramp =
          (h.demand_accel_dps2 > 0.0f && peak_rate > 0.0) ? peak_rate / h.demand_accel_dps2 : 0.0;
      a.sine_center = a.sine_ramp > 0.0 ? a.theta : a.theta - a.sine_amp * std::sin(a.sine_phase);
      a.target = a.sine_center + a.sine_amp * std::sin(a.sine_phase);
      if (a.motion != Motion::sine) {
        a.ref_theta = a.theta;
        a.ref_omega = a.omega;
      }
      a.move_done = false;
      a.motion = Motion::sine;
      a.homing = false;
      break;
    }
    case Mode::profile:
      if (a.motion != Motion::profile && a.motion != Motion::rate) a.ref_omega = a.omega;
      a.demand_accel = accel;
      a.prof_index = 0;
      a.prof_seg_start = time_s();
      a.motion = Motion::profile;
      a.homing = false;
      break;
    case Mode::home: {
      const bool circle = a.cfg.continuous && !lim.position_limits_active;
      const double target = circle ? std::round(a.theta / 360.0) * 360.0 : 0.0;
      start_move(target, std::min(a.cfg.home_rate_dps, lim.rate_max_dps), lim.accel_max_dps2);
      a.homing = true;
      break;
    }
  }
  a.mode_actual = *mode;
}

void TurntableSim::controlled_stop(Axis& a) {
  if (a.motion == Motion::emergency || a.motion == Motion::stop) return;
  if (a.motion == Motion::idle && !moving(a)) return;
  a.ref_omega = a.omega;
  a.motion = Motion::stop;
  a.homing = false;
}

void TurntableSim::trip(Axis& a, FaultCode code, bool emergency) {
  if (a.fault == FaultCode::none) {
    a.fault = code;
    a.enabled = false;
    a.at_rate = a.in_position = false;
    a.window_since = -1.0;
    a.homing = false;
  }
  if (emergency && a.motion != Motion::emergency && (a.motion != Motion::idle || moving(a))) {
    a.ref_omega = a.omega;
    a.motion = Motion::emergency;
  } else if (!emergency) {
    controlled_stop(a);
  }
  if (a.motion == Motion::idle) a.mode_actual = Mode::off;
}

void TurntableSim::reset_fault(int axis, WallTime now) {
  Axis& a = ax(axis);
  bool gone = true;
  switch (a.fault) {
    case FaultCode::none:
      return;
    case FaultCode::estop:
      gone = !estop_active();
      break;
    case FaultCode::drive:
      gone = !a.drive_cause;
      break;
    case FaultCode::overspeed:
      gone = !a.overspeed_cause && std::fabs(a.omega) <= a.cfg.factory_rate_max_dps;
      break;
    case FaultCode::interlock_open:
      gone = !guard_open_;
      break;
    case FaultCode::watchdog:
      watchdog_tripped_ = false;
      last_heartbeat_ = now;
      break;
    default:
      break;
  }
  if (gone) a.fault = FaultCode::none;
}

void TurntableSim::set_drive_fault(int axis, bool on) {
  ax(axis).drive_cause = on;
}
void TurntableSim::set_overspeed_fault(int axis, bool on) {
  ax(axis).overspeed_cause = on;
}

// ---- the controller update -------------------------------------------------------------------

bool TurntableSim::moving(const Axis& a) const noexcept {
  if (a.motion == Motion::move || a.motion == Motion::sine) {
    // The position loop's creep inside the IN_POSITION window is not motion.
    const double creep = a.cfg.position_gain_per_s * a.cfg.in_pos_tol_deg;
    return !a.move_done || std::fabs(a.omega) > std::max(kMovingDps, creep);
  }
  return std::fabs(a.omega) > kMovingDps || std::fabs(a.ref_omega) > kMovingDps;
}

void TurntableSim::supervise(int axis) {
  Axis& a = ax(axis);
  if (estop_active()) trip(a, FaultCode::estop, true);
  if (a.drive_cause) trip(a, FaultCode::drive, true);
  if (a.overspeed_cause || std::fabs(a.omega) > cfg_.overspeed_margin * a.cfg.factory_rate_max_dps)
    trip(a, FaultCode::overspeed, true);
  if (guard_open_ && (a.enabled || moving(a))) trip(a, FaultCode::interlock_open, true);
  if (watchdog_tripped_) trip(a, FaultCode::watchdog, false);
  const tt::DemandLimits& lim = limits(axis);
  if (lim.position_limits_active) {
    const double angle = kinematics(axis, 0.0).angle_deg;
    a.limit_high = angle > lim.position_high_deg;
    a.limit_low = angle < lim.position_low_deg;
    if ((a.limit_high && a.omega > kMovingDps) || (a.limit_low && a.omega < -kMovingDps))
      trip(a, FaultCode::soft_limit, true);
  } else {
    a.limit_high = a.limit_low = false;
  }
}

double TurntableSim::trajectory(int axis) {
  Axis& a = ax(axis);
  const tt::DemandLimits& lim = limits(axis);
  const double t = time_s();
  const double kp = a.cfg.position_gain_per_s;
  // Position modes feed the reference acceleration forward through the rate loop's lag, as a
  // servo tuned for tracking does; the rate modes show the lag.
  const double lag = std::max(a.cfg.lag_s, dt_);
  a.rate_limited = false;
  const auto capped = [&](double r) {
    if (std::fabs(r) > lim.rate_max_dps) {  // LIMIT_RATE lowered below a running demand
      a.rate_limited = true;
      return sign(r) * lim.rate_max_dps;
    }
    return r;
  };
  switch (a.motion) {
    case Motion::idle:
      a.ref_omega = 0.0;
      a.ref_theta = a.theta;
      return 0.0;
    case Motion::rate:
      a.ref_omega = approach(a.ref_omega, capped(a.demand_rate), a.demand_accel * dt_);
      return a.ref_omega;
    case Motion::move: {
      if (!a.move_done) {
        const double slew = std::fabs(capped(a.demand_rate));
        const double acc = a.demand_accel;
        const double e = a.target - a.ref_theta;
        const double v_des = sign(e) * std::min(slew, std::sqrt(2.0 * acc * std::fabs(e)));
        const double before = a.ref_omega;
        a.ref_omega = approach(a.ref_omega, v_des, acc * dt_);
        a.ref_alpha = (a.ref_omega - before) / dt_;
        a.ref_theta += 0.5 * (before + a.ref_omega) * dt_;
        const double e_after = a.target - a.ref_theta;
        const bool crossed = e_after * e < 0.0;
        if ((crossed || std::fabs(e_after) <= acc * dt_ * dt_) &&
            std::fabs(a.ref_omega) <= 2.0 * acc * dt_) {
          a.ref_theta = a.target;
          a.ref_omega = 0.0;
          a.ref_alpha = 0.0;
          a.move_done = true;
        }
      } else {
        a.ref_alpha = 0.0;
      }
      return a.ref_omega + lag * a.ref_alpha + kp * (a.ref_theta - a.theta);
    }
    case Motion::sine: {
      const double ts = t - a.sine_t0;
      if (a.sine_end > 0.0 && ts >= a.sine_end) {
        a.ref_theta = a.target;
        a.ref_omega = 0.0;
        a.ref_alpha = 0.0;
        a.move_done = true;
      } else {
        const double env = a.sine_ramp > 0.0 ? std::min(1.0, ts / a.sine_ramp) : 1.0;
        const double denv = (a.sine_ramp > 0.0 && ts < a.sine_ramp) ? 1.0 / a.sine_ramp : 0.0;
        const double s = std::sin(a.sine_w * ts + a.sine_phase);
        const double c = std::cos(a.sine_w * ts + a.sine_phase);
        a.ref_theta = a.sine_center + env * a.sine_amp * s;
        a.ref_omega = env * a.sine_amp * a.sine_w * c + denv * a.sine_amp * s;
        a.ref_alpha =
            -env * a.sine_amp * a.sine_w * a.sine_w * s + 2.0 * denv * a.sine_amp * a.sine_w * c;
      }
      return a.ref_omega + lag * a.ref_alpha + kp * (a.ref_theta - a.theta);
    }
    case Motion::profile: {
      while (a.prof_index < cfg_.profile.size() &&
             t - a.prof_seg_start >= cfg_.profile[a.prof_index].duration_s) {
        a.prof_seg_start += cfg_.profile[a.prof_index].duration_s;
        ++a.prof_index;
      }
      if (a.prof_index >= cfg_.profile.size()) {
        controlled_stop(a);
        return a.ref_omega;
      }
      a.ref_omega =
          approach(a.ref_omega, capped(cfg_.profile[a.prof_index].rate_dps), a.demand_accel * dt_);
      return a.ref_omega;
    }
    case Motion::stop:
      a.ref_omega = approach(a.ref_omega, 0.0, lim.accel_max_dps2 * dt_);
      return a.ref_omega;
    case Motion::emergency:
      a.ref_omega = approach(a.ref_omega, 0.0, a.cfg.factory_accel_max_dps2 * dt_);
      return a.ref_omega;
  }
  return 0.0;
}

void TurntableSim::update_status(int axis) {
  Axis& a = ax(axis);
  const tt::AxisHolding& h = holding_block(axis);
  const double t = time_s();
  bool window = false;
  bool* flag = nullptr;
  if (a.motion == Motion::rate) {
    const tt::DemandLimits& lim = limits(axis);
    const double demand = std::fabs(a.demand_rate) > lim.rate_max_dps
                              ? sign(a.demand_rate) * lim.rate_max_dps
                              : a.demand_rate;
    window = std::fabs(kinematics(axis, 0.0).rate_dps - demand) < h.at_rate_tol_dps;
    flag = &a.at_rate;
    a.in_position = false;
  } else if ((a.motion == Motion::move || a.motion == Motion::sine) && a.move_done) {
    window =
        std::fabs(kinematics(axis, 0.0).angle_deg - a.target) < tt::udeg_to_deg(h.in_pos_tol_udeg);
    flag = &a.in_position;
    a.at_rate = false;
  } else {
    a.at_rate = a.in_position = false;
    a.window_since = -1.0;
  }
  if (flag) {
    if (!window) {
      a.window_since = -1.0;
      *flag = false;
    } else {
      if (a.window_since < 0.0) a.window_since = t;
      *flag = (t - a.window_since) * 1000.0 >= static_cast<double>(h.settle_ms) - 1e-9;
    }
  }
  if (a.homing && a.in_position) {
    a.homing = false;
    a.homed = true;
    if (a.cfg.continuous) {
      // The home position is 0 on the circle: the turn count restarts there.
      const double k = std::round(a.theta / 360.0) * 360.0;
      a.theta -= k;
      a.ref_theta -= k;
      a.target -= k;
    }
  }
  if ((a.motion == Motion::stop || a.motion == Motion::emergency) &&
      std::fabs(a.omega) <= kMovingDps && a.ref_omega == 0.0) {
    a.motion = Motion::idle;
    a.mode_actual = Mode::off;
    a.omega = 0.0;
  }
}

void TurntableSim::step(WallTime wall_now) {
  for (Axis& a : axes_) {
    a.theta += a.omega * dt_ + 0.5 * a.accel * dt_ * dt_;
    a.omega += a.accel * dt_;
  }
  ++steps_;
  const bool remote =
      (global_hold_[tt::hold::SYS_CONTROL] & tt::sys_control::REQUEST_REMOTE) && !local_;
  if (remote_ && !remote)
    for (Axis& a : axes_) controlled_stop(a);
  remote_ = remote;
  const std::uint16_t wd_ms = global_hold_[tt::hold::WATCHDOG_MS];
  if (wd_ms > 0 && !watchdog_tripped_ &&
      wall_now - last_heartbeat_ > std::chrono::milliseconds(wd_ms))
    watchdog_tripped_ = true;
  for (int n = 1; n <= 3; ++n) {
    supervise(n);
    Axis& a = ax(n);
    const double cmd = trajectory(n);
    const double tau = std::max(a.cfg.lag_s, dt_);
    const double raw = (cmd - a.omega) / tau;
    const tt::DemandLimits& lim = limits(n);
    const double a_max = a.motion == Motion::emergency
                             ? a.cfg.factory_accel_max_dps2
                             : std::min(lim.accel_max_dps2, a.cfg.factory_accel_max_dps2);
    a.accel_limited = std::fabs(raw) > a_max * (1.0 + 1e-9);
    a.accel = std::clamp(raw, -a_max, a_max);
    update_status(n);
    if (a.motion == Motion::idle && a.omega == 0.0) a.accel = 0.0;
  }
}

}  // namespace fogrig::mocks
