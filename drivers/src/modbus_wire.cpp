#include "modbus_wire.hpp"

#include <modbus/modbus.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <string>
#include <thread>

#include "fogrig/drivers/errc.hpp"
#include "modbus_error.hpp"

namespace fogrig::drivers {
namespace {

constexpr int kBusyRetries = 3;  // SERVER DEVICE BUSY replies absorbed per request

using Clock = std::chrono::steady_clock;

void set_timeout(modbus_t* ctx, std::chrono::milliseconds t,
                 int (*setter)(modbus_t*, uint32_t, uint32_t)) {
  const auto us = std::chrono::duration_cast<std::chrono::microseconds>(t).count();
  setter(ctx, static_cast<uint32_t>(us / 1'000'000), static_cast<uint32_t>(us % 1'000'000));
}

bool retryable(const std::error_code& ec) {
  return ec == errc::timeout || ec == errc::crc_mismatch;
}

tt::AxisHolding demand_of_limits(const tt::AxisLimits& l) {
  tt::AxisHolding h;
  h.limit_rate_dps = static_cast<float>(l.rate_dps);
  h.limit_accel_dps2 = static_cast<float>(l.accel_dps2);
  return h;
}

}  // namespace

Wire::Wire(TurntableEndpoint endpoint, TurntableOptions options)
    : ep_(std::move(endpoint)), opt_(options) {}

Wire::~Wire() {
  close();
}

void Wire::close() noexcept {
  if (ctx_ == nullptr) return;
  modbus_close(ctx_);
  modbus_free(ctx_);
  ctx_ = nullptr;
}

std::error_code Wire::ensure_open() const {
  return ctx_ ? std::error_code{} : make_error_code(errc::disconnected);
}

template <class F>
std::error_code Wire::call(F&& f, int attempts) {
  if (auto ec = ensure_open()) return ec;
  int busy = 0;
  for (int attempt = 1;; ++attempt) {
    keep_alive();
    errno = 0;
    const int rc = f();
    if (rc != -1) return {};
    const int err = errno;  // per-thread: capture before anything else runs
    const auto ec = modbus_error(err);
    // SERVER DEVICE BUSY: the request was not executed, so asking again is safe for any request
    // (what the Modbus spec asks of a client); bounded, with a short back-off, so a controller
    // that stays busy still fails the request.
    if (modbus_exception_code(err) == MODBUS_EXCEPTION_SLAVE_OR_SERVER_BUSY &&
        busy < kBusyRetries) {
      ++busy;
      --attempt;
      std::this_thread::sleep_for(std::chrono::milliseconds(2 * busy));
      continue;
    }
    // A late reply to a timed-out request would be read as the answer to the next one.
    if (retryable(ec)) modbus_flush(ctx_);
    if (attempt >= attempts || !retryable(ec)) return ec;
  }
}

std::error_code Wire::write_heartbeat(int attempts) {
  const auto w = tt::heartbeat_write(++heartbeat_);
  in_keepalive_ = true;  // this request is the heartbeat: no keep-alive before it
  const auto ec =
      call([&] { return modbus_write_register(ctx_, w.address, w.values[0]); }, attempts);
  in_keepalive_ = false;
  if (!ec) last_heartbeat_ = Clock::now();
  return ec;
}

void Wire::keep_alive() {
  if (in_keepalive_ || keepalive_.count() == 0 || ctx_ == nullptr) return;
  if (Clock::now() - last_heartbeat_ < keepalive_) return;
  // A failure here shows again in the request that follows, which reports it.
  (void)write_heartbeat(1);
}

std::error_code Wire::read_input(std::uint16_t addr, int count, std::uint16_t* out) {
  return call([&] { return modbus_read_input_registers(ctx_, addr, count, out); }, read_attempts());
}

std::error_code Wire::read_holding(std::uint16_t addr, int count, std::uint16_t* out) {
  return call([&] { return modbus_read_registers(ctx_, addr, count, out); }, read_attempts());
}

std::error_code Wire::write(const tt::RegisterWrite& w, int attempts) {
  // docs/protocols.md: a multi-register value is always written in one FC16 (atomic); FC06 otherwise.
  if (w.values.size() == 1)
    return call([&] { return modbus_write_register(ctx_, w.address, w.values[0]); }, attempts);
  return call(
      [&] {
        return modbus_write_registers(ctx_, w.address, static_cast<int>(w.values.size()),
                                      w.values.data());
      },
      attempts);
}

std::error_code Wire::read_axis(int axis, AxisState& out) {
  tt::AxisTelemetryRegs regs{};
  if (auto ec = read_input(tt::axis_base(axis), tt::input::kAxisCount, regs.data())) return ec;
  out.axis = axis;
  out.read_at = Clock::now();
  out.raw = tt::decode_axis_telemetry(regs, opt_.word_order);
  return {};
}

std::error_code Wire::read_system(tt::SystemStatus& out) {
  tt::SystemStatusRegs regs{};
  if (auto ec = read_input(tt::input::SYS_STATUS, tt::input::kGlobalCount, regs.data())) return ec;
  out = tt::decode_system_status(regs, opt_.word_order);
  return {};
}

std::error_code Wire::read_all(TableTelemetry& out) {
  if (auto ec = read_system(out.system)) return ec;
  for (int axis = 1; axis <= tt::kAxisCount; ++axis)
    if (auto ec = read_axis(axis, out.axes[static_cast<std::size_t>(axis - 1)])) return ec;
  out.read_at = Clock::now();
  return {};
}

std::error_code Wire::read_holding_block(int axis, tt::AxisHolding& out) {
  tt::AxisHoldingRegs regs{};
  if (auto ec = read_holding(tt::axis_base(axis), tt::hold::kAxisCount, regs.data())) return ec;
  out = tt::decode_axis_holding(regs, opt_.word_order);
  return {};
}

Snapshot Wire::connect_and_read() {
  close();
  Snapshot s;
  if (ep_.transport == TurntableEndpoint::Transport::tcp)
    ctx_ = modbus_new_tcp_pi(ep_.host.c_str(), std::to_string(ep_.port).c_str());
  else
    ctx_ = modbus_new_rtu(ep_.device.c_str(), static_cast<int>(ep_.baud), ep_.parity, 8,
                          ep_.stop_bits);
  if (ctx_ == nullptr) {
    s.ec = std::error_code(errno ? errno : EINVAL, std::generic_category());
    return s;
  }
  modbus_set_slave(ctx_, ep_.unit_id);
  set_timeout(ctx_, opt_.response_timeout, &modbus_set_response_timeout);
  set_timeout(ctx_, opt_.response_timeout, &modbus_set_byte_timeout);
  if (modbus_connect(ctx_) == -1) {
    s.ec = modbus_error(errno);
    close();
    return s;
  }
  std::array<std::uint16_t, tt::hold::kGlobalCount> global{};
  s.ec = read_holding(tt::hold::SYS_CONTROL, tt::hold::kGlobalCount, global.data());
  for (int axis = 1; !s.ec && axis <= tt::kAxisCount; ++axis)
    s.ec = read_holding_block(axis, s.holding[static_cast<std::size_t>(axis - 1)]);
  if (!s.ec) s.ec = read_all(s.telemetry);
  if (s.ec) {
    close();
    return s;
  }
  // Keep the level bits as the table has them; pulse bits left high by someone else are dropped.
  s.sys_control = global[tt::hold::SYS_CONTROL] & tt::sys_control::REQUEST_REMOTE;
  sys_control_ = s.sys_control;
  for (std::size_t i = 0; i < axis_control_.size(); ++i)
    axis_control_[i] = s.holding[i].control & tt::axis_control::ENABLE;
  holding_ = s.holding;
  return s;
}

PollResult Wire::poll(std::optional<std::uint16_t> heartbeat) {
  PollResult r;
  // The heartbeat counter is the wire's own (keep_alive() writes it too); the caller's value
  // only asks for one.
  if (heartbeat) r.ec = write_heartbeat(read_attempts());
  if (!r.ec) r.ec = read_all(r.telemetry);
  return r;
}

std::error_code Wire::read_back(int axis, AxisState& out, std::uint32_t* first_counter) {
  // The first read starts after the last write was acknowledged; a SAMPLE_COUNTER that moves
  // past it proves a controller update ran entirely after the write (a controller that applies
  // GO on its own tick, not on receipt). A static peer never moves it: bounded, then judged.
  if (auto ec = read_axis(axis, out)) return ec;
  const auto first = out.raw.sample_counter;
  if (first_counter != nullptr) *first_counter = first;
  for (int i = 1; i < opt_.confirm_reads && out.raw.sample_counter == first; ++i)
    if (auto ec = read_axis(axis, out)) return ec;
  return {};
}

std::error_code Wire::pulse(std::uint16_t address, std::uint16_t base, std::uint16_t bits,
                            int attempts, int read_axis_no, CommandResult& r,
                            std::uint32_t* first) {
  // docs/protocols.md §2: GO, STOP, FAULT_RESET, STOP_ALL... act on their rising edge. Our level
  // words only know what we wrote; another client (an mbpoll session, a panel) may have left the
  // bit high, and writing it high again would be no edge at all. One attempt: on a dying link
  // the pulse itself must not wait behind retries of this read (the safety stop goes through
  // here); if it fails the pulse is sent as it is.
  std::uint16_t current = 0;
  if (!call([&] { return modbus_read_registers(ctx_, address, 1, &current); }, 1) &&
      (current & bits) != 0) {
    if (auto ec = write({address, {base}}, read_attempts())) return ec;
    r.sent = true;
  }
  if (auto ec = write({address, {static_cast<std::uint16_t>(base | bits)}}, attempts)) return ec;
  r.sent = true;
  std::error_code read_ec;
  if (read_axis_no > 0) {
    AxisState after;
    read_ec = read_back(read_axis_no, after, first);
    if (!read_ec) r.after = after;
  } else {
    tt::SystemStatus sys;
    read_ec = read_system(sys);
    if (!read_ec) r.system_after = sys;
  }
  // Release the pulse even when the read failed: a GO left high would swallow the next edge.
  const auto release_ec = write({address, {base}}, read_attempts());
  return read_ec ? read_ec : release_ec;
}

CommandResult Wire::enable(int axis, bool on) {
  CommandResult r;
  AxisState before;
  if ((r.ec = read_axis(axis, before))) return r;
  auto& level = axis_control_[static_cast<std::size_t>(axis - 1)];
  const auto addr = tt::axis_control_write(axis, 0).address;
  // ENABLE must be raised again after a fault or e-stop: if the table dropped it while our level
  // bit is still set, write it low first so the table sees an edge.
  if (on && (level & tt::axis_control::ENABLE) && !before.enabled()) {
    level &= static_cast<std::uint16_t>(~tt::axis_control::ENABLE);
    if ((r.ec = write({addr, {level}}, read_attempts()))) return r;
    r.sent = true;
  }
  const auto wanted = static_cast<std::uint16_t>(on ? (level | tt::axis_control::ENABLE)
                                                    : (level & ~tt::axis_control::ENABLE));
  if ((r.ec = write({addr, {wanted}}, 1))) return r;
  r.sent = true;
  level = wanted;
  AxisState after;
  if ((r.ec = read_back(axis, after))) return r;
  r.after = after;
  if (after.faulted())
    r.ec = make_fault_error(after.fault());
  else if (after.enabled() != on)
    r.ec = make_error_code(errc::not_confirmed);
  return r;
}

MotionTicket Wire::ticket_base(int axis, MotionTicket::Goal goal, tt::Mode mode) const {
  const auto& h = holding_[static_cast<std::size_t>(axis - 1)];
  MotionTicket t;
  t.axis = axis;
  t.goal = goal;
  t.mode = mode;
  t.at_rate_tol_dps = std::isfinite(h.at_rate_tol_dps) ? std::fabs(h.at_rate_tol_dps) : 0.0;
  t.in_position_tol_deg = std::fabs(tt::udeg_to_deg(h.in_pos_tol_udeg));
  t.target_on_circle = (h.limit_flags & tt::limit_flags::POSITION_LIMITS_ACTIVE) == 0;
  return t;
}

CommandResult Wire::go(int axis, const tt::AxisHolding& demand,
                       const tt::RegisterWrite& demand_write) {
  CommandResult r;
  const auto i = static_cast<std::size_t>(axis - 1);
  r.ticket_touched[i] = true;
  AxisState before;
  if ((r.ec = read_axis(axis, before))) return r;
  const auto& user = holding_[static_cast<std::size_t>(axis - 1)];
  const auto limits = tt::effective_limits(user, before.raw.factory_rate_max_dps,
                                           before.raw.factory_accel_max_dps2);
  if (const auto verdict = tt::check_demand(demand, limits, before.raw.total_angle_deg());
      verdict != tt::RejectCode::ok) {
    r.ec = make_refusal(verdict);
    return r;
  }
  // Never retried: a demand or GO whose acknowledgement was lost may have been applied; the
  // caller reads the state back (safety stop) instead of sending it twice. From here on the
  // table may move, whatever the outcome.
  r.sent = true;
  r.may_move = true;
  const auto mode = static_cast<tt::Mode>(demand.mode);
  // What the command will be confirmed by (computed before anything is sent: the relative
  // step's base is the axis as it was).
  using Goal = MotionTicket::Goal;
  MotionTicket ticket = ticket_base(axis, Goal::in_position, mode);
  std::optional<double> target;
  switch (mode) {
    case tt::Mode::rate:
      ticket.goal = Goal::at_rate;
      ticket.rate_dps = demand.demand_rate_dps;
      break;
    case tt::Mode::position:
      target = tt::udeg_to_deg(demand.demand_position_udeg);
      ticket.target_deg = *target;
      break;
    case tt::Mode::relative_position: {
      // The controller adds the step to the target it holds (docs/mock.md), which is where the
      // axis is once it got there; our own last target when it still holds one.
      const bool holds =
          before.mode() == tt::Mode::position || before.mode() == tt::Mode::relative_position;
      const double base = holds && last_target_[i] ? *last_target_[i] : before.total_angle().value;
      target = base + tt::udeg_to_deg(demand.demand_position_udeg);
      ticket.target_deg = *target;
      ticket.target_on_circle = false;  // a step is an unwrapped move
      break;
    }
    case tt::Mode::home:
      ticket.target_deg = 0.0;
      break;
    case tt::Mode::off:
      ticket.goal = Goal::at_rest;
      break;
    default:
      ticket.goal = Goal::running;
      break;
  }
  if ((r.ec = write(demand_write, 1))) return r;
  const auto level = axis_control_[i];
  std::uint32_t first = 0;
  if ((r.ec = pulse(tt::axis_control_write(axis, 0).address, level, tt::axis_control::GO, 1, axis,
                    r, &first)))
    return r;
  // REJECT_CODE and CMD_REJECTED stay set in the controller until a command is accepted
  // (docs/mock.md): a read-back the controller did not update since our GO may still show the
  // previous command's verdict. A counter that moved proves the read-back is this command's; if
  // it did not move, only a rejection that was not there before is this command's.
  const bool updated = r.after->raw.sample_counter != first;
  const bool was_rejected = before.has(tt::axis_status::CMD_REJECTED);
  if (r.after->has(tt::axis_status::CMD_REJECTED)) {
    if (updated || !was_rejected || before.raw.reject_code != r.after->raw.reject_code)
      r.ec = make_reject_error(r.after->reject());
    else
      r.ec = make_error_code(errc::not_confirmed);
  } else if (r.after->faulted()) {
    r.ec = make_fault_error(r.after->fault());
  }
  if (r.ec) return r;
  last_target_[i] = target;
  ticket.counter = first;
  ticket.serial = ++serial_;
  r.tickets[i] = ticket;
  return r;
}

CommandResult Wire::stop(int axis) {
  CommandResult r;
  const auto i = static_cast<std::size_t>(axis - 1);
  r.ticket_touched[i] = true;
  last_target_[i].reset();
  const auto level = axis_control_[i];
  std::uint32_t first = 0;
  r.ec = pulse(tt::axis_control_write(axis, 0).address, level, tt::axis_control::STOP,
               read_attempts(), axis, r, &first);
  if (r.ec) return r;
  auto ticket = ticket_base(axis, MotionTicket::Goal::at_rest, tt::Mode::off);
  ticket.counter = first;
  ticket.serial = ++serial_;
  r.tickets[i] = ticket;
  return r;
}

CommandResult Wire::request_remote() {
  CommandResult r;
  sys_control_ |= tt::sys_control::REQUEST_REMOTE;
  if ((r.ec = write(tt::sys_control_write(sys_control_), read_attempts()))) return r;
  r.sent = true;
  tt::SystemStatus sys;
  if ((r.ec = read_system(sys))) return r;
  r.system_after = sys;
  if (!sys.has(tt::sys_status::REMOTE)) r.ec = make_error_code(errc::not_confirmed);
  return r;
}

CommandResult Wire::stop_all(bool tickets) {
  CommandResult r;
  for (auto& t : last_target_) t.reset();
  if (tickets) r.ticket_touched.fill(true);
  r.ec =
      pulse(tt::hold::SYS_CONTROL, sys_control_, tt::sys_control::STOP_ALL, read_attempts(), 0, r);
  if (r.ec || !tickets) return r;
  // Every axis read after the stop was acknowledged: a later counter is newer than the stop.
  for (int axis = 1; axis <= tt::kAxisCount; ++axis) {
    AxisState a;
    if ((r.ec = read_axis(axis, a))) return r;
    auto ticket = ticket_base(axis, MotionTicket::Goal::at_rest, tt::Mode::off);
    ticket.counter = a.raw.sample_counter;
    ticket.serial = ++serial_;
    r.tickets[static_cast<std::size_t>(axis - 1)] = ticket;
  }
  return r;
}

CommandResult Wire::estop() {
  CommandResult r;
  r.ec = pulse(tt::hold::SYS_CONTROL, sys_control_, tt::sys_control::ESTOP, read_attempts(), 0, r);
  return r;
}

CommandResult Wire::fault_reset() {
  CommandResult r;
  if ((r.ec = pulse(tt::hold::SYS_CONTROL, sys_control_, tt::sys_control::FAULT_RESET,
                    read_attempts(), 0, r)))
    return r;
  for (int axis = 1; axis <= tt::kAxisCount; ++axis) {
    CommandResult a;
    const auto level = axis_control_[static_cast<std::size_t>(axis - 1)];
    if ((r.ec = pulse(tt::axis_control_write(axis, 0).address, level, tt::axis_control::FAULT_RESET,
                      read_attempts(), axis, a)))
      return r;
  }
  return r;
}

CommandResult Wire::set_limits(int axis, const tt::AxisLimits& limits) {
  CommandResult r;
  AxisState before;
  if ((r.ec = read_axis(axis, before))) return r;
  const auto as_demand = demand_of_limits(limits);
  if (!std::isfinite(limits.rate_dps) || !std::isfinite(limits.accel_dps2) ||
      !std::isfinite(limits.position_high_deg) || !std::isfinite(limits.position_low_deg))
    r.ec = make_refusal(tt::RejectCode::not_finite);
  else if (as_demand.limit_rate_dps < 0 || limits.rate_dps > before.raw.factory_rate_max_dps)
    r.ec = make_refusal(tt::RejectCode::rate_over_limit);
  else if (as_demand.limit_accel_dps2 < 0 || limits.accel_dps2 > before.raw.factory_accel_max_dps2)
    r.ec = make_refusal(tt::RejectCode::accel_over_limit);
  else if (limits.position_low_deg > limits.position_high_deg)
    r.ec = make_refusal(tt::RejectCode::position_out_of_limits);
  if (r.ec) return r;
  const auto w = tt::limits_write(axis, limits, opt_.word_order);
  if (!w) {
    r.ec = make_refusal(tt::RejectCode::position_out_of_limits);
    return r;
  }
  if ((r.ec = write(*w, read_attempts()))) return r;
  r.sent = true;
  // Read the block back: the check of later demands uses the limits the table really holds.
  auto& held = holding_[static_cast<std::size_t>(axis - 1)];
  if ((r.ec = read_holding_block(axis, held))) return r;
  if (std::fabs(held.limit_rate_dps - static_cast<float>(limits.rate_dps)) > 0.0f ||
      std::fabs(held.limit_accel_dps2 - static_cast<float>(limits.accel_dps2)) > 0.0f)
    r.ec = make_error_code(errc::not_confirmed);
  return r;
}

CommandResult Wire::set_tolerances(int axis, const tt::AxisTolerances& tol) {
  CommandResult r;
  if (!std::isfinite(tol.at_rate_tol_dps) || tol.at_rate_tol_dps < 0 ||
      tol.in_position_tol_deg < 0) {
    r.ec = make_refusal(tt::RejectCode::not_finite);
    return r;
  }
  const auto w = tt::tolerances_write(axis, tol, opt_.word_order);
  if (!w) {
    r.ec = make_refusal(tt::RejectCode::not_finite);
    return r;
  }
  if ((r.ec = write(*w, read_attempts()))) return r;
  r.sent = true;
  r.ec = read_holding_block(axis, holding_[static_cast<std::size_t>(axis - 1)]);
  return r;
}

CommandResult Wire::set_watchdog(std::uint16_t watchdog_ms) {
  CommandResult r;
  if ((r.ec = write(tt::watchdog_write(watchdog_ms), read_attempts()))) return r;
  r.sent = true;
  keepalive_ = std::chrono::milliseconds(watchdog_ms / 4);
  last_heartbeat_ = Clock::now();
  return r;
}

SafetyResult Wire::safety_stop() {
  SafetyResult s;
  CommandResult stop = stop_all();
  if (!stop.ec) {
    TableTelemetry t;
    s.ec = read_all(t);
    if (!s.ec) {
      s.confirmed = true;
      s.telemetry = t;
      return s;
    }
  } else {
    s.ec = stop.ec;
  }
  // The stop could not be confirmed: latch a software e-stop (one attempt per retry budget).
  const auto estop_ec =
      write(tt::sys_control_write(sys_control_ | tt::sys_control::ESTOP), read_attempts());
  s.estop_sent = !estop_ec;
  return s;
}

}  // namespace fogrig::drivers
