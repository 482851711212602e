#pragma once
/// Modbus register traffic driven by a loaded table map (devices::TableMap, docs/devices.md):
///
/// - TableCodec, the client side (the generic table driver): the blocks to read at connect and
///   with each poll, their replies decoded into a devices::TableReading (named values in
///   canonical units, named flags, fault and refusal codes); each command encoded into its
///   register writes (the description's types, word orders and scales, contiguous registers in
///   one request) plus the control to pulse or raise; control-bit writes on top of the level
///   bits the caller keeps; and the confirmation of a command from telemetry.
/// - RegisterImage, the server side (the mock's front ends): every described register of every
///   axis, with the map's address rules for requests (exception 01 for another function or one
///   for an area the map has no register in, 02 for an address outside the map (a read inside
///   one of its blocks is answered, gaps as 0) or a write to a read-only register, 03 for a write that splits a
///   multi-register value), typed access by role for the simulation, and the bit functions
///   (FC01/02/05/15) for coils and discrete inputs.
///
/// With drivers/descriptions/tables/fogrig-v1.toml the requests are byte for byte those of the
/// hand-written turntable_codec.hpp (tests/protocols/described_table_test.cpp). Pure: no I/O.
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include "fogrig/devices/readings.hpp"
#include "fogrig/devices/table_map.hpp"
#include "fogrig/protocols/modbus_adu.hpp"

namespace fogrig::protocols::desc {

/// One read request.
struct Read {
  devices::Area area = devices::Area::input;
  std::uint16_t address = 0;
  std::uint16_t count = 0;
  friend bool operator==(const Read&, const Read&) = default;
};

/// One write request. `values` are registers, or 0/1 per coil.
struct Write {
  devices::Area area = devices::Area::holding;
  std::uint16_t address = 0;
  std::vector<std::uint16_t> values;
  bool single = false;  ///< FC06 / FC05 (one value, and the map's single_write)
  friend bool operator==(const Write&, const Write&) = default;
};

/// Function codes: FC01/02/03/04 for reads; FC05/06/15/16 for writes.
[[nodiscard]] std::uint8_t function_code(const Read& r) noexcept;
[[nodiscard]] std::uint8_t function_code(const Write& w) noexcept;
/// The request PDU (function code + data, Modbus Application Protocol V1.1b §6).
[[nodiscard]] modbus::Bytes pdu(const Read& r);
[[nodiscard]] modbus::Bytes pdu(const Write& w);

/// A block read at connect or with a poll: which block, for which axis (0: global).
struct BlockRead {
  Read read;
  int block = -1;
  int axis = 0;
  friend bool operator==(const BlockRead&, const BlockRead&) = default;
};

/// The values a command writes, by role, in canonical units (deg, deg/s, deg/s^2, s, Hz).
/// A role the command writes but that is not given here is written 0 (or the register's
/// `value`); an `optional` register is written only when its role is given.
class Arguments {
 public:
  Arguments& set(devices::Role r, double v) {
    values_[static_cast<std::size_t>(r)] = v;
    return *this;
  }
  [[nodiscard]] std::optional<double> get(devices::Role r) const noexcept {
    return values_[static_cast<std::size_t>(r)];
  }
  /// `limits`: the state of the position_limits control bit.
  bool position_limits_active = false;

 private:
  std::array<std::optional<double>, devices::kRoleCount> values_{};
};

/// A command as requests: the writes (in order), then the control `go` to pulse (an edge) or to
/// raise (a level; lowered for enable/remote off), then `release` lowered.
struct CommandPlan {
  std::vector<Write> writes;
  int go = -1;
  bool go_edge = false;
  std::vector<int> release;
};

enum class EncodeError : std::uint8_t {
  none,
  no_such_command,  ///< the description does not give this command
  bad_axis,
  not_finite,    ///< NaN or infinite into an integer register
  out_of_range,  ///< does not fit the register's type (int32 micro-degrees, u16 ms...)
};
[[nodiscard]] std::string_view to_string(EncodeError e) noexcept;

struct Encoded {
  CommandPlan plan;
  EncodeError error = EncodeError::none;
  std::string detail;  ///< the register that refused its value, for messages
  [[nodiscard]] bool ok() const noexcept { return error == EncodeError::none; }
};

/// What a command waits for (drivers::MotionTicket for register map v1).
struct Ticket {
  enum class Goal : std::uint8_t { at_rate, in_position, running, at_rest };
  int axis = 0;
  Goal goal = Goal::at_rest;
  devices::Mode mode = devices::Mode::off;
  double rate_dps = 0.0;
  double target_deg = 0.0;       ///< an unwrapped angle
  bool target_on_circle = false; ///< compare modulo 360
  double at_rate_tol_dps = 0.0;
  double in_position_tol_deg = 0.0;
  std::uint64_t counter = 0;     ///< the counter register of the first read after the GO
};

class TableCodec {
 public:
  explicit TableCodec(std::shared_ptr<const devices::TableMap> map);
  [[nodiscard]] const devices::TableMap& map() const noexcept { return *map_; }
  [[nodiscard]] const std::shared_ptr<const devices::TableMap>& map_ptr() const noexcept { return map_; }

