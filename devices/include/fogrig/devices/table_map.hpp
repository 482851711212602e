#pragma once
/// The model of a Modbus rate table's register map, as a description file declares it
/// (docs/devices.md, "Table maps"): registers of the four Modbus areas with their types, word
/// orders, scales and units; the bits of status and control words; the blocks read in one
/// request; how each command is given (the registers it writes, then a GO edge or level) and how
/// it is confirmed; fault and refusal codes with names; the axes and their limits.
///
/// Plain data, no TOML and no wire code: the loader (description.hpp) fills it and checks it,
/// protocols/ turns it into register traffic (protocols/described_table.hpp), the rig reads its
/// capabilities. Indices (`int`) refer to the vectors of the same TableMap; -1 means "none".
#include <array>
#include <chrono>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "fogrig/devices/diagnostics.hpp"
#include "fogrig/devices/units.hpp"
#include "fogrig/devices/value_types.hpp"

namespace fogrig::devices {

inline constexpr int kMaxAxes = 3;
inline constexpr std::uint16_t kMaxReadRegisters = 125;  ///< FC03/FC04 quantity limit
inline constexpr std::uint16_t kMaxWriteRegisters = 123; ///< FC16 quantity limit
inline constexpr std::uint16_t kMaxReadBits = 2000;      ///< FC01/FC02 quantity limit
inline constexpr std::uint16_t kMaxWriteBits = 1968;     ///< FC15 quantity limit

/// The four Modbus data areas (Modbus Application Protocol V1.1b §4.3).
enum class Area : std::uint8_t { holding, input, coil, discrete };
inline constexpr std::size_t kAreaCount = 4;
[[nodiscard]] std::string_view to_string(Area a) noexcept;
[[nodiscard]] std::optional<Area> parse_area(std::string_view s) noexcept;
/// Coils and discrete inputs hold single bits.
[[nodiscard]] constexpr bool is_bit_area(Area a) noexcept {
  return a == Area::coil || a == Area::discrete;
}
/// Holding registers and coils can be written.
[[nodiscard]] constexpr bool is_writable_area(Area a) noexcept {
  return a == Area::holding || a == Area::coil;
}

enum class Access : std::uint8_t { read, read_write };

/// What fogrig uses a register for (docs/devices.md, "Register roles"). A register without a
/// role is still read and shown by name; a role is what the drivers and the rig act on.
enum class Role : std::uint8_t {
  // per axis: demands and settings
  mode, demand_position, demand_rate, demand_accel, sine_amplitude, sine_frequency, sine_phase,
  sine_cycles, limit_rate, limit_accel, limit_position_high, limit_position_low,
  at_rate_tolerance, in_position_tolerance, settle_time,
  // per axis: telemetry
  mode_actual, position, revolutions, rate, accel, following_error, fault_code, refusal_code,
  counter, timestamp, motor_current, temperature, factory_rate_max, factory_accel_max,
  // global
  watchdog, heartbeat, heartbeat_echo, axis_count, uptime, system_counter, protocol_version,
};
struct RoleInfo {
  Role role;
  std::string_view name;
  bool per_axis;
  Dimension dimension;
  bool integer;  ///< needs an integer type (codes, counters, the mode)
};
[[nodiscard]] std::span<const RoleInfo> roles() noexcept;
[[nodiscard]] const RoleInfo& info(Role r) noexcept;
[[nodiscard]] std::string_view to_string(Role r) noexcept;
[[nodiscard]] std::optional<Role> parse_role(std::string_view s) noexcept;
inline constexpr std::size_t kRoleCount = 36;

/// What a status bit means to fogrig (docs/devices.md, "Flag roles").
enum class FlagRole : std::uint8_t {
  // per axis
  enabled, moving, at_rate, in_position, homed, fault, warning, limit_high, limit_low,
  rate_limited, accel_limited, estop, rejected, profile_active, watchdog,
  // both: the axis shows remote control, or the table granted it
  remote,
  // global
  hw_estop, guard_open, power_ok, watchdog_tripped, any_fault, simulation,
};
struct FlagRoleInfo {
  FlagRole role;
  std::string_view name;
  bool axis;    ///< allowed on an axis
  bool global;  ///< allowed on the table
};
[[nodiscard]] std::span<const FlagRoleInfo> flag_roles() noexcept;
[[nodiscard]] std::string_view to_string(FlagRole r) noexcept;
[[nodiscard]] std::optional<FlagRole> parse_flag_role(std::string_view s) noexcept;
inline constexpr std::size_t kFlagRoleCount = 22;

/// fogrig's motion modes (the neutral names a mode table maps to vendor codes).
enum class Mode : std::uint8_t { off, position, relative_position, rate, sine, profile, home };
inline constexpr std::size_t kModeCount = 7;
[[nodiscard]] std::string_view to_string(Mode m) noexcept;
[[nodiscard]] std::optional<Mode> parse_mode(std::string_view s) noexcept;

/// fogrig's fault categories; a vendor fault code maps to one (or to none of them: `other`).
enum class FaultRole : std::uint8_t {
  none, estop, drive, overspeed, following_error, hardware_limit, soft_limit, encoder,
  over_temperature, watchdog, interlock_open, power, cable_wrap, other,
};
[[nodiscard]] std::string_view to_string(FaultRole r) noexcept;
[[nodiscard]] std::optional<FaultRole> parse_fault_role(std::string_view s) noexcept;
/// Why a table refused a command (or the driver refused it before sending).
enum class RefusalRole : std::uint8_t {
  ok, not_remote, not_enabled, rate_over_limit, accel_over_limit, position_out_of_limits,
  bad_mode, fault_active, mode_change_while_moving, not_finite, other,
};
[[nodiscard]] std::string_view to_string(RefusalRole r) noexcept;
[[nodiscard]] std::optional<RefusalRole> parse_refusal_role(std::string_view s) noexcept;

/// One register (or 2/4-register value, or coil, or discrete input) of the map.
struct Register {
  std::string name;            ///< the vendor's name, as written ("DEMAND_RATE")
  std::optional<Role> role;
  Area area = Area::holding;
  bool per_axis = false;       ///< `address` is an offset from the axis's base in its area
  std::uint16_t address = 0;   ///< global address, or offset in the axis block (0-based PDU)
  ValueType type = ValueType::u16;
  WordOrder word_order = WordOrder::abcd;
  Scale scale;                 ///< raw -> engineering value in `unit`
  const Unit* unit = &unitless();
  Access access = Access::read_write;
  std::optional<double> value; ///< a constant the table always shows (engineering units)
  SourceRef where;

