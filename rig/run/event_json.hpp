#pragma once
/// The `details` of the runner's events (store::Event::details_json) through nlohmann::json:
/// strings escaped as JSON requires (control characters as \uXXXX, not dropped), keys in the
/// order written (ordered_json), invalid UTF-8 replaced rather than thrown on. The store, `fogrig
/// refilter` (hint events: base_sample, acknowledged) and the monitor read these keys.
#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <string>

namespace fogrig::rig {

using DetailsJson = nlohmann::ordered_json;

/// The JSON text of an event's details.
[[nodiscard]] inline std::string details_text(const DetailsJson& j) {
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

/// `v` rounded as printf's `%.<decimals>f` prints it: the value an event has always carried for
/// a figure given to a fixed number of decimals (device_ms: 1, wall_ms: 6).
[[nodiscard]] inline double fixed_decimals(double v, int decimals) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  return std::strtod(b, nullptr);
}

/// A duration in ms as the runner's messages give it: one decimal ("12.5").
[[nodiscard]] inline std::string format_ms(double ms) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f", ms);
  return b;
}

}  // namespace fogrig::rig
