#pragma once
/// Text configuration commands driven by a loaded description (devices::TextCommands of a
/// devices::FrameFormat, docs/devices.md "Commands"), both sides: the host encodes sets and
/// queries and parses the reply stream (echoes, errors, binary records, and the frames still
/// streaming before configuration mode stops them); the device (the mock) splits the command
/// stream into lines, validates each against the described settings and answers.
///
/// With drivers/descriptions/gyros/kvh-format-a.toml this is byte for byte the KVH command set of
/// kvh_commands.hpp (tests/protocols/described_commands_test.cpp). Pure: no I/O.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "fogrig/devices/frame_format.hpp"
#include "fogrig/protocols/described_frame.hpp"

namespace fogrig::protocols::desc {

/// One command line without its terminator, as the device reads it.
struct TextCommand {
  bool set = false;   ///< a set (else a query)
  std::string name;
  std::string value;  ///< empty for queries
  friend bool operator==(const TextCommand&, const TextCommand&) = default;
};
/// Why the device refused a line: "syntax", "line_too_long", "unknown_command:<n>",
/// "bad_value:<n>", "read_only:<n>" (the text after the error template's {what}).
struct CommandError {
  std::string what;
  friend bool operator==(const CommandError&, const CommandError&) = default;
};
using ParsedCommand = std::variant<TextCommand, CommandError>;

/// Host-side replies.
struct Echo {
  std::string name;
  std::string value;
  friend bool operator==(const Echo&, const Echo&) = default;
};
struct ErrorReply {
  std::string what;
  friend bool operator==(const ErrorReply&, const ErrorReply&) = default;
};
struct BinaryRecord {
  std::string name;                ///< the binary reply's name in the description ("bit")
  std::vector<std::uint8_t> bytes; ///< the whole record, sync and checksum included
  bool checksum_ok = true;
  friend bool operator==(const BinaryRecord&, const BinaryRecord&) = default;
};
using Reply = std::variant<Echo, ErrorReply, BinaryRecord>;

/// The command language of one description. Construct only for a format with commands.
class CommandCodec {
 public:
  explicit CommandCodec(std::shared_ptr<const devices::FrameFormat> format);
  [[nodiscard]] const devices::TextCommands& commands() const noexcept { return *cmd_; }

  // ---- host side ----
  /// The set line, terminator included: "=dr,1000\r\n".
  [[nodiscard]] std::string set(std::string_view name, std::string_view value) const;
  [[nodiscard]] std::string query(std::string_view name) const;
  /// The sets that configure the device for `cfg`, in order: enter, the data rate (when it has
  /// a command), each setting with a command (in name order), leave. Each is confirmed by its
  /// echo (a reply with the same name and value).
  [[nodiscard]] std::vector<std::pair<std::string, std::string>> configure_sets(
      const FrameConfig& cfg) const;
  /// Shortest decimal text of a number: 1000 -> "1000", 2.5 -> "2.5".
  [[nodiscard]] static std::string number(double v);

  // ---- device side ----
  /// Validates one line (terminator removed) against the described commands.
  [[nodiscard]] ParsedCommand parse_line(std::string_view line) const;
  /// "name,value\r\n" (the reply template): the echo of a set, the answer to a query.
  [[nodiscard]] std::string echo(std::string_view name, std::string_view value) const;
  [[nodiscard]] std::string error(std::string_view what) const;
  /// A binary reply record: sync, `payload` in the bytes between, the checksum.
  /// Empty when there is no binary reply of that name or the payload has the wrong size.
  [[nodiscard]] std::vector<std::uint8_t> binary_reply(std::string_view name,
                                                       std::span<const std::uint8_t> payload) const;
  /// Bytes of payload a binary reply carries (length - sync - checksum); 0 when unknown.
  [[nodiscard]] std::size_t binary_payload_size(std::string_view name) const noexcept;

 private:
  std::shared_ptr<const devices::FrameFormat> fmt_;
  const devices::TextCommands* cmd_;
};

/// The device's side of the stream: bytes -> lines (ended by the terminator's last byte, the
/// rest of the terminator stripped), each validated. A line longer than max_line is swallowed
/// to its end and reported once; blank lines are ignored.
class CommandLineParser {
 public:
  explicit CommandLineParser(const CommandCodec& codec) : codec_(&codec) {}
  template <class Sink>
  void feed(std::span<const std::uint8_t> bytes, Sink&& sink) {
    for (const std::uint8_t b : bytes)
      if (auto line = push(b)) sink(static_cast<const ParsedCommand&>(*line));
  }
  std::optional<ParsedCommand> push(std::uint8_t b);

 private:
  const CommandCodec* codec_;
  std::string line_;
  bool overflow_ = false;
};

/// The host's side: what a device sends back after commands. Text lines (echoes, errors),
/// binary records, and the binary frames still streaming (skipped). Chunks may split anywhere.
class ReplyParser {
 public:
  explicit ReplyParser(std::shared_ptr<const devices::FrameFormat> format);
  template <class Sink>
  void feed(std::span<const std::uint8_t> bytes, Sink&& sink) {
    buf_.insert(buf_.end(), bytes.begin(), bytes.end());
    std::size_t pos = 0;
    Reply r;
    while (next(pos, r)) sink(static_cast<const Reply&>(r));
    buf_.erase(buf_.begin(), buf_.begin() + static_cast<std::ptrdiff_t>(pos));
  }
  /// Like feed(), but stops after the first reply for which `stop(const Reply&)` is true and
  /// moves the bytes after it, unparsed, to `rest` (the stream that resumes belongs to the frame
  /// parser). Returns whether it stopped.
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
    buf_.erase(buf_.begin(), buf_.begin() + static_cast<std::ptrdiff_t>(pos));
    return false;
  }
  void clear() noexcept { buf_.clear(); }
  [[nodiscard]] std::uint64_t frames_skipped() const noexcept { return frames_skipped_; }
  [[nodiscard]] std::uint64_t garbage_bytes() const noexcept { return garbage_bytes_; }

 private:
  bool next(std::size_t& pos, Reply& out);
  std::shared_ptr<const devices::FrameFormat> fmt_;
  const devices::TextCommands* cmd_;
  std::vector<std::uint8_t> buf_;
  std::uint64_t frames_skipped_ = 0;
  std::uint64_t garbage_bytes_ = 0;
};

}  // namespace fogrig::protocols::desc