  [[nodiscard]] std::uint16_t words() const noexcept { return register_count(type); }
};

/// A bit: of a register (`bit` >= 0), or a coil / discrete input itself (`bit` = -1).
struct BitRef {
  int reg = -1;
  int bit = -1;
  bool invert = false;  ///< active low: the flag is on when the bit is 0
  friend bool operator==(const BitRef&, const BitRef&) = default;
};

/// A status bit the table reports.
struct Flag {
  std::string name;
  bool per_axis = false;
  BitRef at;
  std::optional<FlagRole> role;
  SourceRef where;
};

/// A control bit fogrig writes: a level (kept as written: ENABLE, REQUEST_REMOTE) or an edge
/// (raised, then released once the table was read back: GO, STOP, FAULT_RESET).
struct Control {
  std::string name;
  bool per_axis = false;
  BitRef at;
  bool edge = false;
  SourceRef where;
};

/// Registers read in one request (EPICS modbus's blocks).
struct Block {
  enum class When : std::uint8_t {
    poll,     ///< with every telemetry poll (at most every `poll_period` when set)
    connect,  ///< at connect, and after a command that writes into it (settings read back)
  };
  std::string name;
  Area area = Area::input;
  bool per_axis = false;
  std::uint16_t address = 0;  ///< global address or offset in the axis block
  std::uint16_t count = 1;
  When when = When::poll;
  std::chrono::milliseconds poll_period{0};  ///< 0: every poll
  SourceRef where;
};

/// A code of a mode, fault or refusal table.
struct Code {
  std::string name;       ///< the vendor's name ("OVERSPEED")
  std::int64_t value = 0; ///< the vendor's code, or the bit number in a bit table
  int role = -1;          ///< a Mode / FaultRole / RefusalRole, as an integer; -1 none
  SourceRef where;
};

/// Where fault or refusal codes are read and what they mean.
struct CodeTable {
  int reg = -1;       ///< the code register (or, with `bits`, the fault word); -1: not described
  bool bits = false;  ///< each code is a bit of the register (a fault word), not a value
  int flag = -1;      ///< the flag that says a code is active (FAULT, CMD_REJECTED), if any
  std::vector<Code> codes;
  [[nodiscard]] const Code* find(std::int64_t value) const noexcept;
  [[nodiscard]] const Code* by_role(int role) const noexcept;
};

/// How fogrig gives one command (docs/devices.md, "Commands").
enum class CommandKind : std::uint8_t {
  // per axis
  rate, position, relative_position, sine, home, profile, stop, enable, fault_reset, limits,
  tolerances,
  // global
  remote, stop_all, estop, system_fault_reset, watchdog, heartbeat,
};
[[nodiscard]] std::string_view to_string(CommandKind k) noexcept;
/// The per-axis command keys (`[axis.commands.X]`) and the global ones (`[commands.X]`); the
/// global fault reset is spelled `fault_reset` there.
[[nodiscard]] std::optional<CommandKind> parse_axis_command(std::string_view s) noexcept;
[[nodiscard]] std::optional<CommandKind> parse_global_command(std::string_view s) noexcept;
[[nodiscard]] bool is_axis_command(CommandKind k) noexcept;
/// The motion mode a command puts the axis in (written to the `mode` register), if any.
[[nodiscard]] std::optional<Mode> mode_of(CommandKind k) noexcept;

struct Command {
  CommandKind kind = CommandKind::rate;
  /// Registers written, in as few requests as contiguity allows (every value of a request in
  /// one FC16 / FC15). A role the caller gives no value for is written 0 (its `value`, if any).
  std::vector<int> writes;
  /// Registers written only when the caller gives their value (e.g. the rate command's accel).
  std::vector<int> optional;
  /// The control raised after the writes: an edge control is pulsed, a level one is raised and
  /// kept (`enable` and `remote` raise it for on, lower it for off). -1: none.
  int go = -1;
  /// Controls lowered by the command (a level GO that `stop` must drop).
  std::vector<int> release;
  /// `limits`: the control bit the position_limits_active argument sets. -1: none.
  int position_limits = -1;
  SourceRef where;
};

/// How a command is judged done (drivers::confirms does this for register map v1).
struct Confirmation {
  /// A per-axis register that moves on every controller update: telemetry counts for a command
  /// only when the counter moved past its first read after the GO. -1: none (then the last of
  /// `reads` read-backs is judged).
  int counter = -1;
  int reads = 3;        ///< read-backs after a command before its verdict is taken
  double window = 2.0;  ///< a value confirms within window x tolerance of the demand
  /// Tolerances used when the table has no at_rate_tolerance / in_position_tolerance register.
  double rate_tolerance_dps = 0.05;
  double position_tolerance_deg = 0.001;
  SourceRef where;
};

/// What one axis can do, from the commands and limits described.
struct AxisCapabilities {
  std::vector<Mode> modes;                   ///< the motion modes it can be commanded in
  std::optional<double> rate_max_dps;        ///< the table's own limit, when the description gives it
  std::optional<double> accel_max_dps2;
  std::optional<std::pair<double, double>> position_deg;  ///< travel; nullopt: continuous
  [[nodiscard]] bool has(Mode m) const noexcept;
};

/// Modbus link parameters the description fixes.
struct ModbusLink {
  int unit_id = 1;
  WordOrder word_order = WordOrder::abcd;  ///< default of every register
  /// A one-register write goes as FC06 (and one coil as FC05); false: always FC16 / FC15.
  bool single_write = true;
  std::uint16_t tcp_port = 502;
  unsigned rtu_baud = 115200;
  char rtu_parity = 'E';  ///< 'N', 'E', 'O'
  int rtu_stop_bits = 1;
};

struct TableMap {
  std::string name;
  std::string summary;
  std::string file;  ///< where it was loaded from ("" for text)
  int axes = 1;      ///< 1 to 3
  ModbusLink modbus;
  /// Base address of axis n's block in each area: axis_base[area][n - 1].
  std::array<std::array<std::uint16_t, kMaxAxes>, kAreaCount> axis_base{};
  std::vector<Register> registers;
  std::vector<Flag> flags;
  std::vector<Control> controls;
  std::vector<Block> blocks;
  std::vector<Code> modes;  ///< mode codes (role = Mode) of the `mode` / `mode_actual` registers
  CodeTable faults;         ///< per axis
  CodeTable refusals;       ///< per axis
  std::vector<Command> commands;
  Confirmation confirm;
  std::array<AxisCapabilities, kMaxAxes> capabilities{};
  SourceRef where;

