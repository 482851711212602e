#pragma once
/// KVH ASCII command set (docs/protocols.md §1 "ASCII commands"): text lines ending "\r\n".
/// `=NAME,value` sets, `?NAME` queries, the reply echoes `NAME,value`; `?bit` answers with a
/// binary BIT record; unknown or malformed commands get `ERROR,<what>` and change nothing.
/// Both sides live here: encoders/parsers for the host (driver) and for the device (mock).
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "fogrig/protocols/kvh_frame.hpp"

namespace fogrig::protocols::kvh {

enum class CommandKind : std::uint8_t { set, query };

/// One command line without its terminator.
struct Command {
  CommandKind kind = CommandKind::query;
  std::string name;   ///< e.g. "dr"
  std::string value;  ///< empty for queries
  friend bool operator==(const Command&, const Command&) = default;
};

/// Longest line either side accepts (terminator excluded); longer input is an error.
inline constexpr std::size_t kMaxLineLength = 64;

/// "=name,value\r\n" or "?name\r\n".
[[nodiscard]] std::string encode(const Command& c);

[[nodiscard]] Command cmd_config(bool enter);         ///< =config,1 (enter) / =config,0 (resume)
[[nodiscard]] Command cmd_data_rate(double rate_hz);  ///< =dr,HZ
[[nodiscard]] Command cmd_rotfmt(RotFmt f);           ///< =rotfmt,delta|rate
[[nodiscard]] Command cmd_temp_units(TempUnits u);    ///< =tempunits,C|C_100
[[nodiscard]] Command cmd_query(std::string_view name);  ///< ?name (e.g. dr, rotfmt, tempunits, bit)

/// Shortest decimal text of a rate: 1000 -> "1000", 2.5 -> "2.5".
[[nodiscard]] std::string format_rate(double rate_hz);

// ---- device side -------------------------------------------------------------------------

/// Why a line was refused; `what` is the text after "ERROR,".
struct CommandError {
  std::string what;  ///< "syntax", "line_too_long", "unknown_command:<n>", "bad_value:<n>", "read_only:<n>"
  friend bool operator==(const CommandError&, const CommandError&) = default;
};
using ParsedLine = std::variant<Command, CommandError>;

/// Validates one line (terminator removed) against the command set: names config, dr, rotfmt,
/// tempunits (set and query) and bit (query only); values: config 0|1, dr a number in
/// [kMinRateHz, kMaxRateHz], rotfmt delta|rate, tempunits C|C_100.
[[nodiscard]] ParsedLine parse_command_line(std::string_view line);

/// Splits a byte stream into lines ("\n" or "\r\n") and parses each.
class CommandParser {
 public:
  template <class Sink>
  void feed(std::span<const std::uint8_t> bytes, Sink&& sink) {
    for (const std::uint8_t b : bytes) {
      if (auto line = push(b)) sink(static_cast<const ParsedLine&>(*line));
    }
  }
  /// Feeds one byte; a complete line yields its parse.
  std::optional<ParsedLine> push(std::uint8_t b);

 private:
  std::string line_;
  bool overflow_ = false;
};

/// "name,value\r\n": the device's echo of a set or the answer to a query.
[[nodiscard]] std::string encode_echo(std::string_view name, std::string_view value);
/// "ERROR,what\r\n".
[[nodiscard]] std::string encode_error(std::string_view what);

// ---- BIT (built-in test) reply -----------------------------------------------------------

inline constexpr std::array<std::uint8_t, 4> kBitHeader{0xFE, 0x81, 0x00, 0xAA};
inline constexpr std::size_t kBitReplySize = 11;  ///< header + 6 status + 1 checksum
inline constexpr std::uint8_t kBitAllGood = 0x7F;
using BitStatus = std::array<std::uint8_t, 6>;
using BitReplyBytes = std::array<std::uint8_t, kBitReplySize>;

/// Header, the 6 status bytes, and the checksum (sum mod 256 of all preceding bytes).
[[nodiscard]] BitReplyBytes encode_bit_reply(const BitStatus& status) noexcept;
[[nodiscard]] bool bit_all_good(const BitStatus& status) noexcept;

// ---- host side: the reply stream ---------------------------------------------------------

struct EchoReply {
  std::string name;
  std::string value;
  friend bool operator==(const EchoReply&, const EchoReply&) = default;
};
struct ErrorReply {
  std::string what;
  friend bool operator==(const ErrorReply&, const ErrorReply&) = default;
};
struct BitReply {
  BitStatus status{};
  bool checksum_ok = false;
  friend bool operator==(const BitReply&, const BitReply&) = default;
};
using Reply = std::variant<EchoReply, ErrorReply, BitReply>;

/// Parses what a device sends back after commands: text lines, BIT records, and (until
/// streaming stops) binary frames, which it skips. Chunks may split anywhere.
class ReplyParser {
 public:
  template <class Sink>
  void feed(std::span<const std::uint8_t> bytes, Sink&& sink) {
    buf_.insert(buf_.end(), bytes.begin(), bytes.end());
    std::size_t pos = 0;
    Reply r;
    while (next(pos, r)) sink(static_cast<const Reply&>(r));
    buf_.erase(0, pos);
  }
  /// Like feed(), but stops after the first reply for which `stop(const Reply&)` returns true and
  /// moves the bytes after it, unparsed, to `rest` (what follows the echo of `=config,0` is the
  /// binary stream again and belongs to the frame parser). Returns whether it stopped.
  template <class Stop>
  bool feed_until(std::span<const std::uint8_t> bytes, Stop&& stop, std::vector<std::uint8_t>& rest) {
    buf_.insert(buf_.end(), bytes.begin(), bytes.end());
    std::size_t pos = 0;
    Reply r;
    while (next(pos, r)) {
      if (stop(static_cast<const Reply&>(r))) {
        rest.assign(buf_.begin() + static_cast<std::ptrdiff_t>(pos), buf_.end());
        buf_.clear();
        return true;
      }
    }
    buf_.erase(0, pos);
    return false;
  }
  /// Forgets buffered bytes (a new command session).
  void clear() noexcept { buf_.clear(); }
  /// Binary frames skipped (streaming had not stopped yet).
  [[nodiscard]] std::uint64_t frames_skipped() const noexcept { return frames_skipped_; }
  /// Bytes that were neither a line, a BIT record nor a frame.
  [[nodiscard]] std::uint64_t garbage_bytes() const noexcept { return garbage_bytes_; }

 private:
  bool next(std::size_t& pos, Reply& out);
  std::string buf_;  // raw bytes, not text
  std::uint64_t frames_skipped_ = 0;
  std::uint64_t garbage_bytes_ = 0;
};

}  // namespace fogrig::protocols::kvh
