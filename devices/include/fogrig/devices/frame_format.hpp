#pragma once
/// The model of a gyro's binary frame, as a description file declares it (docs/devices.md,
/// "Gyro frames"): sync bytes and length, the rate channels (1 to 3: a single-axis FOG or an IMU
/// triad) with type, byte order, scale and unit (a rate, or an angle increment per sample),
/// status bits (validity), the sequence counter and its wrap, optional device time and
/// temperature, the checksum and the bytes it covers; device settings that change how fields
/// read (a rotation format, temperature units); optional text configuration commands.
///
/// Plain data, no TOML and no wire code: the loader (description.hpp) fills and checks it,
/// protocols/described_frame.hpp parses and encodes frames with it.
#include <chrono>
#include <cstddef>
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

inline constexpr std::size_t kMaxChannels = 3;
inline constexpr std::size_t kMaxFrameLength = 1024;

/// Checksums a frame (or a binary reply) may carry (docs/devices.md, "Checksums").
enum class ChecksumKind : std::uint8_t {
  crc32_mpeg2,        ///< poly 0x04C11DB7, init 0xFFFFFFFF, no reflection, no final XOR; 4 bytes
  crc16_ccitt_false,  ///< poly 0x1021, init 0xFFFF, no reflection, no final XOR; 2 bytes
  crc16_modbus,       ///< poly 0x8005 reflected (0xA001), init 0xFFFF; 2 bytes
  xor8,               ///< XOR of the bytes; 1 byte
  sum8,               ///< sum of the bytes modulo 256; 1 byte
};
[[nodiscard]] std::string_view to_string(ChecksumKind k) noexcept;
[[nodiscard]] std::optional<ChecksumKind> parse_checksum_kind(std::string_view s) noexcept;
/// Bytes the checksum value occupies.
[[nodiscard]] std::size_t checksum_size(ChecksumKind k) noexcept;

struct Checksum {
  ChecksumKind kind = ChecksumKind::crc32_mpeg2;
  std::size_t at = 0;     ///< offset of the checksum value
  std::size_t first = 0;  ///< first byte covered
  std::size_t last = 0;   ///< last byte covered (inclusive)
  Endian endian = Endian::big;
  SourceRef where;
};

/// A device setting that changes how frames read (KVH's rotfmt, tempunits).
struct Setting {
  std::string name;
  std::vector<std::string> values;
  std::size_t default_index = 0;
  std::string command;  ///< its name in the command templates; "" = not settable
  SourceRef where;
  [[nodiscard]] int find(std::string_view value) const noexcept;
};

/// raw -> engineering (scale, offset) -> canonical (unit).
struct Conversion {
  Scale scale;
  const Unit* unit = &unitless();
  friend bool operator==(const Conversion&, const Conversion&) = default;
};

/// A conversion, fixed or chosen by the value of one setting.
struct Converted {
  int setting = -1;                  ///< index into FrameFormat::settings; -1: fixed
  std::vector<Conversion> by_value;  ///< one per value of the setting (one when fixed)
  /// The conversion for the settings in effect (`values[i]` = value index of setting i).
  [[nodiscard]] const Conversion& at(std::span<const std::size_t> values) const noexcept;
};

/// A field of the frame.
struct Field {
  std::string name;
  std::size_t offset = 0;
  ValueType type = ValueType::u8;
  Endian endian = Endian::big;
  std::uint64_t mask = 0;  ///< integer fields: only these bits (0: all), shifted down
  SourceRef where;
};

/// A rate channel: a rate (unit of dimension rate) or an angle increment over one sample
/// (dimension angle; divided by the sample period, i.e. times the data rate).
struct Channel {
  Field field;
  Converted conv;
};

struct StatusBit {
  enum class Rule : std::uint8_t {
    info,           ///< shown, no effect on validity
    ok_when_set,    ///< the data is valid only while the bit is set
    ok_when_clear,  ///< ... only while it is clear (an error bit)
  };
  std::string name;
  unsigned bit = 0;
  Rule rule = Rule::info;
  int channel = -1;  ///< the channel it concerns; -1: the whole frame
  SourceRef where;
};

/// The frame counter: +1 a frame, wrapping at `modulo` (127 -> 0 for modulo 128).
struct Sequence {
  Field field;
  std::uint64_t modulo = 256;
};

/// The device's clock in the frame, wrapping at `modulo` raw counts.
struct DeviceClock {
  Field field;
  Converted conv;  ///< dimension time
  std::uint64_t modulo = 0;  ///< 0: 2^bits of the field
};

struct RateSpec {
  double default_hz = 1000.0;
  double min_hz = 1.0;
  double max_hz = 10000.0;
  std::vector<double> device_hz;  ///< rates the real device accepts (empty: any in range)
  std::string command;            ///< setting name of the data rate in commands ("" = fixed)
  SourceRef where;
};

struct SerialLink {
  unsigned baud = 115200;
  unsigned bits_per_byte = 10;  ///< on the line: start + 8 data + parity + stop
};

/// A reply that is a binary record, not a text line (KVH's ?bit).
struct BinaryReply {
  std::string name;  ///< the query that asks for it
  std::vector<std::uint8_t> sync;
  std::size_t length = 0;
  std::optional<Checksum> checksum;
  SourceRef where;
};

/// Text configuration commands (docs/devices.md, "Commands"): templates with {name}, {value}
/// and {what}, a line terminator, the echo that confirms a set.
struct TextCommands {
  std::string terminator = "\r\n";
  std::string set = "={name},{value}";
  std::string query = "?{name}";
  std::string reply = "{name},{value}";
  std::string error = "ERROR,{what}";
  /// Sent (as sets) before and after the settings: configuration mode on and off.
  std::optional<std::pair<std::string, std::string>> enter;
  std::optional<std::pair<std::string, std::string>> leave;
  std::size_t max_line = 64;
  std::chrono::milliseconds timeout{500};
  std::vector<BinaryReply> binary;
  SourceRef where;
};

struct FrameFormat {
  std::string name;
  std::string summary;
  std::string file;
  SerialLink link;
  RateSpec rate;
  std::vector<std::uint8_t> sync;
  std::size_t length = 0;
  Endian byte_order = Endian::big;  ///< default of every field
  Checksum checksum;
  std::vector<Channel> channels;  ///< 1..3
  std::optional<Field> status;
  std::vector<StatusBit> status_bits;
  std::optional<Sequence> sequence;
  std::optional<Channel> temperature;  ///< dimension temperature
  std::optional<DeviceClock> time;
  std::vector<Setting> settings;
  std::optional<TextCommands> commands;
  unsigned suspect_after_config = 2;  ///< frames flagged suspect after a configuration change
  SourceRef where;

  [[nodiscard]] int find_setting(std::string_view wanted) const noexcept;
  [[nodiscard]] int find_channel(std::string_view wanted) const noexcept;
  /// Value index of every setting at its default.
  [[nodiscard]] std::vector<std::size_t> default_settings() const;
  /// Line bits a second at `rate_hz` (length x bits_per_byte x rate).
  [[nodiscard]] double bits_per_s(double rate_hz) const noexcept {
    return static_cast<double>(length * link.bits_per_byte) * rate_hz;
  }
};

}  // namespace fogrig::devices
