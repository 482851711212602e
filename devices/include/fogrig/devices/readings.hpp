#pragma once
/// What the description-driven codecs decode, in neutral terms (no register or frame types):
/// a gyro frame as 1 to 3 rates in deg/s with validity, sequence, temperature and device time;
/// the parser's link counters; a table poll as named values in canonical units, named flags,
/// and fault / refusal codes with their names and the vendor's own code. The drivers deliver
/// these; the rig reads them without knowing the wire.
#include <array>
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "fogrig/devices/frame_format.hpp"
#include "fogrig/devices/table_map.hpp"

namespace fogrig::devices {

// ---- gyro ----------------------------------------------------------------------------------

/// One good (checksum-checked) frame, converted.
struct FrameSample {
  std::chrono::steady_clock::time_point arrival{};  ///< host time of the chunk that completed it
  std::uint64_t index = 0;          ///< good frames before this one since reset()
  std::uint64_t device_index = 0;   ///< frames the device sent before this one (index + missed)
  std::uint64_t sequence = 0;       ///< the frame counter as sent (0 without one)
  std::uint64_t status = 0;         ///< the status field as sent (0 without one)
  bool valid = true;                ///< every validity bit of the frame and its channels good
  std::array<bool, kMaxChannels> channel_valid{};  ///< per channel
  bool suspect = false;             ///< one of the first frames after a configuration change
  std::uint32_t missed_before = 0;  ///< frames missing between the previous good frame and this
  std::size_t channels = 0;         ///< rate channels (1..3)
  std::array<double, kMaxChannels> rate_dps{};  ///< [deg/s]
  std::array<double, kMaxChannels> raw{};       ///< the channel fields as sent
  std::array<std::uint64_t, kMaxChannels> raw_bits{};  ///< ... bit for bit (a float's NaN payload)
  std::optional<double> temperature_c;          ///< [degC]
  std::optional<double> device_time_s;          ///< the frame's own clock, unwrapped [s]

  /// Device time rebuilt from the sequence: device_index / rate_hz.
  [[nodiscard]] double device_time_from_index(double rate_hz) const noexcept {
    return static_cast<double>(device_index) / rate_hz;
  }
};

/// Link health counters of a frame parser. Invariant:
/// bytes == length*frames + resync_bytes + pending.
struct FrameCounters {
  std::uint64_t bytes = 0;         ///< bytes fed
  std::uint64_t frames = 0;        ///< good frames (sync + checksum ok), valid or not
  std::uint64_t crc_errors = 0;    ///< candidate frames (sync found) whose checksum failed
  std::uint64_t resync_bytes = 0;  ///< bytes skipped while hunting for sync
  std::uint64_t seq_gaps = 0;      ///< discontinuities of the sequence (the wrap is none)
  std::uint64_t missed = 0;        ///< frames missed, summed over the gaps
  std::uint64_t invalid = 0;       ///< good frames whose validity bits say invalid
  std::uint64_t suspect = 0;       ///< frames flagged suspect after a configuration change
  friend bool operator==(const FrameCounters&, const FrameCounters&) = default;
};

/// `frames=N crc_errors=N resync_bytes=N seq_gaps=N missed=N invalid=N`: the summary line of
/// `fogrig decode` and `fogrig gyro stream` (a contract for users' scripts).
[[nodiscard]] std::string format_summary(const FrameCounters& c);

// ---- table ---------------------------------------------------------------------------------

/// A fault or refusal code as read: the vendor's code, its name in the description, its role.
struct CodeReading {
  std::int64_t vendor_code = 0;
  std::string name;   ///< "OVERSPEED"; "UNKNOWN(17)" for a code the description lacks
  int role = -1;      ///< FaultRole / RefusalRole as an integer; -1 for an unknown code
  bool active = false;  ///< not the table's none / ok code
};

/// A value with its name and canonical unit (for status lines and logs).
struct NamedValue {
  std::string_view name;  ///< the register's name (lives as long as the map)
  std::string_view unit;  ///< canonical unit of its dimension ("deg/s"), "" for counts
  double value = 0.0;
  std::uint64_t raw = 0;  ///< the raw bits, zero-extended
};

/// The table as last read: the decoded value of every register read and every flag, per axis
/// (axis 0 = the table's global registers). Filled by protocols::desc::TableCodec.
class TableReading {
 public:
  TableReading() = default;
  explicit TableReading(std::shared_ptr<const TableMap> map);

  [[nodiscard]] const TableMap* map() const noexcept { return map_.get(); }
  [[nodiscard]] const std::shared_ptr<const TableMap>& map_ptr() const noexcept { return map_; }

  /// Canonical value of register `reg` (global registers: axis 0); nullopt when not read.
  [[nodiscard]] std::optional<double> value(int reg, int axis) const noexcept;
  [[nodiscard]] std::optional<std::uint64_t> raw(int reg, int axis) const noexcept;
  /// The register with role `r` (global roles: axis 0).
  [[nodiscard]] std::optional<double> value(Role r, int axis = 0) const noexcept;
  [[nodiscard]] std::optional<std::uint64_t> raw(Role r, int axis = 0) const noexcept;
  /// A flag by index (global flags: axis 0); nullopt when its register was not read.
  [[nodiscard]] std::optional<bool> flag(int flag, int axis) const noexcept;
  /// The flag with role `r` on `axis` (0: the table's); nullopt when not described or not read.
  [[nodiscard]] std::optional<bool> flag(FlagRole r, int axis = 0) const noexcept;
  /// True when the flag is described, read and on.
  [[nodiscard]] bool has(FlagRole r, int axis = 0) const noexcept { return flag(r, axis).value_or(false); }
  /// The fault / refusal of an axis (its code register decoded by the description's table).
  [[nodiscard]] std::optional<CodeReading> fault(int axis) const;
  [[nodiscard]] std::optional<CodeReading> refusal(int axis) const;
  /// MODE_ACTUAL as fogrig's mode (nullopt: not read, or a vendor mode without a role).
  [[nodiscard]] std::optional<Mode> mode_actual(int axis) const noexcept;
  /// Every value read on `axis` (0: global), in map order.
  [[nodiscard]] std::vector<NamedValue> named_values(int axis) const;
  /// Names of the flags on, in map order ("ENABLED|AT_RATE" style lists), "-" style left to
  /// the caller.
  [[nodiscard]] std::vector<std::string_view> flags_on(int axis) const;

  /// Stores a decoded register (the codec's side).
  void set(int reg, int axis, std::uint64_t raw, double value);
  void set_flag(int flag, int axis, bool on);
  /// Forgets every value (not the map).
  void clear() noexcept;

 private:
  struct Slot {
    bool have = false;
    std::uint64_t raw = 0;
    double value = 0.0;
  };
  [[nodiscard]] std::size_t slot(int reg, int axis) const noexcept;
  [[nodiscard]] std::size_t flag_slot(int flag, int axis) const noexcept;
  std::shared_ptr<const TableMap> map_;
  std::vector<Slot> values_;        // (axes + 1) x registers
  std::vector<std::int8_t> flags_;  // (axes + 1) x flags: -1 unread, 0, 1
};

/// "UNKNOWN(n)": the name of a code the description does not list.
[[nodiscard]] std::string unknown_code_name(std::int64_t code);

}  // namespace fogrig::devices
