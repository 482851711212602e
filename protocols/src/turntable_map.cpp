#include "fogrig/protocols/turntable_map.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <string>

namespace fogrig::protocols::turntable {
namespace {

using enum Table;
using enum RegType;
constexpr Access RO = Access::read_only;
constexpr Access RW = Access::read_write;

// docs/protocols.md §2, in map order. Keep in step with the offsets in the header (a test checks).
constexpr std::array<Register, 41> kMap{{
    // global holding
    {"SYS_CONTROL", holding, false, hold::SYS_CONTROL, 1, bits, "", RW},
    {"WATCHDOG_MS", holding, false, hold::WATCHDOG_MS, 1, u16, "ms", RW},
    {"HEARTBEAT", holding, false, hold::HEARTBEAT, 1, u16, "", RW},
    // global input
    {"SYS_STATUS", input, false, input::SYS_STATUS, 1, bits, "", RO},
    {"PROTOCOL_VERSION", input, false, input::PROTOCOL_VERSION, 1, u16, "", RO},
    {"AXIS_COUNT", input, false, input::AXIS_COUNT, 1, u16, "", RO},
    {"HEARTBEAT_ECHO", input, false, input::HEARTBEAT_ECHO, 1, u16, "", RO},
    {"UPTIME_S", input, false, input::UPTIME_S, 2, u32, "s", RO},
    {"SAMPLE_COUNTER", input, false, input::SAMPLE_COUNTER, 2, u32, "", RO},
    // per-axis holding
    {"AXIS_CONTROL", holding, true, hold::AXIS_CONTROL, 1, bits, "", RW},
    {"MODE", holding, true, hold::MODE, 1, enumeration, "", RW},
    {"DEMAND_POSITION", holding, true, hold::DEMAND_POSITION, 2, i32, "udeg", RW},
    {"DEMAND_RATE", holding, true, hold::DEMAND_RATE, 2, f32, "deg/s", RW},
    {"DEMAND_ACCEL", holding, true, hold::DEMAND_ACCEL, 2, f32, "deg/s^2", RW},
    {"SINE_AMPLITUDE", holding, true, hold::SINE_AMPLITUDE, 2, f32, "deg", RW},
    {"SINE_FREQUENCY", holding, true, hold::SINE_FREQUENCY, 2, f32, "Hz", RW},
    {"SINE_PHASE", holding, true, hold::SINE_PHASE, 2, f32, "deg", RW},
    {"SINE_CYCLES", holding, true, hold::SINE_CYCLES, 2, u32, "", RW},
    {"LIMIT_RATE", holding, true, hold::LIMIT_RATE, 2, f32, "deg/s", RW},
    {"LIMIT_ACCEL", holding, true, hold::LIMIT_ACCEL, 2, f32, "deg/s^2", RW},
    {"LIMIT_POS_HIGH", holding, true, hold::LIMIT_POS_HIGH, 2, i32, "udeg", RW},
    {"LIMIT_POS_LOW", holding, true, hold::LIMIT_POS_LOW, 2, i32, "udeg", RW},
    {"LIMIT_FLAGS", holding, true, hold::LIMIT_FLAGS, 1, bits, "", RW},
    {"AT_RATE_TOL", holding, true, hold::AT_RATE_TOL, 2, f32, "deg/s", RW},
    {"IN_POS_TOL", holding, true, hold::IN_POS_TOL, 2, i32, "udeg", RW},
    {"SETTLE_MS", holding, true, hold::SETTLE_MS, 1, u16, "ms", RW},
    // per-axis input
    {"STATUS", input, true, input::STATUS, 1, bits, "", RO},
    {"MODE_ACTUAL", input, true, input::MODE_ACTUAL, 1, enumeration, "", RO},
    {"POSITION", input, true, input::POSITION, 2, i32, "udeg", RO},
    {"REVOLUTIONS", input, true, input::REVOLUTIONS, 2, i32, "rev", RO},
    {"RATE", input, true, input::RATE, 2, f32, "deg/s", RO},
    {"ACCEL", input, true, input::ACCEL, 2, f32, "deg/s^2", RO},
    {"FOLLOWING_ERROR", input, true, input::FOLLOWING_ERROR, 2, f32, "deg", RO},
    {"FAULT_CODE", input, true, input::FAULT_CODE, 1, enumeration, "", RO},
    {"REJECT_CODE", input, true, input::REJECT_CODE, 1, enumeration, "", RO},
    {"AXIS_SAMPLE_COUNTER", input, true, input::AXIS_SAMPLE_COUNTER, 2, u32, "", RO},
    {"TIMESTAMP_US", input, true, input::TIMESTAMP_US, 2, u32, "us", RO},
    {"MOTOR_CURRENT", input, true, input::MOTOR_CURRENT, 2, f32, "A", RO},
    {"TEMPERATURE", input, true, input::TEMPERATURE, 2, f32, "degC", RO},
    {"FACTORY_RATE_MAX", input, true, input::FACTORY_RATE_MAX, 2, f32, "deg/s", RO},
    {"FACTORY_ACCEL_MAX", input, true, input::FACTORY_ACCEL_MAX, 2, f32, "deg/s^2", RO},
}};

constexpr std::array<std::string_view, kModeCount> kModeNames{
    "OFF", "POSITION", "RELATIVE_POSITION", "RATE", "SINE", "PROFILE", "HOME"};
constexpr std::array<std::string_view, 13> kFaultNames{
    "NONE", "ESTOP", "DRIVE", "OVERSPEED", "FOLLOWING_ERROR", "HARDWARE_LIMIT", "SOFT_LIMIT",
    "ENCODER", "OVER_TEMPERATURE", "WATCHDOG", "INTERLOCK_OPEN", "POWER", "CABLE_WRAP"};
constexpr std::array<std::string_view, 10> kRejectNames{
    "OK", "NOT_REMOTE", "NOT_ENABLED", "RATE_OVER_LIMIT", "ACCEL_OVER_LIMIT",
    "POSITION_OUT_OF_LIMITS", "BAD_MODE", "FAULT_ACTIVE", "MODE_CHANGE_WHILE_MOVING", "NOT_FINITE"};
constexpr std::array<std::string_view, 16> kStatusNames{
    "ENABLED", "MOVING", "AT_RATE", "IN_POSITION", "HOMED", "FAULT", "WARNING", "LIMIT_HIGH",
    "LIMIT_LOW", "RATE_LIMITED", "ACCEL_LIMITED", "ESTOP", "REMOTE", "CMD_REJECTED",
    "PROFILE_ACTIVE", "WATCHDOG"};
constexpr std::array<std::string_view, 7> kSysStatusNames{
    "REMOTE", "HW_ESTOP_OPEN", "GUARD_OPEN", "AMP_POWER_OK", "WATCHDOG_TRIPPED", "ANY_AXIS_FAULT",
    "SIMULATION"};

template <std::size_t N>
std::string bits_to_string(std::uint16_t v, const std::array<std::string_view, N>& names) {
  std::string s;
  for (std::size_t i = 0; i < N; ++i) {
    if (v & (1u << i)) {
      if (!s.empty()) s += '|';
      s += names[i];
    }
  }
  return s.empty() ? "-" : s;
}

std::string_view unknown_name(std::uint16_t v) {
  // Names are views; keep a small static table of "UNKNOWN(n)" strings for out-of-range codes.
  static const std::array<std::string, 64> unknown = [] {
    std::array<std::string, 64> a;
    for (std::size_t i = 0; i < a.size(); ++i) a[i] = "UNKNOWN(" + std::to_string(i) + ")";
    return a;
  }();
  return v < unknown.size() ? std::string_view(unknown[v]) : std::string_view("UNKNOWN");
}

}  // namespace

std::span<const Register> registers() noexcept { return kMap; }

const Register* find_register(std::string_view name) noexcept {
  for (const auto& r : registers())
    if (r.name == name) return &r;
  return nullptr;
}

std::optional<Located> locate(Table table, std::uint16_t address) noexcept {
  const int axis = address >> 8;
  if (axis > kAxisCount) return std::nullopt;
  const bool per_axis = axis != 0;
  const auto offset = static_cast<std::uint16_t>(per_axis ? address - axis_base(axis) : address);
  for (const auto& r : registers()) {
    if (r.table != table || r.per_axis != per_axis) continue;
    if (offset >= r.offset && offset < r.offset + r.width)
      return Located{&r, axis, static_cast<std::uint16_t>(offset - r.offset)};
  }
  return std::nullopt;
}

std::string_view to_string(Mode m) noexcept {
  const auto v = static_cast<std::uint16_t>(m);
  return v < kModeNames.size() ? kModeNames[v] : unknown_name(v);
}
std::string_view to_string(FaultCode c) noexcept {
  const auto v = static_cast<std::uint16_t>(c);
  return v < kFaultNames.size() ? kFaultNames[v] : unknown_name(v);
}
std::string_view to_string(RejectCode c) noexcept {
  const auto v = static_cast<std::uint16_t>(c);
  return v < kRejectNames.size() ? kRejectNames[v] : unknown_name(v);
}
std::optional<Mode> mode_from_u16(std::uint16_t v) noexcept {
  if (v >= kModeCount) return std::nullopt;
  return static_cast<Mode>(v);
}
std::optional<Mode> parse_mode(std::string_view name) noexcept {
  for (std::uint16_t i = 0; i < kModeNames.size(); ++i) {
    const auto n = kModeNames[i];
    if (n.size() == name.size() &&
        std::equal(n.begin(), n.end(), name.begin(), [](char a, char b) {
          return a == (b >= 'a' && b <= 'z' ? static_cast<char>(b - 'a' + 'A') : b) ||
                 (a == '_' && b == '-');
        }))
      return static_cast<Mode>(i);
  }
  return std::nullopt;
}
std::string status_bits_to_string(std::uint16_t status) { return bits_to_string(status, kStatusNames); }
std::string sys_status_bits_to_string(std::uint16_t status) {
  return bits_to_string(status, kSysStatusNames);
}

std::optional<WordOrder> parse_word_order(std::string_view s) noexcept {
  if (s == "abcd" || s == "ABCD") return WordOrder::abcd;
  if (s == "cdab" || s == "CDAB") return WordOrder::cdab;
  return std::nullopt;
}
std::string_view to_string(WordOrder o) noexcept { return o == WordOrder::abcd ? "ABCD" : "CDAB"; }

void put_u32(std::span<std::uint16_t, 2> regs, std::uint32_t v, WordOrder o) noexcept {
  const auto hi = static_cast<std::uint16_t>(v >> 16);
  const auto lo = static_cast<std::uint16_t>(v & 0xFFFFu);
  regs[0] = o == WordOrder::abcd ? hi : lo;
  regs[1] = o == WordOrder::abcd ? lo : hi;
}
std::uint32_t get_u32(std::span<const std::uint16_t, 2> regs, WordOrder o) noexcept {
  const std::uint32_t hi = o == WordOrder::abcd ? regs[0] : regs[1];
  const std::uint32_t lo = o == WordOrder::abcd ? regs[1] : regs[0];
  return (hi << 16) | lo;
}
void put_i32(std::span<std::uint16_t, 2> regs, std::int32_t v, WordOrder o) noexcept {
  put_u32(regs, static_cast<std::uint32_t>(v), o);
}
std::int32_t get_i32(std::span<const std::uint16_t, 2> regs, WordOrder o) noexcept {
  return static_cast<std::int32_t>(get_u32(regs, o));
}
void put_f32(std::span<std::uint16_t, 2> regs, float v, WordOrder o) noexcept {
  put_u32(regs, std::bit_cast<std::uint32_t>(v), o);
}
float get_f32(std::span<const std::uint16_t, 2> regs, WordOrder o) noexcept {
  return std::bit_cast<float>(get_u32(regs, o));
}

std::optional<std::int32_t> deg_to_udeg(double deg) noexcept {
  if (!std::isfinite(deg)) return std::nullopt;
  const double u = std::round(deg * kMicroDegPerDeg);
  if (u < double{std::numeric_limits<std::int32_t>::min()} ||
      u > double{std::numeric_limits<std::int32_t>::max()})
    return std::nullopt;
  return static_cast<std::int32_t>(u);
}

}  // namespace fogrig::protocols::turntable
