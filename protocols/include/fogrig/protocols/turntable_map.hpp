#pragma once
/// Turntable Modbus register map v1 (docs/protocols.md §2): every register in one table, the
/// enums with their names, and the 32-bit encodings. Adapting to another table's map means
/// editing this file and turntable_map.cpp only. Addresses are 0-based PDU addresses.
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string_view>

namespace fogrig::protocols::turntable {

inline constexpr std::uint16_t kProtocolVersion = 0x0100;
inline constexpr int kAxisCount = 3;           ///< 1 inner, 2 middle, 3 outer
inline constexpr std::uint8_t kUnitId = 1;     ///< TCP unit id / RTU slave address
inline constexpr std::uint16_t kDefaultTcpPort = 502;
inline constexpr unsigned kDefaultRtuBaud = 115200;  ///< 8E1 (8N2 allowed)

/// Base of axis n's block in both tables: 0x0100 * n.
[[nodiscard]] constexpr std::uint16_t axis_base(int axis) noexcept {
  return static_cast<std::uint16_t>(0x0100 * axis);
}
[[nodiscard]] constexpr bool valid_axis(int axis) noexcept { return axis >= 1 && axis <= kAxisCount; }

enum class Table : std::uint8_t { holding, input };
enum class RegType : std::uint8_t { u16, bits, enumeration, i32, u32, f32 };
enum class Access : std::uint8_t { read_only, read_write };

/// One register (or 2-register value) of the map.
struct Register {
  std::string_view name;
  Table table;
  bool per_axis;          ///< offset is relative to axis_base(n)
  std::uint16_t offset;   ///< global address, or offset in the axis block
  std::uint8_t width;     ///< 1 or 2 registers
  RegType type;
  std::string_view unit;  ///< "deg/s", "udeg", "" ...
  Access access;
  [[nodiscard]] constexpr std::uint16_t address(int axis = 0) const noexcept {
    return per_axis ? static_cast<std::uint16_t>(axis_base(axis) + offset) : offset;
  }
};

// Global holding registers.
namespace hold {
inline constexpr std::uint16_t SYS_CONTROL = 0x0000;
inline constexpr std::uint16_t WATCHDOG_MS = 0x0001;
inline constexpr std::uint16_t HEARTBEAT = 0x0002;
inline constexpr std::uint16_t kGlobalCount = 3;
// Per-axis holding offsets.
inline constexpr std::uint16_t AXIS_CONTROL = 0x00;
inline constexpr std::uint16_t MODE = 0x01;
inline constexpr std::uint16_t DEMAND_POSITION = 0x02;
inline constexpr std::uint16_t DEMAND_RATE = 0x04;
inline constexpr std::uint16_t DEMAND_ACCEL = 0x06;
inline constexpr std::uint16_t SINE_AMPLITUDE = 0x08;
inline constexpr std::uint16_t SINE_FREQUENCY = 0x0A;
inline constexpr std::uint16_t SINE_PHASE = 0x0C;
inline constexpr std::uint16_t SINE_CYCLES = 0x0E;
inline constexpr std::uint16_t LIMIT_RATE = 0x10;
inline constexpr std::uint16_t LIMIT_ACCEL = 0x12;
inline constexpr std::uint16_t LIMIT_POS_HIGH = 0x14;
inline constexpr std::uint16_t LIMIT_POS_LOW = 0x16;
inline constexpr std::uint16_t LIMIT_FLAGS = 0x18;
inline constexpr std::uint16_t AT_RATE_TOL = 0x19;
inline constexpr std::uint16_t IN_POS_TOL = 0x1B;
inline constexpr std::uint16_t SETTLE_MS = 0x1D;
inline constexpr std::uint16_t kAxisCount = 0x1E;  ///< registers in an axis holding block
}  // namespace hold

// Global input registers.
namespace input {
inline constexpr std::uint16_t SYS_STATUS = 0x0000;
inline constexpr std::uint16_t PROTOCOL_VERSION = 0x0001;
inline constexpr std::uint16_t AXIS_COUNT = 0x0002;
inline constexpr std::uint16_t HEARTBEAT_ECHO = 0x0003;
inline constexpr std::uint16_t UPTIME_S = 0x0004;
inline constexpr std::uint16_t SAMPLE_COUNTER = 0x0006;
inline constexpr std::uint16_t kGlobalCount = 8;
// Per-axis input offsets.
inline constexpr std::uint16_t STATUS = 0x00;
inline constexpr std::uint16_t MODE_ACTUAL = 0x01;
inline constexpr std::uint16_t POSITION = 0x02;
inline constexpr std::uint16_t REVOLUTIONS = 0x04;
inline constexpr std::uint16_t RATE = 0x06;
inline constexpr std::uint16_t ACCEL = 0x08;
inline constexpr std::uint16_t FOLLOWING_ERROR = 0x0A;
inline constexpr std::uint16_t FAULT_CODE = 0x0C;
inline constexpr std::uint16_t REJECT_CODE = 0x0D;
inline constexpr std::uint16_t AXIS_SAMPLE_COUNTER = 0x0E;
inline constexpr std::uint16_t TIMESTAMP_US = 0x10;
inline constexpr std::uint16_t MOTOR_CURRENT = 0x12;
inline constexpr std::uint16_t TEMPERATURE = 0x14;
inline constexpr std::uint16_t FACTORY_RATE_MAX = 0x16;
inline constexpr std::uint16_t FACTORY_ACCEL_MAX = 0x18;
inline constexpr std::uint16_t kAxisCount = 0x1A;  ///< 26 registers: one read per axis
}  // namespace input

/// Every register of map v1, globals first, then the per-axis blocks.
[[nodiscard]] std::span<const Register> registers() noexcept;
/// Looks up a register by name ("DEMAND_RATE"); nullptr if unknown.
[[nodiscard]] const Register* find_register(std::string_view name) noexcept;
/// The register whose block covers `address` in `table`, and the axis (0 for globals);
/// nullopt for addresses outside the map (Modbus exception 02).
struct Located {
  const Register* reg;
  int axis;
  std::uint16_t word;  ///< 0 or 1: which word of a 2-register value
};
[[nodiscard]] std::optional<Located> locate(Table table, std::uint16_t address) noexcept;

// ---- enums -------------------------------------------------------------------------------

enum class Mode : std::uint16_t {
  off = 0, position = 1, relative_position = 2, rate = 3, sine = 4, profile = 5, home = 6
};
inline constexpr std::uint16_t kModeCount = 7;

/// SYS_CONTROL bits (holding 0x0000).
namespace sys_control {
inline constexpr std::uint16_t REQUEST_REMOTE = 1u << 0;
inline constexpr std::uint16_t FAULT_RESET = 1u << 1;  ///< rising edge
inline constexpr std::uint16_t STOP_ALL = 1u << 2;     ///< controlled stop
inline constexpr std::uint16_t ESTOP = 1u << 3;        ///< software e-stop, latched until fault reset
}  // namespace sys_control

/// SYS_STATUS bits (input 0x0000).
namespace sys_status {
inline constexpr std::uint16_t REMOTE = 1u << 0;
inline constexpr std::uint16_t HW_ESTOP_OPEN = 1u << 1;
inline constexpr std::uint16_t GUARD_OPEN = 1u << 2;
inline constexpr std::uint16_t AMP_POWER_OK = 1u << 3;
inline constexpr std::uint16_t WATCHDOG_TRIPPED = 1u << 4;
inline constexpr std::uint16_t ANY_AXIS_FAULT = 1u << 5;
inline constexpr std::uint16_t SIMULATION = 1u << 6;
}  // namespace sys_status

/// AXIS_CONTROL bits (axis holding 0x00).
namespace axis_control {
inline constexpr std::uint16_t ENABLE = 1u << 0;
inline constexpr std::uint16_t GO = 1u << 1;  ///< rising edge applies MODE + demands
inline constexpr std::uint16_t STOP = 1u << 2;
inline constexpr std::uint16_t HOME = 1u << 3;
inline constexpr std::uint16_t FAULT_RESET = 1u << 4;
}  // namespace axis_control

/// Axis STATUS bits (axis input 0x00).
namespace axis_status {
inline constexpr std::uint16_t ENABLED = 1u << 0;
inline constexpr std::uint16_t MOVING = 1u << 1;
inline constexpr std::uint16_t AT_RATE = 1u << 2;
inline constexpr std::uint16_t IN_POSITION = 1u << 3;
inline constexpr std::uint16_t HOMED = 1u << 4;
inline constexpr std::uint16_t FAULT = 1u << 5;
inline constexpr std::uint16_t WARNING = 1u << 6;
inline constexpr std::uint16_t LIMIT_HIGH = 1u << 7;
inline constexpr std::uint16_t LIMIT_LOW = 1u << 8;
inline constexpr std::uint16_t RATE_LIMITED = 1u << 9;
inline constexpr std::uint16_t ACCEL_LIMITED = 1u << 10;
inline constexpr std::uint16_t ESTOP = 1u << 11;
inline constexpr std::uint16_t REMOTE = 1u << 12;
inline constexpr std::uint16_t CMD_REJECTED = 1u << 13;
inline constexpr std::uint16_t PROFILE_ACTIVE = 1u << 14;
inline constexpr std::uint16_t WATCHDOG = 1u << 15;
}  // namespace axis_status

/// LIMIT_FLAGS bits.
namespace limit_flags {
inline constexpr std::uint16_t POSITION_LIMITS_ACTIVE = 1u << 0;  ///< clear on slip-ring axes
}

enum class FaultCode : std::uint16_t {
  none = 0, estop = 1, drive = 2, overspeed = 3, following_error = 4, hardware_limit = 5,
  soft_limit = 6, encoder = 7, over_temperature = 8, watchdog = 9, interlock_open = 10,
  power = 11, cable_wrap = 12
};
enum class RejectCode : std::uint16_t {
  ok = 0, not_remote = 1, not_enabled = 2, rate_over_limit = 3, accel_over_limit = 4,
  position_out_of_limits = 5, bad_mode = 6, fault_active = 7, mode_change_while_moving = 8,
  not_finite = 9
};

/// Upper-case names as in docs/protocols.md ("RATE", "OVERSPEED", "RATE_OVER_LIMIT"); "UNKNOWN(n)" else.
[[nodiscard]] std::string_view to_string(Mode m) noexcept;
[[nodiscard]] std::string_view to_string(FaultCode c) noexcept;
[[nodiscard]] std::string_view to_string(RejectCode c) noexcept;
[[nodiscard]] std::optional<Mode> mode_from_u16(std::uint16_t v) noexcept;
[[nodiscard]] std::optional<Mode> parse_mode(std::string_view name) noexcept;  ///< "RATE" or "rate"
/// Names of the set bits of an axis STATUS word, e.g. "ENABLED|MOVING|AT_RATE" ("-" when 0).
[[nodiscard]] std::string status_bits_to_string(std::uint16_t status);
/// Names of the set bits of SYS_STATUS.
[[nodiscard]] std::string sys_status_bits_to_string(std::uint16_t status);

// ---- encodings ---------------------------------------------------------------------------

/// 32-bit word order. ABCD: high word at the lower address (the map's default); CDAB: swapped.
/// Applies to every 32-bit value (float32, int32, uint32), as field devices swap them all.
enum class WordOrder : std::uint8_t { abcd, cdab };
[[nodiscard]] std::optional<WordOrder> parse_word_order(std::string_view s) noexcept;
[[nodiscard]] std::string_view to_string(WordOrder o) noexcept;

void put_u32(std::span<std::uint16_t, 2> regs, std::uint32_t v, WordOrder o) noexcept;
[[nodiscard]] std::uint32_t get_u32(std::span<const std::uint16_t, 2> regs, WordOrder o) noexcept;
void put_i32(std::span<std::uint16_t, 2> regs, std::int32_t v, WordOrder o) noexcept;
[[nodiscard]] std::int32_t get_i32(std::span<const std::uint16_t, 2> regs, WordOrder o) noexcept;
void put_f32(std::span<std::uint16_t, 2> regs, float v, WordOrder o) noexcept;
[[nodiscard]] float get_f32(std::span<const std::uint16_t, 2> regs, WordOrder o) noexcept;

inline constexpr double kMicroDegPerDeg = 1e6;
/// deg -> int32 micro-degrees, rounded; nullopt when not finite or outside int32 (+/-2147 deg).
[[nodiscard]] std::optional<std::int32_t> deg_to_udeg(double deg) noexcept;
[[nodiscard]] constexpr double udeg_to_deg(std::int32_t udeg) noexcept {
  return static_cast<double>(udeg) / kMicroDegPerDeg;
}

}  // namespace fogrig::protocols::turntable