  // ---- reads ----
  /// At (re)connect: every block read at connect (global, then axis by axis), then every polled
  /// block (the same order).
  [[nodiscard]] std::vector<BlockRead> connect_reads() const;
  /// One poll: every polled block, global first, then axis by axis.
  [[nodiscard]] std::vector<BlockRead> poll_reads() const;
  /// The blocks of one axis (0: the table's) read with a poll, or at connect.
  [[nodiscard]] std::vector<BlockRead> axis_reads(int axis, devices::Block::When when) const;
  /// Decodes a block's reply into `into` (every register wholly inside it, and the flags they hold).
  void decode(const BlockRead& b, std::span<const std::uint16_t> words,
              devices::TableReading& into) const;
  /// A fresh reading for this map.
  [[nodiscard]] devices::TableReading reading() const { return devices::TableReading(map_); }

  // ---- values ----
  /// The registers of a value, for `canonical` in the register's unit dimension; nullopt when it
  /// does not fit (integers: NaN, infinite, out of range).
  [[nodiscard]] std::optional<std::vector<std::uint16_t>> encode_value(const devices::Register& r,
                                                                       double canonical) const;
  /// A value from its registers: canonical value, and the raw bits (zero-extended).
  [[nodiscard]] double decode_value(const devices::Register& r, std::span<const std::uint16_t> words,
                                    std::uint64_t* raw = nullptr) const;

  // ---- commands ----
  [[nodiscard]] Encoded command(devices::CommandKind k, int axis, const Arguments& args = {}) const;
  /// Writes control `control` on `axis` (0 for a table control): a bit of a register, the rest
  /// of the word as `word` (the level bits the caller keeps); or a coil.
  [[nodiscard]] Write control_write(int control, int axis, std::uint16_t word, bool on) const;
  /// Reads what holds control `control` (its register, or its coil).
  [[nodiscard]] Read control_read(int control, int axis) const;
  /// The bit mask of a register control in its word (0 for a coil).
  [[nodiscard]] std::uint16_t control_mask(int control) const noexcept;
  /// Whether `word` (the register that holds the control) has it on.
  [[nodiscard]] bool control_on(int control, std::uint16_t word) const noexcept;

  // ---- confirmation ----
  /// True when `now` shows the ticket's command done: the counter moved past the ticket's (a
  /// controller update after the GO), no fault, and the goal: AT_RATE (when described), the mode
  /// running (when described) and the rate within window x tolerance of the demand; IN_POSITION
  /// and the angle within window x tolerance of the target; the mode running and MOVING; MOVING
  /// clear (or the rate within tolerance of 0 without a MOVING flag). A table without a counter
  /// is judged on the read given.
  [[nodiscard]] bool confirms(const Ticket& t, const devices::TableReading& now) const noexcept;
  /// Revolutions + position [deg]: the unwrapped angle (the position alone without revolutions).
  [[nodiscard]] std::optional<double> total_angle_deg(const devices::TableReading& r, int axis) const noexcept;

 private:
  std::shared_ptr<const devices::TableMap> map_;
};

/// Only polls a block when its poll period has passed (blocks without one: every poll).
class PollSchedule {
 public:
  explicit PollSchedule(const TableCodec& codec) : codec_(&codec) {}
  [[nodiscard]] std::vector<BlockRead> due(std::chrono::steady_clock::time_point now);
  void reset() { last_.clear(); }

