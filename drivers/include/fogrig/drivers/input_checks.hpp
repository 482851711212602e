#pragma once
/// Checks of what users hand the tools, shared by the rig (`fogrig`) and the mock
/// (`fogrig-mock`), which have only driver_api in common: numbers given as text (command-line
/// options, CSV fields, query parameters) and files read as one document (plans, device
/// profiles, mock configurations, data files). Header-only, no state.
///
/// Numbers: a field is a decimal number or it is refused; NaN, infinities and values beyond the
/// range of a double are refused with a message saying so (CLI11 and std::strtod would let
/// "nan" through and turn "1e400" into inf). A value too small for a double is its rounding (0
/// or a subnormal), never an error: 1e-400 s is a perfectly good 0 s.
///
/// Documents: only regular files are read, and only up to a size cap, so that a FIFO never
/// hangs a command and /dev/zero never fills the memory (docs/plans.md, "Files").
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <functional>
#include <limits>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>

namespace fogrig::input {

// ---- numbers ------------------------------------------------------------------------------

/// Why a text is not a usable number.
enum class NumberError : std::uint8_t {
  none,
  syntax,        ///< not a decimal number at all ("abc", "", "1,5", "0x10")
  not_finite,    ///< "nan", "inf", "infinity" (any case, any sign)
  out_of_range,  ///< a finite decimal beyond the range of a double (|v| > 1.8e308)
};

struct ParsedNumber {
  double value = 0.0;
  NumberError error = NumberError::none;
  [[nodiscard]] bool ok() const noexcept { return error == NumberError::none; }
};

/// "not a finite number" (syntax, NaN, inf) or "beyond the range of a double (+-1.8e308)".
[[nodiscard]] inline const char* describe(NumberError e) noexcept {
  switch (e) {
    case NumberError::none:
      return "a number";
    case NumberError::syntax:
      return "not a finite number";  // what the tools always said of "abc"
    case NumberError::not_finite:
      return "not a finite number";
    case NumberError::out_of_range:
      return "beyond the range of a double (+-1.8e308)";
  }
  return "not a number";
}

/// The whole of `s` as a decimal number (std::from_chars's general format, plus one leading
/// '+'), see the file comment for what is refused.
[[nodiscard]] inline ParsedNumber parse_number(std::string_view s) noexcept {
  ParsedNumber r;
  if (s.size() >= 2 && s[0] == '+' && s[1] != '-' && s[1] != '+') s.remove_prefix(1);
  if (s.empty()) {
    r.error = NumberError::syntax;
    return r;
  }
  double v = 0.0;
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (p != s.data() + s.size() || ec == std::errc::invalid_argument) {
    r.error = NumberError::syntax;
    return r;
  }
  if (ec == std::errc::result_out_of_range) {
    // Overflow or underflow: from_chars does not say which. The decimal exponent of the first
    // significant digit does (anything near the edges is far beyond 10^300 or below 10^-300).
    std::string_view m = s;
    const bool negative = !m.empty() && m.front() == '-';
    if (negative) m.remove_prefix(1);
    long exponent = 0;
    if (const auto e = m.find_first_of("eE"); e != std::string_view::npos) {
      const auto x = m.substr(e + 1);
      const auto skip = x.size() > 0 && (x[0] == '+') ? 1u : 0u;
      const auto [q, ec2] = std::from_chars(x.data() + skip, x.data() + x.size(), exponent);
      if (ec2 == std::errc::result_out_of_range)
        exponent = x.substr(skip).starts_with('-') ? std::numeric_limits<long>::min() / 2
                                                   : std::numeric_limits<long>::max() / 2;
      m = m.substr(0, e);
    }
    const auto point = std::min(m.find('.'), m.size());
    const auto first = m.find_first_not_of("0.");
    long lead = 0;  // decimal exponent of the first significant digit, before `exponent`
    if (first != std::string_view::npos)
      lead = first < point ? static_cast<long>(point - first) - 1
                           : -static_cast<long>(first - point);
    if (first == std::string_view::npos || lead + exponent < 0) {
      r.value = negative ? -0.0 : 0.0;  // underflow: the rounding to zero
      return r;
    }
    r.error = NumberError::out_of_range;
    return r;
  }
  if (!std::isfinite(v)) {
    r.error = NumberError::not_finite;
    return r;
  }
  r.value = v;
  return r;
}

/// What a number must be, for number_check().
struct NumberRange {
  double low = -std::numeric_limits<double>::max();
  double high = std::numeric_limits<double>::max();
  bool low_open = false;  ///< (low, ...] instead of [low, ...]
};

/// A check in CLI11's validator form (CLI::Validator(check, description)): returns "" when
/// `text` is a finite number in `range`, else the message. One check for every numeric option
/// of `fogrig` (rig/cli/cli.hpp) and `fogrig-mock`.
[[nodiscard]] inline std::function<std::string(std::string&)> number_check(NumberRange range) {
  return [range](std::string& text) -> std::string {
    const ParsedNumber n = parse_number(text);
    if (!n.ok()) return "'" + text + "' is " + describe(n.error);
    const bool below = range.low_open ? !(n.value > range.low) : n.value < range.low;
    if (below || n.value > range.high) {
      char lo[32], hi[32];
      std::snprintf(lo, sizeof lo, "%g", range.low);
      std::snprintf(hi, sizeof hi, "%g", range.high);
      if (range.high == std::numeric_limits<double>::max())
        return "'" + text + "' is not " + (range.low_open ? "> " : ">= ") + lo;
      return "'" + text + "' is not in " + (range.low_open ? "(" : "[") + lo + ", " + hi + "]";
    }
    return {};
  };
}

// ---- documents ----------------------------------------------------------------------------

/// Size caps (docs/plans.md, docs/mock.md, docs/analysis.md say them).
inline constexpr std::uint64_t kMaxTomlBytes = std::uint64_t{16} << 20;     ///< plans, profiles, configs
inline constexpr std::uint64_t kMaxDataFileBytes = std::uint64_t{4} << 30;  ///< CSV records

/// A file that cannot be read as a document. what() is "cannot open 'PATH': REASON" (the file
/// is missing or not permitted) or "cannot read 'PATH': REASON" (not a regular file, too large,
/// an I/O error); code() the errno-like cause (ENOENT, EINVAL for not a regular file, EFBIG).
class DocumentError : public std::system_error {
 public:
  DocumentError(int errno_code, const std::string& verb, std::string path, std::string reason)
      : std::system_error(errno_code, std::generic_category()),
        path_(std::move(path)),
        reason_(std::move(reason)),
        message_(verb + " '" + path_ + "': " + reason_) {}
  [[nodiscard]] const char* what() const noexcept override { return message_.c_str(); }
  [[nodiscard]] const std::string& path() const noexcept { return path_; }
  /// Why, without the path: "No such file or directory", "not a regular file (a FIFO)", ...
  [[nodiscard]] const std::string& reason() const noexcept { return reason_; }

