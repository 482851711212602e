#pragma once
/// Where a problem is and what it is: the FILE:LINE:COLUMN diagnostics every checked input of
/// fogrig reports (experiment plans, device descriptions). Plain data, no TOML types.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace fogrig::devices {

/// A place in a file. Line and column are 1-based; 0 means unknown.
struct SourceRef {
  std::string file;
  int line = 0;
  int column = 0;
  friend bool operator==(const SourceRef&, const SourceRef&) = default;
};

enum class Severity : std::uint8_t { error, warning };

struct Diagnostic {
  Severity severity = Severity::error;
  SourceRef where;
  std::string message;
};

/// "FILE:LINE:COLUMN: error: message" (line/column omitted when unknown; `unnamed` stands for
/// an empty file name).
[[nodiscard]] std::string format_diagnostic(const Diagnostic& d, std::string_view unnamed = "<input>");

[[nodiscard]] std::size_t error_count(const std::vector<Diagnostic>& diags) noexcept;
[[nodiscard]] std::size_t warning_count(const std::vector<Diagnostic>& diags) noexcept;

}  // namespace fogrig::devices
