#include "modbus_wire.hpp"

#include <modbus/modbus.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <limits>
#include <string>
#include <thread>

#include "fogrig/devices/description.hpp"
#include "fogrig/drivers/errc.hpp"
#include "modbus_error.hpp"

namespace fogrig::drivers {
namespace {

namespace desc = protocols::desc;
using devices::CommandKind;
using devices::FlagRole;
using devices::Role;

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

// The rig's status words (TableTelemetry) keep the bit positions of register map v1
// (docs/protocols.md §2), whatever table the description maps: stored runs keep their meaning.
struct FlagBit {
  FlagRole role;
  std::uint16_t bit;
};
constexpr FlagBit kAxisBits[] = {
    {FlagRole::enabled, tt::axis_status::ENABLED},
    {FlagRole::moving, tt::axis_status::MOVING},
    {FlagRole::at_rate, tt::axis_status::AT_RATE},
    {FlagRole::in_position, tt::axis_status::IN_POSITION},
    {FlagRole::homed, tt::axis_status::HOMED},
    {FlagRole::fault, tt::axis_status::FAULT},
    {FlagRole::warning, tt::axis_status::WARNING},
    {FlagRole::limit_high, tt::axis_status::LIMIT_HIGH},
    {FlagRole::limit_low, tt::axis_status::LIMIT_LOW},
    {FlagRole::rate_limited, tt::axis_status::RATE_LIMITED},
    {FlagRole::accel_limited, tt::axis_status::ACCEL_LIMITED},
    {FlagRole::estop, tt::axis_status::ESTOP},
    {FlagRole::remote, tt::axis_status::REMOTE},
    {FlagRole::rejected, tt::axis_status::CMD_REJECTED},
    {FlagRole::profile_active, tt::axis_status::PROFILE_ACTIVE},
    {FlagRole::watchdog, tt::axis_status::WATCHDOG},
};
constexpr FlagBit kSystemBits[] = {
    {FlagRole::remote, tt::sys_status::REMOTE},
    {FlagRole::hw_estop, tt::sys_status::HW_ESTOP_OPEN},
    {FlagRole::guard_open, tt::sys_status::GUARD_OPEN},
    {FlagRole::power_ok, tt::sys_status::AMP_POWER_OK},
    {FlagRole::watchdog_tripped, tt::sys_status::WATCHDOG_TRIPPED},
    {FlagRole::any_fault, tt::sys_status::ANY_AXIS_FAULT},
    {FlagRole::simulation, tt::sys_status::SIMULATION},
};

std::int32_t to_udeg(double deg) {
  const double u = std::round(deg * 1e6);
  if (!std::isfinite(u)) return 0;
  return static_cast<std::int32_t>(std::clamp(u, -2147483648.0, 2147483647.0));
}

// A fault or refusal as the rig's code: the role fogrig knows it by (the codes of map v1 are
// its roles), or the vendor's code when the description gives it no role.
std::uint16_t code_of(const std::optional<devices::CodeReading>& c) {
  if (!c) return 0;
  if (c->role >= 0) return static_cast<std::uint16_t>(c->role);
  return static_cast<std::uint16_t>(std::clamp<std::int64_t>(c->vendor_code, 0, 0xFFFF));
}

std::error_code not_supported() { return std::make_error_code(std::errc::operation_not_supported); }

}  // namespace

std::shared_ptr<const devices::TableMap> effective_map(const TurntableOptions& o) {
  if (o.map) return o.map;
  auto map = devices::shipped_table(devices::kDefaultTable);
  if (o.word_order == tt::WordOrder::abcd) return map;
  // `--word-order cdab` / the profile's word_order: fogrig-v1 with its 32-bit values low word first.
  auto copy = std::make_shared<devices::TableMap>(*map);
  copy->modbus.word_order = devices::WordOrder::cdab;
  for (auto& r : copy->registers)
    if (r.words() > 1) r.word_order = devices::WordOrder::cdab;
  return copy;
}

Wire::Wire(TurntableEndpoint endpoint, TurntableOptions options)
    : ep_(std::move(endpoint)),
      opt_(std::move(options)),
      map_(effective_map(opt_)),
      codec_(map_),
      schedule_(codec_),
      reading_(map_) {
  const auto add = [&](int c) {
    if (c < 0 || map_->controls[static_cast<std::size_t>(c)].edge) return;
    if (std::find(motion_levels_.begin(), motion_levels_.end(), c) == motion_levels_.end())
      motion_levels_.push_back(c);
  };
  for (const auto kind : {CommandKind::rate, CommandKind::position, CommandKind::relative_position,
                          CommandKind::sine, CommandKind::home, CommandKind::profile})
    if (const auto* c = map_->command(kind)) add(c->go);
  if (const auto* c = map_->command(CommandKind::stop))
    for (const int r : c->release) add(r);
}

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

int Wire::confirm_reads() const noexcept {
  return std::max(opt_.confirm_reads, map_->confirm.reads);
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

std::error_code Wire::read(const desc::Read& r, std::vector<std::uint16_t>& out, int attempts) {
  out.assign(r.count, 0);
  switch (r.area) {
    case Area::holding:
      return call([&] { return modbus_read_registers(ctx_, r.address, r.count, out.data()); },
                  attempts);
    case Area::input:
      return call(
          [&] { return modbus_read_input_registers(ctx_, r.address, r.count, out.data()); },
          attempts);
    case Area::coil:
    case Area::discrete: {
      std::vector<std::uint8_t> bits(r.count, 0);
      const auto ec = call(
          [&] {
            return r.area == Area::coil
                       ? modbus_read_bits(ctx_, r.address, r.count, bits.data())
                       : modbus_read_input_bits(ctx_, r.address, r.count, bits.data());
          },
          attempts);
      for (std::size_t i = 0; i < bits.size(); ++i) out[i] = bits[i] != 0 ? 1 : 0;
      return ec;
    }
  }
  return not_supported();
}

std::error_code Wire::write(const desc::Write& w, int attempts) {
  if (w.values.empty()) return {};
  const int n = static_cast<int>(w.values.size());
  if (w.area == Area::coil) {
    if (w.single)
      return call([&] { return modbus_write_bit(ctx_, w.address, w.values[0] != 0 ? 1 : 0); },
                  attempts);
    std::vector<std::uint8_t> bits(w.values.size());
    for (std::size_t i = 0; i < bits.size(); ++i) bits[i] = w.values[i] != 0 ? 1 : 0;
    return call([&] { return modbus_write_bits(ctx_, w.address, n, bits.data()); }, attempts);
  }
  // docs/devices.md: a multi-register value is always written in one FC16 (atomic); a single
  // register as FC06 when the map's single_write allows it.
  if (w.single)
    return call([&] { return modbus_write_register(ctx_, w.address, w.values[0]); }, attempts);
  return call([&] { return modbus_write_registers(ctx_, w.address, n, w.values.data()); },
              attempts);
}

std::error_code Wire::write_heartbeat(int attempts) {
  if (map_->command(CommandKind::heartbeat) == nullptr) return {};
  desc::Arguments args;
  args.set(Role::heartbeat, ++heartbeat_);
  const auto enc = codec_.command(CommandKind::heartbeat, 0, args);
  in_keepalive_ = true;  // this request is the heartbeat: no keep-alive before it
  std::error_code ec;
  for (const auto& w : enc.plan.writes)
    if ((ec = write(w, attempts))) break;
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

std::error_code Wire::read_blocks(const std::vector<desc::BlockRead>& blocks) {
  std::vector<std::uint16_t> words;
  for (const auto& b : blocks) {
    if (auto ec = read(b.read, words, read_attempts())) return ec;
    codec_.decode(b, words, reading_);
  }
  return {};
}

AxisState Wire::axis_state(int axis) {
  const auto i = static_cast<std::size_t>(axis - 1);
  AxisState out;
  out.axis = axis;
  out.read_at = Clock::now();
  auto& t = out.raw;
  std::uint16_t status = 0;
  for (const auto& fb : kAxisBits)
    if (reading_.has(fb.role, axis)) status |= fb.bit;
  const auto fault = reading_.fault(axis);
  const auto refusal = reading_.refusal(axis);
  // A table without a FAULT / CMD_REJECTED flag says so by its code alone.
  if (map_->role_flag(FlagRole::fault, true) < 0 && fault && fault->active)
    status |= tt::axis_status::FAULT;
  if (map_->role_flag(FlagRole::rejected, true) < 0 && refusal && refusal->active)
    status |= tt::axis_status::CMD_REJECTED;
  t.status = status;
  if (map_->role_register(Role::mode_actual) >= 0)
    t.mode_actual = static_cast<std::uint16_t>(reading_.mode_actual(axis).value_or(devices::Mode::off));
  else
    t.mode_actual = static_cast<std::uint16_t>(last_mode_[i]);
  const double pos = reading_.value(Role::position, axis).value_or(0.0);
  if (map_->role_register(Role::revolutions) >= 0) {
    t.position_udeg = to_udeg(pos);
    const double total = codec_.total_angle_deg(reading_, axis).value_or(pos);
    t.revolutions = static_cast<std::int32_t>(std::llround((total - pos) / 360.0));
  } else {
    // An unwrapped angle: turns and the angle on the circle, as map v1 reports it.
    const double revs = std::floor(pos / 360.0);
    t.revolutions = static_cast<std::int32_t>(std::clamp(revs, -2147483648.0, 2147483647.0));
    t.position_udeg = to_udeg(pos - revs * 360.0);
  }
  const auto f = [&](Role r, double dflt = 0.0) {
    return static_cast<float>(reading_.value(r, axis).value_or(dflt));
  };
  t.rate_dps = f(Role::rate);
  t.accel_dps2 = f(Role::accel);
  t.following_error_deg = f(Role::following_error);
  t.motor_current_a = f(Role::motor_current);
  t.temperature_c = f(Role::temperature);
  t.fault_code = code_of(fault);
  t.reject_code = code_of(refusal);
  const auto& caps = map_->capabilities[i];
  const double inf = std::numeric_limits<double>::infinity();
  t.factory_rate_max_dps = f(Role::factory_rate_max, caps.rate_max_dps.value_or(inf));
  t.factory_accel_max_dps2 = f(Role::factory_accel_max, caps.accel_max_dps2.value_or(inf));
  const auto ts = reading_.value(Role::timestamp, axis);
  t.timestamp_us = ts ? static_cast<std::uint32_t>(static_cast<std::uint64_t>(
                            std::llround(*ts * 1e6)))
                      : 0;
  // The counter, unwrapped to 32 bits; without one every read counts as a new update.
  const int counter = map_->confirm.counter >= 0 ? map_->confirm.counter
                                                 : map_->role_register(Role::counter);
  const auto raw = counter >= 0 ? reading_.raw(counter, axis) : std::nullopt;
  if (raw) {
    const unsigned width = 16u * map_->registers[static_cast<std::size_t>(counter)].words();
    const std::uint64_t mask = width >= 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << width) - 1;
    if (!counter_raw_[i])
      counter_[i] = static_cast<std::uint32_t>(*raw);
    else
      counter_[i] += static_cast<std::uint32_t>((*raw - *counter_raw_[i]) & mask);
    counter_raw_[i] = *raw;
  } else {
    ++counter_[i];
  }
  t.sample_counter = counter_[i];
  return out;
}

tt::SystemStatus Wire::system_state() const {
  tt::SystemStatus s;
  std::uint16_t bits = 0;
  for (const auto& fb : kSystemBits)
    if (reading_.has(fb.role, 0)) bits |= fb.bit;
  s.sys_status = bits;
  const auto raw16 = [&](Role r, std::uint64_t dflt) {
    return static_cast<std::uint16_t>(reading_.raw(r, 0).value_or(dflt));
  };
  s.protocol_version = raw16(Role::protocol_version, 0);
  s.axis_count = raw16(Role::axis_count, static_cast<std::uint64_t>(map_->axes));
  s.heartbeat_echo = raw16(Role::heartbeat_echo, 0);
  s.uptime_s = static_cast<std::uint32_t>(std::llround(reading_.value(Role::uptime, 0).value_or(0.0)));
  s.sample_counter = static_cast<std::uint32_t>(reading_.raw(Role::system_counter, 0).value_or(0));
  return s;
}

void Wire::refresh_settings(int axis) {
  auto& h = settings_[static_cast<std::size_t>(axis - 1)];
  const auto v = [&](Role r) { return reading_.value(r, axis); };
  if (const auto x = v(Role::limit_rate)) h.limit_rate_dps = static_cast<float>(*x);
  if (const auto x = v(Role::limit_accel)) h.limit_accel_dps2 = static_cast<float>(*x);
  if (const auto x = v(Role::limit_position_high)) h.limit_pos_high_udeg = to_udeg(*x);
  if (const auto x = v(Role::limit_position_low)) h.limit_pos_low_udeg = to_udeg(*x);
  if (const auto x = v(Role::at_rate_tolerance)) h.at_rate_tol_dps = static_cast<float>(*x);
  if (const auto x = v(Role::in_position_tolerance)) h.in_pos_tol_udeg = to_udeg(*x);
  if (const auto x = v(Role::settle_time))
    h.settle_ms = static_cast<std::uint16_t>(std::clamp(std::llround(*x * 1000.0), 0LL, 65535LL));
  const auto* lim = map_->command(CommandKind::limits);
  if (lim != nullptr && lim->position_limits >= 0) {
    const auto& c = map_->controls[static_cast<std::size_t>(lim->position_limits)];
    if (const auto w = reading_.raw(c.at.reg, c.per_axis ? axis : 0))
      h.limit_flags = codec_.control_on(lim->position_limits, static_cast<std::uint16_t>(*w))
                          ? tt::limit_flags::POSITION_LIMITS_ACTIVE
                          : 0;
  } else if (!limits_set_[static_cast<std::size_t>(axis - 1)]) {
    // A travel the description gives (a cable-wrapped axis) and no register to hold it.
    if (const auto& p = map_->capabilities[static_cast<std::size_t>(axis - 1)].position_deg) {
      h.limit_pos_low_udeg = to_udeg(p->first);
      h.limit_pos_high_udeg = to_udeg(p->second);
      h.limit_flags = tt::limit_flags::POSITION_LIMITS_ACTIVE;
    }
  }
}

std::error_code Wire::read_axis(int axis, AxisState& out) {
  if (auto ec = read_blocks(codec_.axis_reads(axis, devices::Block::When::poll))) return ec;
  out = axis_state(axis);
  return {};
}

std::error_code Wire::read_system(tt::SystemStatus& out) {
  if (auto ec = read_blocks(codec_.axis_reads(0, devices::Block::When::poll))) return ec;
  out = system_state();
  return {};
}

std::error_code Wire::read_all(TableTelemetry& out) {
  if (auto ec = read_blocks(schedule_.due(Clock::now()))) return ec;
  out.system = system_state();
  for (int axis = 1; axis <= tt::kAxisCount; ++axis) {
    auto& a = out.axes[static_cast<std::size_t>(axis - 1)];
    if (map_->valid_axis(axis))
      a = axis_state(axis);
    else
      a.axis = axis;  // an axis the table lacks: never moving, never faulted
  }
  out.read_at = Clock::now();
  return {};
}

std::error_code Wire::read_settings(int axis) {
  if (auto ec = read_blocks(codec_.axis_reads(axis, devices::Block::When::connect))) return ec;
  refresh_settings(axis);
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
  reading_.clear();
  schedule_.reset();
  counter_raw_ = {};
  // The blocks read at connect (control words, settings), then every polled block.
  s.ec = read_blocks(codec_.connect_reads());
  if (s.ec) {
    close();
    return s;
  }
  // Keep the level bits as the table has them; pulse bits left high by someone else are dropped.
  levels_.clear();
  for (std::size_t c = 0; c < map_->controls.size(); ++c) {
    const auto& ctl = map_->controls[c];
    // A motion GO found high is not kept: the next write of its register drops it (the axis
    // stops) rather than arming the next demand.
    if (ctl.edge || std::find(motion_levels_.begin(), motion_levels_.end(), static_cast<int>(c)) !=
                        motion_levels_.end())
      continue;
    for (int row = ctl.per_axis ? 1 : 0; row <= (ctl.per_axis ? map_->axes : 0); ++row) {
      const auto w = reading_.raw(ctl.at.reg, row);
      if (w && codec_.control_on(static_cast<int>(c), static_cast<std::uint16_t>(*w)))
        set_level(static_cast<int>(c), row, true);
    }
  }
  for (int axis = 1; axis <= map_->axes; ++axis) refresh_settings(axis);
  s.telemetry.system = system_state();
  for (int axis = 1; axis <= tt::kAxisCount; ++axis) {
    auto& a = s.telemetry.axes[static_cast<std::size_t>(axis - 1)];
    if (map_->valid_axis(axis))
      a = axis_state(axis);
    else
      a.axis = axis;
  }
  s.telemetry.read_at = Clock::now();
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
  // The first read starts after the last write was acknowledged; a counter that moves past it
  // proves a controller update ran entirely after the write (a controller that applies GO on
  // its own tick, not on receipt). A static peer never moves it: bounded, then judged.
  if (auto ec = read_axis(axis, out)) return ec;
  const auto first = out.raw.sample_counter;
  if (first_counter != nullptr) *first_counter = first;
  for (int i = 1; i < confirm_reads() && out.raw.sample_counter == first; ++i)
    if (auto ec = read_axis(axis, out)) return ec;
  return {};
}

std::uint16_t Wire::level_word(int control, int axis) const {
  const auto& c = map_->controls[static_cast<std::size_t>(control)];
  const auto it = levels_.find({c.at.reg, c.per_axis ? axis : 0});
  return it == levels_.end() ? 0 : it->second;
}

bool Wire::level(int control, int axis) const {
  const auto& c = map_->controls[static_cast<std::size_t>(control)];
  const auto w = level_word(control, axis);
  return c.at.bit < 0 ? w != 0 : (w & codec_.control_mask(control)) != 0;
}

void Wire::set_level(int control, int axis, bool on) {
  const auto& c = map_->controls[static_cast<std::size_t>(control)];
  auto& w = levels_[{c.at.reg, c.per_axis ? axis : 0}];
  if (c.at.bit < 0)
    w = on ? 1 : 0;
  else
    w = static_cast<std::uint16_t>(on ? (w | codec_.control_mask(control))
                                      : (w & ~codec_.control_mask(control)));
}

std::error_code Wire::pulse(int control, int axis, int attempts, int read_axis_no,
                            CommandResult& r, std::uint32_t* first) {
  // docs/devices.md "Commands": GO, STOP, FAULT_RESET, STOP_ALL... act on their rising edge. Our
  // level words only know what we wrote; another client (an mbpoll session, a panel) may have
  // left the bit high, and writing it high again would be no edge at all. One attempt: on a
  // dying link the pulse itself must not wait behind retries of this read (the safety stop goes
  // through here); if it fails the pulse is sent as it is.
  const std::uint16_t base = level_word(control, axis);
  std::vector<std::uint16_t> current;
  if (!read(codec_.control_read(control, axis), current, 1) && !current.empty() &&
      codec_.control_on(control, current[0])) {
    if (auto ec = write(codec_.control_write(control, axis, base, false), read_attempts()))
      return ec;
    r.sent = true;
  }
  if (auto ec = write(codec_.control_write(control, axis, base, true), attempts)) return ec;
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
  const auto release_ec =
      write(codec_.control_write(control, axis, base, false), read_attempts());
  return read_ec ? read_ec : release_ec;
}

std::error_code Wire::raise(int control, int axis, bool on, int attempts, CommandResult& r) {
  const auto w = codec_.control_write(control, axis, level_word(control, axis), on);
  if (auto ec = write(w, attempts)) return ec;
  r.sent = true;
  set_level(control, axis, on);
  return {};
}

std::error_code Wire::send_writes(const desc::CommandPlan& plan, int attempts, CommandResult& r) {
  for (const auto& w : plan.writes) {
    if (auto ec = write(w, attempts)) return ec;
    r.sent = true;
  }
  return {};
}

CommandResult Wire::enable(int axis, bool on) {
  CommandResult r;
  const auto enc = codec_.command(CommandKind::enable, axis);
  if (!enc.ok() || enc.plan.go < 0) {
    r.ec = not_supported();
    return r;
  }
  const int ctl = enc.plan.go;
  AxisState before;
  if ((r.ec = read_axis(axis, before))) return r;
  // ENABLE must be raised again after a fault or e-stop: if the table dropped it while our level
  // bit is still set, write it low first so the table sees an edge.
  if (on && level(ctl, axis) && !before.enabled())
    if ((r.ec = raise(ctl, axis, false, read_attempts(), r))) return r;
  if ((r.ec = raise(ctl, axis, on, 1, r))) return r;
  AxisState after;
  if ((r.ec = read_back(axis, after))) return r;
  r.after = after;
  if (after.faulted())
    r.ec = make_fault_error(after.fault());
  else if (map_->role_flag(FlagRole::enabled, true) >= 0 && after.enabled() != on)
    r.ec = make_error_code(errc::not_confirmed);
  return r;
}

MotionTicket Wire::ticket_base(int axis, MotionTicket::Goal goal, tt::Mode mode) const {
  const auto& h = settings_[static_cast<std::size_t>(axis - 1)];
  MotionTicket t;
  t.axis = axis;
  t.goal = goal;
  t.mode = mode;
  // The description's window (confirms() takes 2 x the tolerance), and its tolerances where the
  // table has no register for them.
  const double k = map_->confirm.window / 2.0;
  const double rate_tol = map_->role_register(Role::at_rate_tolerance) >= 0
                              ? (std::isfinite(h.at_rate_tol_dps) ? std::fabs(h.at_rate_tol_dps) : 0.0)
                              : map_->confirm.rate_tolerance_dps;
  const double pos_tol = map_->role_register(Role::in_position_tolerance) >= 0
                             ? std::fabs(tt::udeg_to_deg(h.in_pos_tol_udeg))
                             : map_->confirm.position_tolerance_deg;
  t.at_rate_tol_dps = k * rate_tol;
  t.in_position_tol_deg = k * pos_tol;
  t.target_on_circle = (h.limit_flags & tt::limit_flags::POSITION_LIMITS_ACTIVE) == 0;
  return t;
}

CommandResult Wire::go(int axis, const tt::AxisHolding& demand, CommandKind kind,
                       const desc::Arguments& args) {
  CommandResult r;
  const auto i = static_cast<std::size_t>(axis - 1);
  r.ticket_touched[i] = true;
  const auto enc = codec_.command(kind, axis, args);
  if (!enc.ok()) {
    switch (enc.error) {
      case desc::EncodeError::no_such_command:
      case desc::EncodeError::bad_axis: r.ec = make_refusal(tt::RejectCode::bad_mode); break;
      case desc::EncodeError::not_finite: r.ec = make_refusal(tt::RejectCode::not_finite); break;
      default:
        r.ec = make_refusal(kind == CommandKind::rate || kind == CommandKind::sine
                                ? tt::RejectCode::rate_over_limit
                                : tt::RejectCode::position_out_of_limits);
        break;
    }
    return r;
  }
  AxisState before;
  if ((r.ec = read_axis(axis, before))) return r;
  const auto limits = tt::effective_limits(settings_[i], before.raw.factory_rate_max_dps,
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
  // A level GO (the axis follows its demands while it is high) that this command raises is
  // lowered again when the command is not accepted (refused, faulted, or not read back): left
  // high, the next demand written would be followed before its own GO.
  const bool level_go = enc.plan.go >= 0 && !enc.plan.go_edge;
  const bool was_high = level_go && level(enc.plan.go, axis);
  const auto restore = [&] {
    if (level_go && !was_high) {
      CommandResult ignored;
      (void)raise(enc.plan.go, axis, false, read_attempts(), ignored);
      set_level(enc.plan.go, axis, false);
    }
  };
  if ((r.ec = send_writes(enc.plan, 1, r))) return r;
  last_mode_[i] = mode;
  std::uint32_t first = 0;
  if (enc.plan.go >= 0 && enc.plan.go_edge) {
    if ((r.ec = pulse(enc.plan.go, axis, 1, axis, r, &first))) return r;
  } else {
    if (level_go && (r.ec = raise(enc.plan.go, axis, true, 1, r))) {
      restore();
      return r;
    }
    AxisState after;
    if ((r.ec = read_back(axis, after, &first))) {
      restore();
      return r;
    }
    r.after = after;
  }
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
  if (r.ec) {
    restore();
    return r;
  }
  last_target_[i] = target;
  ticket.counter = first;
  ticket.serial = ++serial_;
  r.tickets[i] = ticket;
  return r;
}

std::error_code Wire::stop_axis(int axis, CommandResult& r, std::uint32_t* first) {
  const auto enc = codec_.command(CommandKind::stop, axis);
  if (!enc.ok()) return not_supported();
  last_target_[static_cast<std::size_t>(axis - 1)].reset();
  last_mode_[static_cast<std::size_t>(axis - 1)] = tt::Mode::off;
  // Every step is tried whatever the one before did (a failed MODE write must not leave RUN
  // high); the first error is the verdict.
  std::error_code first_ec;
  const auto note = [&](std::error_code ec) {
    if (ec && !first_ec) first_ec = ec;
  };
  for (const auto& w : enc.plan.writes) {
    const auto ec = write(w, read_attempts());
    if (!ec) r.sent = true;
    note(ec);
  }
  bool read = false;
  if (enc.plan.go >= 0) {
    if (enc.plan.go_edge) {
      const auto ec = pulse(enc.plan.go, axis, read_attempts(), axis, r, first);
      read = !ec;
      note(ec);
    } else {
      note(raise(enc.plan.go, axis, true, read_attempts(), r));
    }
  }
  for (const int c : enc.plan.release) {
    note(raise(c, axis, false, read_attempts(), r));
    set_level(c, axis, false);  // never raised again by a later write of its register
  }
  if (first_ec) return first_ec;
  if (!read) {
    AxisState after;
    if (auto ec = read_back(axis, after, first)) return ec;
    r.after = after;
  }
  return {};
}

std::error_code Wire::release_motion(int attempts, CommandResult& r) {
  std::error_code first_ec;
  for (const int c : motion_levels_) {
    const bool per_axis = map_->controls[static_cast<std::size_t>(c)].per_axis;
    for (int axis = per_axis ? 1 : 0; axis <= (per_axis ? map_->axes : 0); ++axis) {
      const auto ec = raise(c, axis, false, attempts, r);
      if (ec && !first_ec) first_ec = ec;
      set_level(c, axis, false);
    }
  }
  return first_ec;
}

CommandResult Wire::stop(int axis) {
  CommandResult r;
  const auto i = static_cast<std::size_t>(axis - 1);
  r.ticket_touched[i] = true;
  std::uint32_t first = 0;
  if ((r.ec = stop_axis(axis, r, &first))) return r;
  auto ticket = ticket_base(axis, MotionTicket::Goal::at_rest, tt::Mode::off);
  ticket.counter = first;
  ticket.serial = ++serial_;
  r.tickets[i] = ticket;
  return r;
}

CommandResult Wire::request_remote() {
  CommandResult r;
  const auto enc = codec_.command(CommandKind::remote, 0);
  // A table without a remote request (a PLC that is always in remote) has nothing to grant.
  if (enc.ok() && enc.plan.go >= 0) {
    if ((r.ec = send_writes(enc.plan, read_attempts(), r))) return r;
    if ((r.ec = raise(enc.plan.go, 0, true, read_attempts(), r))) return r;
  }
  tt::SystemStatus sys;
  if ((r.ec = read_system(sys))) return r;
  r.system_after = sys;
  if (map_->role_flag(FlagRole::remote, false) >= 0 && !sys.has(tt::sys_status::REMOTE))
    r.ec = make_error_code(errc::not_confirmed);
  return r;
}

std::error_code Wire::stop_every_axis(CommandResult& r) {
  const auto enc = codec_.command(CommandKind::stop_all, 0);
  if (enc.ok() && enc.plan.go >= 0) {
    // STOP_ALL stops the axes, but a level RUN left high would arm the next demand: released
    // whatever STOP_ALL's outcome.
    auto ec = send_writes(enc.plan, read_attempts(), r);
    if (!ec)
      ec = enc.plan.go_edge ? pulse(enc.plan.go, 0, read_attempts(), 0, r)
                            : raise(enc.plan.go, 0, true, read_attempts(), r);
    const auto release_ec = release_motion(read_attempts(), r);
    return ec ? ec : release_ec;
  }
  // No stop-all in the map: each axis's own stop.
  std::error_code first_ec;
  for (int axis = 1; axis <= map_->axes; ++axis) {
    CommandResult a;
    const auto ec = stop_axis(axis, a, nullptr);
    r.sent = r.sent || a.sent;
    if (ec && !first_ec) first_ec = ec;
  }
  if (first_ec) return first_ec;
  tt::SystemStatus sys;
  if (auto ec = read_system(sys)) return ec;
  r.system_after = sys;
  return {};
}

CommandResult Wire::stop_all(bool tickets) {
  CommandResult r;
  for (auto& t : last_target_) t.reset();
  for (auto& m : last_mode_) m = tt::Mode::off;
  if (tickets)
    for (int axis = 1; axis <= map_->axes; ++axis)
      r.ticket_touched[static_cast<std::size_t>(axis - 1)] = true;
  r.ec = stop_every_axis(r);
  if (r.ec || !tickets) return r;
  // Every axis read after the stop was acknowledged: a later counter is newer than the stop.
  for (int axis = 1; axis <= map_->axes; ++axis) {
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
  const auto enc = codec_.command(CommandKind::estop, 0);
  if (enc.ok() && enc.plan.go >= 0) {
    r.ec = pulse(enc.plan.go, 0, read_attempts(), 0, r);
    const auto release_ec = release_motion(read_attempts(), r);
    if (!r.ec) r.ec = release_ec;
  } else
    r.ec = stop_every_axis(r);  // a table without a software e-stop: the controlled stop
  return r;
}

CommandResult Wire::fault_reset() {
  CommandResult r;
  const auto sys = codec_.command(CommandKind::system_fault_reset, 0);
  if (sys.ok() && sys.plan.go >= 0)
    if ((r.ec = pulse(sys.plan.go, 0, read_attempts(), 0, r))) return r;
  for (int axis = 1; axis <= map_->axes; ++axis) {
    const auto enc = codec_.command(CommandKind::fault_reset, axis);
    if (!enc.ok() || enc.plan.go < 0) continue;
    CommandResult a;
    if ((r.ec = pulse(enc.plan.go, axis, read_attempts(), axis, a))) return r;
  }
  return r;
}

CommandResult Wire::set_limits(int axis, const tt::AxisLimits& limits) {
  CommandResult r;
  AxisState before;
  if ((r.ec = read_axis(axis, before))) return r;
  if (!std::isfinite(limits.rate_dps) || !std::isfinite(limits.accel_dps2) ||
      !std::isfinite(limits.position_high_deg) || !std::isfinite(limits.position_low_deg))
    r.ec = make_refusal(tt::RejectCode::not_finite);
  else if (static_cast<float>(limits.rate_dps) < 0 ||
           limits.rate_dps > before.raw.factory_rate_max_dps)
    r.ec = make_refusal(tt::RejectCode::rate_over_limit);
  else if (static_cast<float>(limits.accel_dps2) < 0 ||
           limits.accel_dps2 > before.raw.factory_accel_max_dps2)
    r.ec = make_refusal(tt::RejectCode::accel_over_limit);
  else if (limits.position_low_deg > limits.position_high_deg)
    r.ec = make_refusal(tt::RejectCode::position_out_of_limits);
  if (r.ec) return r;
  desc::Arguments args;
  args.set(Role::limit_rate, limits.rate_dps)
      .set(Role::limit_accel, limits.accel_dps2)
      .set(Role::limit_position_high, limits.position_high_deg)
      .set(Role::limit_position_low, limits.position_low_deg);
  args.position_limits_active = limits.position_limits_active;
  const auto i = static_cast<std::size_t>(axis - 1);
  // What the driver checks demands against when the table has no register for it.
  auto& held = settings_[i];
  const auto keep = [&](Role role) { return map_->role_register(role) < 0; };
  if (keep(Role::limit_rate)) held.limit_rate_dps = static_cast<float>(limits.rate_dps);
  if (keep(Role::limit_accel)) held.limit_accel_dps2 = static_cast<float>(limits.accel_dps2);
  if (keep(Role::limit_position_high) && limits.position_limits_active) {
    held.limit_pos_high_udeg = to_udeg(limits.position_high_deg);
    held.limit_pos_low_udeg = to_udeg(limits.position_low_deg);
    held.limit_flags = tt::limit_flags::POSITION_LIMITS_ACTIVE;
  }
  limits_set_[i] = true;
  if (map_->command(CommandKind::limits) == nullptr) return r;
  const auto enc = codec_.command(CommandKind::limits, axis, args);
  if (!enc.ok()) {
    r.ec = make_refusal(tt::RejectCode::position_out_of_limits);
    return r;
  }
  if ((r.ec = send_writes(enc.plan, read_attempts(), r))) return r;
  // Read the settings back: the check of later demands uses the limits the table really holds.
  if ((r.ec = read_settings(axis))) return r;
  const auto same = [&](Role role, double wanted) {
    const auto v = reading_.value(role, axis);
    return !v || std::fabs(*v - wanted) <= 1e-6 * std::max(1.0, std::fabs(wanted));
  };
  if (!same(Role::limit_rate, static_cast<float>(limits.rate_dps)) ||
      !same(Role::limit_accel, static_cast<float>(limits.accel_dps2)))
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
  if (map_->command(CommandKind::tolerances) == nullptr) {
    // No register for them: the driver's own windows (the described confirmation's).
    auto& held = settings_[static_cast<std::size_t>(axis - 1)];
    held.at_rate_tol_dps = static_cast<float>(tol.at_rate_tol_dps);
    held.in_pos_tol_udeg = to_udeg(tol.in_position_tol_deg);
    held.settle_ms = tol.settle_ms;
    return r;
  }
  desc::Arguments args;
  args.set(Role::at_rate_tolerance, tol.at_rate_tol_dps)
      .set(Role::in_position_tolerance, tol.in_position_tol_deg)
      .set(Role::settle_time, tol.settle_ms / 1000.0);
  const auto enc = codec_.command(CommandKind::tolerances, axis, args);
  if (!enc.ok()) {
    r.ec = make_refusal(tt::RejectCode::not_finite);
    return r;
  }
  if ((r.ec = send_writes(enc.plan, read_attempts(), r))) return r;
  r.ec = read_settings(axis);
  return r;
}

CommandResult Wire::set_watchdog(std::uint16_t watchdog_ms) {
  CommandResult r;
  if (map_->command(CommandKind::watchdog) == nullptr) {
    if (watchdog_ms != 0) r.ec = not_supported();
    return r;
  }
  desc::Arguments args;
  args.set(Role::watchdog, watchdog_ms / 1000.0);
  const auto enc = codec_.command(CommandKind::watchdog, 0, args);
  if (!enc.ok()) {
    r.ec = std::make_error_code(std::errc::invalid_argument);
    return r;
  }
  if ((r.ec = send_writes(enc.plan, read_attempts(), r))) return r;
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
  const auto enc = codec_.command(CommandKind::estop, 0);
  if (!enc.ok() || enc.plan.go < 0) {
    CommandResult ignored;
    (void)release_motion(1, ignored);
    return s;
  }
  const auto estop_ec =
      write(codec_.control_write(enc.plan.go, 0, level_word(enc.plan.go, 0), true),
            read_attempts());
  s.estop_sent = !estop_ec;
  // The motion GO lowered too (one attempt each: the link is failing), so a table whose e-stop
  // is released later does not follow the last demand again.
  CommandResult ignored;
  (void)release_motion(1, ignored);
  return s;
}

}  // namespace fogrig::drivers