 private:
  std::string path_, reason_, message_;
};

namespace detail {
inline std::string file_type(mode_t m) {
  if (S_ISDIR(m)) return "a directory";
  if (S_ISFIFO(m)) return "a FIFO";
  if (S_ISCHR(m)) return "a character device";
  if (S_ISBLK(m)) return "a block device";
  if (S_ISSOCK(m)) return "a socket";
  return "not a plain file";
}
inline std::string size_text(std::uint64_t bytes) {
  constexpr std::uint64_t kMiB = std::uint64_t{1} << 20, kGiB = std::uint64_t{1} << 30;
  if (bytes >= kGiB && bytes % kGiB == 0) return std::to_string(bytes / kGiB) + " GiB";
  if (bytes >= kMiB && bytes % kMiB == 0) return std::to_string(bytes / kMiB) + " MiB";
  return std::to_string(bytes) + " bytes";
}
}  // namespace detail

/// Opens `path` for reading if it is a regular file of at most `max_bytes` bytes, else throws
/// DocumentError. Never blocks: a FIFO is opened without waiting for a writer, then refused.
/// Returns the descriptor (O_CLOEXEC; the caller closes it).
[[nodiscard]] inline int open_regular(const std::string& path, std::uint64_t max_bytes) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY | O_NONBLOCK);
  if (fd < 0) {
    const int e = errno;
    throw DocumentError(e, "cannot open", path, std::strerror(e));
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    const int e = errno;
    ::close(fd);
    throw DocumentError(e, "cannot read", path, std::strerror(e));
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    throw DocumentError(EINVAL, "cannot read", path,
                        "not a regular file (" + detail::file_type(st.st_mode) + ")");
  }
  if (static_cast<std::uint64_t>(st.st_size) > max_bytes) {
    ::close(fd);
    throw DocumentError(EFBIG, "cannot read", path,
                        std::to_string(st.st_size) + " bytes, more than the " +
                            detail::size_text(max_bytes) + " such a file may have");
  }
  // Regular files ignore O_NONBLOCK; cleared anyway so that the descriptor reads as usual.
  ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) & ~O_NONBLOCK);
  return fd;
}

/// The whole of `path`, a regular file of at most `max_bytes` bytes (see open_regular); a file
/// that grows past the cap while it is read is refused too.
[[nodiscard]] inline std::string read_document(const std::string& path, std::uint64_t max_bytes) {
  const int fd = open_regular(path, max_bytes);
  std::string text;
  char buf[1 << 16];
  for (;;) {
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int e = errno;
      ::close(fd);
      throw DocumentError(e, "cannot read", path, std::strerror(e));
    }
    if (n == 0) break;
    if (text.size() + static_cast<std::size_t>(n) > max_bytes) {
      ::close(fd);
      throw DocumentError(EFBIG, "cannot read", path,
                          "more than the " + detail::size_text(max_bytes) +
                              " such a file may have (it grew while read)");
    }
    text.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fd);
  return text;
}

}  // namespace fogrig::input