 private:
  const TableCodec* codec_;
  std::vector<std::pair<int, std::chrono::steady_clock::time_point>> last_;  // (block * 4 + axis)
};

// ---- server side -------------------------------------------------------------------------

/// A request as a server decodes it, bit functions included.
struct ServerRequest {
  std::uint8_t function = 0;        ///< 1, 2, 3, 4, 5, 6, 15, 16
  std::uint16_t address = 0;
  std::uint16_t count = 0;
  std::vector<std::uint16_t> values;  ///< registers, or 0/1 per coil
  friend bool operator==(const ServerRequest&, const ServerRequest&) = default;
};
/// Decodes a request PDU: the register functions as modbus::parse_request does, and FC01/02
/// (1..2000 bits), FC05 (0xFF00 or 0x0000), FC15 (1..1968 coils, packed LSB first).
[[nodiscard]] std::variant<ServerRequest, modbus::Exception> parse_server_request(
    std::span<const std::uint8_t> pdu);
/// The response PDU of an executed request (`data`: the registers or bits read).
[[nodiscard]] modbus::Bytes response_pdu(const ServerRequest& r, std::span<const std::uint16_t> data);

class RegisterImage {
 public:
  explicit RegisterImage(std::shared_ptr<const devices::TableMap> map);
  [[nodiscard]] const devices::TableMap& map() const noexcept { return *map_; }

  /// The map's rules for a request; nullopt when it may be executed.
  [[nodiscard]] std::optional<modbus::Exception> check(const ServerRequest& r) const;
  /// Registers (or bits, 0/1) [address, address + count) of an area; unknown addresses read 0.
  [[nodiscard]] std::vector<std::uint16_t> read(devices::Area a, std::uint16_t address,
                                                std::uint16_t count) const;
  /// What a write changed: the register (per axis) and its raw value before and after.
  struct Change {
    int reg = -1;
    int axis = 0;
    std::uint64_t before = 0;
    std::uint64_t after = 0;
  };
  /// Stores a (checked) write; returns the registers whose value changed.
  std::vector<Change> write(devices::Area a, std::uint16_t address,
                            std::span<const std::uint16_t> values);
  /// Executes a checked request: reads return their data, writes store and report changes.
  std::vector<std::uint16_t> execute(const ServerRequest& r, std::vector<Change>* changes = nullptr);

  // ---- the simulation's side (typed) ----
  /// Sets a register to a canonical value; false when it does not fit its type.
  bool set(int reg, int axis, double canonical);
  bool set(devices::Role r, int axis, double canonical);
  [[nodiscard]] double get(int reg, int axis) const;
  [[nodiscard]] std::optional<double> get(devices::Role r, int axis) const;
  [[nodiscard]] std::uint64_t raw(int reg, int axis) const;
  void set_raw(int reg, int axis, std::uint64_t raw);
  void set_flag(int flag, int axis, bool on);
  /// False when the map has no flag of that role.
  bool set_flag(devices::FlagRole r, int axis, bool on);
  [[nodiscard]] bool flag(int flag, int axis) const;
  /// A control as last written (level bits; edges are seen in the Changes).
  [[nodiscard]] bool control(int control, int axis) const;
  /// Sets a fault or refusal by the vendor's code.
  void set_fault(int axis, std::int64_t code) { set(devices::Role::fault_code, axis, static_cast<double>(code)); }
  void set_refusal(int axis, std::int64_t code) {
    set(devices::Role::refusal_code, axis, static_cast<double>(code));
  }
  /// The whole image decoded.
  [[nodiscard]] devices::TableReading reading() const;

 private:
  struct Slot {
    std::uint32_t key;  // area << 16 | address
    int reg;
    int axis;
    int word;
  };
  [[nodiscard]] const Slot* find(devices::Area a, std::uint16_t address) const noexcept;
  [[nodiscard]] std::size_t index(const Slot& s) const noexcept;
  [[nodiscard]] std::vector<std::uint16_t> words(int reg, int axis) const;
  void put_words(int reg, int axis, std::span<const std::uint16_t> w);
  [[nodiscard]] std::size_t first_word(int reg, int axis) const;

  std::shared_ptr<const devices::TableMap> map_;
  TableCodec codec_;
  std::vector<Slot> slots_;            // sorted by key
  std::vector<std::uint16_t> values_;  // parallel to slots_
  std::vector<std::size_t> first_;     // (axis row, reg) -> index of its first word in slots_
};

}  // namespace fogrig::protocols::desc
