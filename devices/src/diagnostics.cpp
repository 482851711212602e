#include "fogrig/devices/diagnostics.hpp"

#include <algorithm>

namespace fogrig::devices {

std::string format_diagnostic(const Diagnostic& d, std::string_view unnamed) {
  std::string out = d.where.file.empty() ? std::string(unnamed) : d.where.file;
  if (d.where.line > 0) {
    // append, not ":" + std::to_string(...): GCC 12's -O3 -Wrestrict false positive (PR105329)
    out.append(":").append(std::to_string(d.where.line));
    if (d.where.column > 0) out.append(":").append(std::to_string(d.where.column));
  }
  out += d.severity == Severity::error ? ": error: " : ": warning: ";
  out += d.message;
  return out;
}

std::size_t error_count(const std::vector<Diagnostic>& diags) noexcept {
  return static_cast<std::size_t>(std::count_if(
      diags.begin(), diags.end(), [](const Diagnostic& d) { return d.severity == Severity::error; }));
}

std::size_t warning_count(const std::vector<Diagnostic>& diags) noexcept {
  return diags.size() - error_count(diags);
}

}  // namespace fogrig::devices
