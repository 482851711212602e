#include "fogrig/devices/table_map.hpp"

#include <algorithm>
#include <array>

namespace fogrig::devices {
namespace {

using enum Dimension;
constexpr std::array<RoleInfo, kRoleCount> kRoles{{
    {Role::mode, "mode", true, none, true},
    {Role::demand_position, "demand_position", true, angle, false},
    {Role::demand_rate, "demand_rate", true, rate, false},
    {Role::demand_accel, "demand_accel", true, accel, false},
    {Role::sine_amplitude, "sine_amplitude", true, angle, false},
    {Role::sine_frequency, "sine_frequency", true, frequency, false},
    {Role::sine_phase, "sine_phase", true, angle, false},
    {Role::sine_cycles, "sine_cycles", true, none, true},
    {Role::limit_rate, "limit_rate", true, rate, false},
    {Role::limit_accel, "limit_accel", true, accel, false},
    {Role::limit_position_high, "limit_position_high", true, angle, false},
    {Role::limit_position_low, "limit_position_low", true, angle, false},
    {Role::at_rate_tolerance, "at_rate_tolerance", true, rate, false},
    {Role::in_position_tolerance, "in_position_tolerance", true, angle, false},
    {Role::settle_time, "settle_time", true, time, false},
    {Role::mode_actual, "mode_actual", true, none, true},
    {Role::position, "position", true, angle, false},
    {Role::revolutions, "revolutions", true, angle, false},
    {Role::rate, "rate", true, rate, false},
    {Role::accel, "accel", true, accel, false},
    {Role::following_error, "following_error", true, angle, false},
    {Role::fault_code, "fault_code", true, none, true},
    {Role::refusal_code, "refusal_code", true, none, true},
    {Role::counter, "counter", true, none, true},
    {Role::timestamp, "timestamp", true, time, false},
    {Role::motor_current, "motor_current", true, current, false},
    {Role::temperature, "temperature", true, temperature, false},
    {Role::factory_rate_max, "factory_rate_max", true, rate, false},
    {Role::factory_accel_max, "factory_accel_max", true, accel, false},
    {Role::watchdog, "watchdog", false, time, false},
    {Role::heartbeat, "heartbeat", false, none, true},
    {Role::heartbeat_echo, "heartbeat_echo", false, none, true},
    {Role::axis_count, "axis_count", false, none, true},
    {Role::uptime, "uptime", false, time, false},
    {Role::system_counter, "system_counter", false, none, true},
    {Role::protocol_version, "protocol_version", false, none, true},
}};

constexpr std::array<FlagRoleInfo, kFlagRoleCount> kFlagRoles{{
    {FlagRole::enabled, "enabled", true, false},
    {FlagRole::moving, "moving", true, false},
    {FlagRole::at_rate, "at_rate", true, false},
    {FlagRole::in_position, "in_position", true, false},
    {FlagRole::homed, "homed", true, false},
    {FlagRole::fault, "fault", true, false},
    {FlagRole::warning, "warning", true, true},
    {FlagRole::limit_high, "limit_high", true, false},
    {FlagRole::limit_low, "limit_low", true, false},
    {FlagRole::rate_limited, "rate_limited", true, false},
    {FlagRole::accel_limited, "accel_limited", true, false},
    {FlagRole::estop, "estop", true, false},
    {FlagRole::rejected, "rejected", true, false},
    {FlagRole::profile_active, "profile_active", true, false},
    {FlagRole::watchdog, "watchdog", true, false},
    {FlagRole::remote, "remote", true, true},
    {FlagRole::hw_estop, "hw_estop", false, true},
    {FlagRole::guard_open, "guard_open", false, true},
    {FlagRole::power_ok, "power_ok", false, true},
    {FlagRole::watchdog_tripped, "watchdog_tripped", false, true},
    {FlagRole::any_fault, "any_fault", false, true},
    {FlagRole::simulation, "simulation", false, true},
}};

constexpr std::array<std::string_view, kModeCount> kModes{
    "off", "position", "relative_position", "rate", "sine", "profile", "home"};
constexpr std::array<std::string_view, 14> kFaults{
    "none",           "estop",    "drive",          "overspeed", "following_error",
    "hardware_limit", "soft_limit", "encoder",      "over_temperature", "watchdog",
    "interlock_open", "power",    "cable_wrap",     "other"};
constexpr std::array<std::string_view, 11> kRefusals{
    "ok",          "not_remote",        "not_enabled",
    "rate_over_limit", "accel_over_limit", "position_out_of_limits",
    "bad_mode",    "fault_active",      "mode_change_while_moving",
    "not_finite",  "other"};
constexpr std::array<std::string_view, 17> kCommands{
    "rate",   "position", "relative_position", "sine",      "home",     "profile",
    "stop",   "enable",   "fault_reset",       "limits",    "tolerances", "remote",
    "stop_all", "estop",  "fault_reset",       "watchdog",  "heartbeat"};

template <class E, std::size_t N>
std::optional<E> parse_in(const std::array<std::string_view, N>& names, std::string_view s) {
  for (std::size_t i = 0; i < N; ++i)
    if (names[i] == s) return static_cast<E>(i);
  return std::nullopt;
}

}  // namespace

std::string_view to_string(Area a) noexcept {
  switch (a) {
    case Area::holding: return "holding";
    case Area::input: return "input";
    case Area::coil: return "coil";
    case Area::discrete: return "discrete";
  }
  return "?";
}

std::optional<Area> parse_area(std::string_view s) noexcept {
  for (const auto a : {Area::holding, Area::input, Area::coil, Area::discrete})
    if (to_string(a) == s) return a;
  return std::nullopt;
}

std::span<const RoleInfo> roles() noexcept { return kRoles; }
const RoleInfo& info(Role r) noexcept { return kRoles[static_cast<std::size_t>(r)]; }
std::string_view to_string(Role r) noexcept { return info(r).name; }
std::optional<Role> parse_role(std::string_view s) noexcept {
  for (const auto& r : kRoles)
    if (r.name == s) return r.role;
  return std::nullopt;
}

std::span<const FlagRoleInfo> flag_roles() noexcept { return kFlagRoles; }
std::string_view to_string(FlagRole r) noexcept { return kFlagRoles[static_cast<std::size_t>(r)].name; }
std::optional<FlagRole> parse_flag_role(std::string_view s) noexcept {
  for (const auto& r : kFlagRoles)
    if (r.name == s) return r.role;
  return std::nullopt;
}

std::string_view to_string(Mode m) noexcept { return kModes[static_cast<std::size_t>(m)]; }
std::optional<Mode> parse_mode(std::string_view s) noexcept { return parse_in<Mode>(kModes, s); }
std::string_view to_string(FaultRole r) noexcept { return kFaults[static_cast<std::size_t>(r)]; }
std::optional<FaultRole> parse_fault_role(std::string_view s) noexcept {
  return parse_in<FaultRole>(kFaults, s);
}
std::string_view to_string(RefusalRole r) noexcept { return kRefusals[static_cast<std::size_t>(r)]; }
std::optional<RefusalRole> parse_refusal_role(std::string_view s) noexcept {
  return parse_in<RefusalRole>(kRefusals, s);
}

std::string_view to_string(CommandKind k) noexcept {
  if (k == CommandKind::system_fault_reset) return "fault_reset (table)";
  return kCommands[static_cast<std::size_t>(k)];
}

bool is_axis_command(CommandKind k) noexcept {
  return static_cast<std::size_t>(k) <= static_cast<std::size_t>(CommandKind::tolerances);
}

std::optional<CommandKind> parse_axis_command(std::string_view s) noexcept {
  for (std::size_t i = 0; i <= static_cast<std::size_t>(CommandKind::tolerances); ++i)
    if (kCommands[i] == s) return static_cast<CommandKind>(i);
  return std::nullopt;
}

std::optional<CommandKind> parse_global_command(std::string_view s) noexcept {
  for (std::size_t i = static_cast<std::size_t>(CommandKind::remote); i < kCommands.size(); ++i)
    if (kCommands[i] == s) return static_cast<CommandKind>(i);
  return std::nullopt;
}

std::optional<Mode> mode_of(CommandKind k) noexcept {
  switch (k) {
    case CommandKind::rate: return Mode::rate;
    case CommandKind::position: return Mode::position;
    case CommandKind::relative_position: return Mode::relative_position;
    case CommandKind::sine: return Mode::sine;
    case CommandKind::home: return Mode::home;
    case CommandKind::profile: return Mode::profile;
    case CommandKind::stop: return Mode::off;
    default: return std::nullopt;
  }
}

const Code* CodeTable::find(std::int64_t value) const noexcept {
  for (const auto& c : codes)
    if (c.value == value) return &c;
  return nullptr;
}

const Code* CodeTable::by_role(int role) const noexcept {
  for (const auto& c : codes)
    if (c.role == role) return &c;
  return nullptr;
}

bool AxisCapabilities::has(Mode m) const noexcept {
  return std::find(modes.begin(), modes.end(), m) != modes.end();
}

std::uint16_t TableMap::address(const Register& r, int axis) const noexcept {
  if (!r.per_axis) return r.address;
  const auto base = axis_base[static_cast<std::size_t>(r.area)][static_cast<std::size_t>(axis - 1)];
  return static_cast<std::uint16_t>(base + r.address);
}

std::uint16_t TableMap::address(const Block& b, int axis) const noexcept {
  if (!b.per_axis) return b.address;
  const auto base = axis_base[static_cast<std::size_t>(b.area)][static_cast<std::size_t>(axis - 1)];
  return static_cast<std::uint16_t>(base + b.address);
}

namespace {
template <class V>
int find_named(const V& v, std::string_view name) noexcept {
  for (std::size_t i = 0; i < v.size(); ++i)
    if (v[i].name == name) return static_cast<int>(i);
  return -1;
}
}  // namespace

int TableMap::find_register(std::string_view wanted) const noexcept { return find_named(registers, wanted); }
int TableMap::find_flag(std::string_view wanted, bool per_axis) const noexcept {
  for (std::size_t i = 0; i < flags.size(); ++i)
    if (flags[i].name == wanted && flags[i].per_axis == per_axis) return static_cast<int>(i);
  return -1;
}
int TableMap::find_control(std::string_view wanted, bool per_axis) const noexcept {
  for (std::size_t i = 0; i < controls.size(); ++i)
    if (controls[i].name == wanted && controls[i].per_axis == per_axis) return static_cast<int>(i);
  return -1;
}
int TableMap::find_block(std::string_view wanted) const noexcept { return find_named(blocks, wanted); }

int TableMap::role_register(Role r) const noexcept {
  for (std::size_t i = 0; i < registers.size(); ++i)
    if (registers[i].role == r) return static_cast<int>(i);
  return -1;
}

int TableMap::role_flag(FlagRole r, bool per_axis) const noexcept {
  for (std::size_t i = 0; i < flags.size(); ++i)
    if (flags[i].role == r && flags[i].per_axis == per_axis) return static_cast<int>(i);
  return -1;
}

const Command* TableMap::command(CommandKind k) const noexcept {
  for (const auto& c : commands)
    if (c.kind == k) return &c;
  return nullptr;
}

const Code* TableMap::mode_code(Mode m) const noexcept {
  for (const auto& c : modes)
    if (c.role == static_cast<int>(m)) return &c;
  return nullptr;
}

const Code* TableMap::mode_by_value(std::int64_t v) const noexcept {
  for (const auto& c : modes)
    if (c.value == v) return &c;
  return nullptr;
}

}  // namespace fogrig::devices
