#pragma once
/// Device descriptions: loading and checking the TOML files that describe a Modbus table's
/// register map or a gyro's binary frame (docs/devices.md), and the descriptions shipped with
/// fogrig (drivers/descriptions/, embedded in the executables).
///
/// Everything is checked at load, before anything talks to a device: syntax, unknown keys
/// (with a "did you mean"), types, ranges, registers that overlap or leave their block, block
/// and write sizes against the Modbus limits (125 registers a read, 123 a write), roles and
/// units, fields that overlap or leave the frame, the checksum's coverage. Every problem is
/// reported with its FILE:LINE:COLUMN, as `fogrig plan check` does. Thread-safe (no shared state).
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "fogrig/devices/diagnostics.hpp"
#include "fogrig/devices/frame_format.hpp"
#include "fogrig/devices/table_map.hpp"

namespace fogrig::devices {

enum class DescriptionKind : std::uint8_t {
  table,  ///< `kind = "modbus-table"`
  gyro,   ///< `kind = "gyro-frame"`
};
/// "modbus-table", "gyro-frame".
[[nodiscard]] std::string_view to_string(DescriptionKind k) noexcept;

/// One loaded description: exactly one of `table` / `gyro` is set.
struct Description {
  DescriptionKind kind = DescriptionKind::table;
  std::string name;
  std::string summary;
  std::string path;  ///< the file, or "shipped:NAME"
  std::string text;  ///< verbatim (stored with a run)
  std::shared_ptr<const TableMap> table;
  std::shared_ptr<const FrameFormat> gyro;
};

struct LoadResult {
  std::optional<Description> description;  ///< set when the text parsed and has no errors
  std::vector<Diagnostic> diagnostics;     ///< in file order, errors and warnings
  [[nodiscard]] std::size_t error_count() const noexcept { return devices::error_count(diagnostics); }
  [[nodiscard]] std::size_t warning_count() const noexcept {
    return devices::warning_count(diagnostics);
  }
  [[nodiscard]] bool ok() const noexcept { return description.has_value() && error_count() == 0; }
};

/// Checks description text; `path` names it in diagnostics.
[[nodiscard]] LoadResult parse_description(std::string_view text, const std::string& path);
/// Reads and checks a file. Throws std::system_error when it cannot be read.
[[nodiscard]] LoadResult load_description_file(const std::string& path);

/// A description shipped with fogrig (drivers/descriptions/tables/*.toml, gyros/*.toml).
struct Shipped {
  std::string_view name;  ///< the file name without .toml: "fogrig-v1"
  std::string_view path;  ///< in the source tree: "drivers/descriptions/tables/fogrig-v1.toml"
  std::string_view text;
};
[[nodiscard]] std::span<const Shipped> shipped_descriptions() noexcept;
[[nodiscard]] const Shipped* find_shipped(std::string_view name) noexcept;
/// True when `spec` names a shipped description rather than a file: no '/' and no ".toml".
[[nodiscard]] bool is_shipped_name(std::string_view spec) noexcept;

/// A shipped name or a path (relative paths against `base_dir`, e.g. the plan's directory).
/// An unknown shipped name is an error diagnostic (with a "did you mean"); an unreadable file
/// throws std::system_error.
[[nodiscard]] LoadResult load_description(std::string_view spec, const std::string& base_dir = {});

/// The shipped descriptions fogrig falls back to, loaded once (a shipped file that fails its
/// own check is a build defect: std::logic_error).
[[nodiscard]] std::shared_ptr<const TableMap> shipped_table(std::string_view name);
[[nodiscard]] std::shared_ptr<const FrameFormat> shipped_gyro(std::string_view name);
inline constexpr std::string_view kDefaultTable = "fogrig-v1";
inline constexpr std::string_view kDefaultGyro = "kvh-format-a";

/// A few lines saying what a description describes (`fogrig devices check`).
[[nodiscard]] std::string summary_text(const Description& d);

}  // namespace fogrig::devices
