#include "fogrig/mocks/described_front.hpp"

#include <cmath>

#include "fogrig/devices/description.hpp"
#include "fogrig/mocks/turntable_sim.hpp"

namespace fogrig::mocks {
namespace {

namespace desc = protocols::desc;
using devices::CommandKind;
using devices::FlagRole;
using devices::Role;

// The telemetry the simulation reports, copied by role into the described registers.
constexpr Role kAxisTelemetry[] = {
    Role::rate,        Role::accel,       Role::following_error,  Role::motor_current,
    Role::temperature, Role::factory_rate_max, Role::factory_accel_max, Role::timestamp,
};
constexpr Role kGlobalTelemetry[] = {Role::heartbeat_echo, Role::uptime};

bool is_motion(CommandKind k) {
  switch (k) {
    case CommandKind::rate:
    case CommandKind::position:
    case CommandKind::relative_position:
    case CommandKind::sine:
    case CommandKind::home:
    case CommandKind::profile: return true;
    default: return false;
  }
}

bool bit_of(const devices::Control& c, std::uint64_t word) {
  const bool bit = c.at.bit < 0 ? word != 0 : ((word >> c.at.bit) & 1u) != 0;
  return bit != c.at.invert;
}

}  // namespace

DescribedFront::DescribedFront(std::shared_ptr<const devices::TableMap> map)
    : map_(std::move(map)),
      image_(map_),
      v1_(devices::shipped_table(devices::kDefaultTable)),
      v1_codec_(v1_),
      v1_reading_(v1_),
      v1_levels_(devices::kMaxAxes + 1, 0) {}

int DescribedFront::command_of_control(int control) const {
  // A motion command first: rate, position and sine usually share one GO.
  int found = -1;
  for (const auto& cmd : map_->commands) {
    const bool mine = cmd.go == control;
    if (mine && is_motion(cmd.kind)) return static_cast<int>(cmd.kind);
    if (mine && found < 0) found = static_cast<int>(cmd.kind);
  }
  return found;
}

void DescribedFront::level_v1(const char* control, int axis, bool on, TurntableSim& sim,
                              WallTime now) {
  const int c = v1_->find_control(control, axis != 0);
  if (c < 0) return;
  auto& word = v1_levels_[static_cast<std::size_t>(axis)];
  const auto w = v1_codec_.control_write(c, axis, word, on);
  sim.write_holding(w.address, w.values, now);
  word = w.values[0];
}

void DescribedFront::pulse_v1(const char* control, int axis, TurntableSim& sim, WallTime now) {
  const int c = v1_->find_control(control, axis != 0);
  if (c < 0) return;
  const auto word = v1_levels_[static_cast<std::size_t>(axis)];
  const auto up = v1_codec_.control_write(c, axis, word, true);
  const auto down = v1_codec_.control_write(c, axis, word, false);
  sim.write_holding(up.address, up.values, now);
  sim.write_holding(down.address, down.values, now);
}

void DescribedFront::attach(TurntableSim& sim, WallTime now) {
  if (map_->command(CommandKind::remote) == nullptr) level_v1("REQUEST_REMOTE", 0, true, sim, now);
  refresh(sim);
}

bool DescribedFront::put(Role role, int axis, double canonical, TurntableSim& sim, WallTime now,
                         bool check_only) {
  const int reg = v1_->role_register(role);
  if (reg < 0) return true;
  const auto& r = v1_->registers[static_cast<std::size_t>(reg)];
  if (r.area != devices::Area::holding || r.access != devices::Access::read_write) return true;
  double value = canonical;
  if (role == Role::mode) {
    // The vendor's mode code -> fogrig's mode -> the simulation's code (99: a mode it refuses).
    const auto* code = map_->mode_by_value(std::llround(canonical));
    const auto* v1code =
        code && code->role >= 0 ? v1_->mode_code(static_cast<devices::Mode>(code->role)) : nullptr;
    value = v1code ? static_cast<double>(v1code->value) : 99.0;
  }
  const auto words = v1_codec_.encode_value(r, value);
  if (!words) return false;
  const auto address = v1_->address(r, r.per_axis ? axis : 1);
  if (check_only) return sim.accepts_write(address, *words);
  sim.write_holding(address, *words, now);
  return true;
}

std::optional<std::vector<std::uint16_t>> DescribedFront::execute(const desc::ServerRequest& r,
                                                                  TurntableSim& sim,
                                                                  WallTime now) {
  refresh(sim);
  go_rose_.assign(static_cast<std::size_t>(map_->axes + 1), 0);
  std::vector<desc::RegisterImage::Change> changes;
  auto data = image_.execute(r, &changes);
  if (!changes.empty() && !apply(changes, sim, now)) {
    for (const auto& c : changes) image_.set_raw(c.reg, c.axis, c.before);
    return std::nullopt;
  }
  if (r.function == 0x06 || r.function == 0x10) follow_demands(r, sim, now);
  if (!changes.empty() || r.function == 0x06 || r.function == 0x10) refresh(sim);
  return data;
}

void DescribedFront::follow_demands(const desc::ServerRequest& r, TurntableSim& sim, WallTime now) {
  // A level GO already high: the axis follows a demand written to it (the same values again
  // included: a new command), as such a table does.
  const std::uint32_t lo = r.address;
  const std::uint32_t hi = lo + r.count;
  for (int axis = 1; axis <= map_->axes; ++axis) {
    if (go_rose_[static_cast<std::size_t>(axis)]) continue;
    bool follow = false;
    for (const auto& cmd : map_->commands) {
      if (!is_motion(cmd.kind) || cmd.go < 0 ||
          map_->controls[static_cast<std::size_t>(cmd.go)].edge || !image_.control(cmd.go, axis))
        continue;
      const auto touches = [&](int reg) {
        const auto& rg = map_->registers[static_cast<std::size_t>(reg)];
        const std::uint32_t a = map_->address(rg, axis);
        return rg.area == devices::Area::holding && a < hi && a + rg.words() > lo;
      };
      for (const int w : cmd.writes) follow = follow || touches(w);
      for (const int w : cmd.optional) follow = follow || touches(w);
    }
    if (follow) pulse_v1("GO", axis, sim, now);
  }
}

bool DescribedFront::apply(const std::vector<desc::RegisterImage::Change>& changes,
                           TurntableSim& sim, WallTime now) {
  // 1. Values by role (demands, limits, tolerances, watchdog, heartbeat): all accepted, or none.
  for (const bool check : {true, false})
    for (const auto& c : changes) {
      const auto& reg = map_->registers[static_cast<std::size_t>(c.reg)];
      if (!reg.role) continue;
      if (!put(*reg.role, c.axis, image_.get(c.reg, c.axis), sim, now, check)) return false;
    }
  // 2. Controls, by the command they give.
  auto& go_rose = go_rose_;
  go_rose.assign(static_cast<std::size_t>(map_->axes + 1), 0);
  for (std::size_t ci = 0; ci < map_->controls.size(); ++ci) {
    const auto& ctl = map_->controls[ci];
    for (const auto& c : changes) {
      if (c.reg != ctl.at.reg) continue;
      const bool was = bit_of(ctl, c.before);
      const bool is = bit_of(ctl, c.after);
      if (was == is) continue;
      const int axis = c.axis;
      const int kind = command_of_control(static_cast<int>(ci));
      const auto* lim = map_->command(CommandKind::limits);
      if (lim && lim->position_limits == static_cast<int>(ci)) {
        const int v1c = v1_->find_control("POSITION_LIMITS", true);
        const auto w = v1_codec_.control_write(v1c, axis, 0, is);
        sim.write_holding(w.address, w.values, now);
        continue;
      }
      if (kind < 0) continue;
      const auto k = static_cast<CommandKind>(kind);
      if (is_motion(k)) {
        if (is) {
          pulse_v1("GO", axis, sim, now);
          go_rose[static_cast<std::size_t>(axis)] = 1;
        } else if (!ctl.edge) {
          pulse_v1("STOP", axis, sim, now);  // a level GO lowered: decelerate
        }
        continue;
      }
      switch (k) {
        case CommandKind::enable: level_v1("ENABLE", axis, is, sim, now); break;
        case CommandKind::remote: level_v1("REQUEST_REMOTE", 0, is, sim, now); break;
        case CommandKind::stop:
          if (is) pulse_v1("STOP", axis, sim, now);
          break;
        case CommandKind::fault_reset:
          if (is) pulse_v1("FAULT_RESET", axis, sim, now);
          break;
        case CommandKind::system_fault_reset:
          if (is) pulse_v1("FAULT_RESET", 0, sim, now);
          break;
        case CommandKind::stop_all:
          if (is) pulse_v1("STOP_ALL", 0, sim, now);
          break;
        case CommandKind::estop:
          if (is) pulse_v1("ESTOP", 0, sim, now);
          break;
        default: break;
      }
    }
  }
  return true;
}

void DescribedFront::refresh(const TurntableSim& sim) {
  v1_reading_.clear();
  for (const auto& b : v1_codec_.poll_reads()) {
    if (b.axis > map_->axes) continue;
    std::vector<std::uint16_t> words(b.read.count, 0);
    if (b.read.area == devices::Area::input)
      sim.read_input(b.read.address, words);
    else
      for (std::size_t i = 0; i < words.size(); ++i)
        words[i] = sim.holding(static_cast<std::uint16_t>(b.read.address + i));
    v1_codec_.decode(b, words, v1_reading_);
  }
  const auto copy = [&](Role role, int axis) {
    const int reg = map_->role_register(role);
    if (reg < 0 || map_->registers[static_cast<std::size_t>(reg)].value) return;
    if (const auto v = v1_reading_.value(role, axis)) (void)image_.set(reg, axis, *v);
  };
  for (int axis = 1; axis <= map_->axes; ++axis) {
    for (const Role r : kAxisTelemetry) copy(r, axis);
    // The mode by meaning.
    if (const int reg = map_->role_register(Role::mode_actual); reg >= 0) {
      const auto mode = v1_reading_.mode_actual(axis).value_or(devices::Mode::off);
      const auto* code = map_->mode_code(mode);
      (void)image_.set(reg, axis, code ? static_cast<double>(code->value) : 0.0);
    }
    // The angle: on the circle plus turns where the table has a turn counter, unwrapped if not.
    const double pos = v1_reading_.value(Role::position, axis).value_or(0.0);
    const double revs = v1_reading_.value(Role::revolutions, axis).value_or(0.0);
    if (map_->role_register(Role::revolutions) >= 0) {
      (void)image_.set(Role::position, axis, pos);
      (void)image_.set(Role::revolutions, axis, revs);
    } else {
      (void)image_.set(Role::position, axis, pos + revs);
    }
    // Codes by meaning; a fault word gets the fault's bit.
    const auto fault = v1_reading_.fault(axis);
    if (const int reg = map_->faults.reg; reg >= 0) {
      const devices::Code* code =
          fault && fault->active && fault->role >= 0 ? map_->faults.by_role(fault->role) : nullptr;
      if (fault && fault->active && !code) code = map_->faults.by_role(static_cast<int>(devices::FaultRole::other));
      if (map_->faults.bits)
        image_.set_raw(reg, axis, code ? (std::uint64_t{1} << code->value) : 0);
      else if (code)
        (void)image_.set(reg, axis, static_cast<double>(code->value));
      else if (fault && fault->active)
        (void)image_.set(reg, axis, 0xFF);  // a fault the description has no code for
      else if (const auto* none = map_->faults.by_role(static_cast<int>(devices::FaultRole::none)))
        (void)image_.set(reg, axis, static_cast<double>(none->value));
      else
        (void)image_.set(reg, axis, 0.0);
    }
    const auto refusal = v1_reading_.refusal(axis);
    if (const int reg = map_->refusals.reg; reg >= 0) {
      const int role = refusal && refusal->role >= 0 ? refusal->role
                                                     : static_cast<int>(devices::RefusalRole::ok);
      const devices::Code* code = map_->refusals.by_role(role);
      if (!code && refusal && refusal->active)
        code = map_->refusals.by_role(static_cast<int>(devices::RefusalRole::other));
      (void)image_.set(reg, axis, code ? static_cast<double>(code->value) : (refusal && refusal->active ? 0xFF : 0.0));
    }
    // The update counter at the table's width.
    const int counter = map_->confirm.counter >= 0 ? map_->confirm.counter
                                                   : map_->role_register(Role::counter);
    if (counter >= 0)
      if (const auto raw = v1_reading_.raw(Role::counter, axis)) {
        const unsigned width = 16u * map_->registers[static_cast<std::size_t>(counter)].words();
        const std::uint64_t mask =
            width >= 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << width) - 1;
        image_.set_raw(counter, axis, *raw & mask);
      }
  }
  for (const Role r : kGlobalTelemetry) copy(r, 0);
  if (const int reg = map_->role_register(Role::system_counter); reg >= 0)
    if (const auto raw = v1_reading_.raw(Role::system_counter, 0))
      image_.set_raw(reg, 0, *raw & 0xFFFFFFFFu);
  for (std::size_t f = 0; f < map_->flags.size(); ++f) {
    const auto& flag = map_->flags[f];
    if (!flag.role) continue;
    for (int axis = flag.per_axis ? 1 : 0; axis <= (flag.per_axis ? map_->axes : 0); ++axis)
      image_.set_flag(static_cast<int>(f), axis, v1_reading_.has(*flag.role, axis));
  }
}

}  // namespace fogrig::mocks