  // ---- lookups -------------------------------------------------------------------------
  /// Absolute address of a register (per-axis: its axis's base + offset; `axis` 1..axes).
  [[nodiscard]] std::uint16_t address(const Register& r, int axis) const noexcept;
  [[nodiscard]] std::uint16_t address(const Block& b, int axis) const noexcept;
  [[nodiscard]] int find_register(std::string_view wanted) const noexcept;
  /// Flags and controls are named per scope (an axis's FAULT_RESET and the table's).
  [[nodiscard]] int find_flag(std::string_view wanted, bool per_axis) const noexcept;
  [[nodiscard]] int find_control(std::string_view wanted, bool per_axis) const noexcept;
  [[nodiscard]] int find_block(std::string_view wanted) const noexcept;
  /// The register with this role, or -1.
  [[nodiscard]] int role_register(Role r) const noexcept;
  /// The flag with this role on an axis (per_axis) or on the table, or -1.
  [[nodiscard]] int role_flag(FlagRole r, bool per_axis) const noexcept;
  [[nodiscard]] const Command* command(CommandKind k) const noexcept;
  [[nodiscard]] const Code* mode_code(Mode m) const noexcept;
  [[nodiscard]] const Code* mode_by_value(std::int64_t v) const noexcept;
  [[nodiscard]] bool valid_axis(int axis) const noexcept { return axis >= 1 && axis <= axes; }
};

}  // namespace fogrig::devices
