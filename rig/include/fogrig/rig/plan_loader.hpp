#pragma once
/// Loading and checking experiment plans (TOML, docs/plans.md). Everything is checked before
/// anything moves: syntax, unknown keys (with a "did you mean"), types, required fields, rates
/// and accelerations against the plan's limits, positions against cable-wrap ranges over the
/// whole expanded sequence, and the gyro link budget. Every problem found is reported, each with
/// its file, line and column. Thread-safe (no shared state).
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "fogrig/rig/plan.hpp"

namespace fogrig::rig::plan {

using devices::Diagnostic;
using devices::Severity;

/// "FILE:LINE:COLUMN: error: message" (line/column omitted when unknown).
[[nodiscard]] std::string format(const Diagnostic& d);

/// A problem with one filter parameter, found by the filter registry's hook.
struct ParamIssue {
  std::string key;  ///< the parameter ("" = the filter as a whole)
  std::string message;
};

/// The filter registry's names (filters::filter_names()): the types a plan may use.
[[nodiscard]] const std::vector<std::string>& default_filter_types();

/// Checks a filter's parameters with the filter registry (filters::params_from_map), one key at
/// a time so that every bad key is reported, then all together (cross-parameter limits).
/// `fs_hz` is the gyro's data rate, which the runner passes to the filter as `fs_hz`.
[[nodiscard]] std::vector<ParamIssue> check_with_registry(const FilterSpec& f, double fs_hz);

struct LoadOptions {
  /// Accepted filter types; an unknown type is an error with a "did you mean".
  std::vector<std::string> filter_types = default_filter_types();
  /// Checks a filter's parameter keys and values; its issues become errors at the parameter's
  /// position. Given the filter and the gyro's data rate [Hz]. Empty: values' syntax only.
  std::function<std::vector<ParamIssue>(const FilterSpec&, double fs_hz)> check_filter =
      check_with_registry;
  /// Generators may not expand to more steps than this (a typo in `count` must not hang).
  std::size_t max_steps = 100000;
};

struct LoadResult {
  /// Present whenever the file parsed and its steps could be expanded, errors or not (so
  /// `plan check` can show the step list). Run it only when ok().
  std::optional<Plan> plan;
  std::vector<Diagnostic> diagnostics;  ///< in file order, errors and warnings

  [[nodiscard]] std::size_t error_count() const noexcept;
  [[nodiscard]] std::size_t warning_count() const noexcept;
  [[nodiscard]] bool ok() const noexcept { return plan.has_value() && error_count() == 0; }
};

/// Reads and checks a plan file. A device profile it names is read relative to the plan's
/// directory. Does not throw for problems in the plan (they are diagnostics); throws
/// std::system_error (input::DocumentError: what() names the file and why) when the file cannot
/// be read, is not a regular file or is larger than 16 MiB; a profile that cannot be read so is
/// a diagnostic.
[[nodiscard]] LoadResult load_plan_file(const std::string& path, const LoadOptions& options = {});

/// Checks plan text; `path` names it in diagnostics and resolves a relative profile path.
[[nodiscard]] LoadResult parse_plan(std::string_view text, const std::string& path,
                                    const LoadOptions& options = {});

/// Endpoints the runner substitutes for the plan's (e.g. `fogrig run --mock` points the plan
/// at the mock it started).
struct EndpointOverrides {
  std::optional<std::string> table_tcp;  ///< "HOST:PORT": switches the table to TCP
  std::optional<std::string> table_rtu;  ///< serial device: switches the table to RTU
  std::optional<std::string> gyro_port;
  std::optional<unsigned> gyro_baud;
};

/// Applies the overrides to the plan's devices. Throws std::invalid_argument for a malformed
/// HOST:PORT or for both table_tcp and table_rtu. Re-check the devices with check_devices().
void apply_overrides(Plan& plan, const EndpointOverrides& overrides);

/// A gyro description that does not fit: what() is "FILE:LINE:COLUMN: reason".
struct GyroDeviceError : std::invalid_argument {
  GyroDeviceError(SourceRef w, const std::string& full, std::string why)
      : std::invalid_argument(full), where(std::move(w)), reason(std::move(why)) {}
  SourceRef where;
  std::string reason;
};

/// Makes `spec` (a shipped name or a path, relative paths against `base_dir`) the plan's gyro
/// description, and resolves [mounting] channel against it. Returns notes (the keys the
/// description makes moot); throws GyroDeviceError with FILE:LINE:COLUMN (the spec's
/// `where`, or the channel's) for a description that does not load or lacks the channel.
std::vector<std::string> apply_gyro_device(Plan& plan, const std::string& spec,
                                           const std::string& base_dir, const SourceRef& where);
/// Resolves [mounting] channel against the plan's gyro description (the only one when it has
/// one channel); throws GyroDeviceError naming the file and line.
void resolve_gyro_channel(Plan& plan);

/// The device checks of the loader (gyro link budget, data rate) on a plan as it is now, e.g.
/// after apply_overrides. Diagnostics carry no file position.
[[nodiscard]] std::vector<Diagnostic> check_devices(const Plan& plan);

/// `--table-device SPEC` (fogrig run): the table map description the run uses instead of the
/// plan's (a shipped name, or a file relative to the working directory), its unit id and RTU
/// settings with it, and the plan checked against it. Returns the diagnostics (errors name
/// `--table-device`); the plan is changed only when there are no errors.
[[nodiscard]] std::vector<Diagnostic> use_table_description(Plan& plan, const std::string& spec);
/// What fogrig-mock's `--table-device` needs to serve the plan's table description: the
/// shipped name, or the file it was loaded from; "" for the default fogrig-v1.
[[nodiscard]] std::string table_description_argument(const Plan& plan);

/// Parses "HOST:PORT" (IPv4, a name, or "[v6]:port"; drivers::parse_host_port, the one grammar
/// of endpoints: fogrig/drivers/host_port.hpp); nullopt when malformed or port is 0.
[[nodiscard]] std::optional<std::pair<std::string, std::uint16_t>> parse_host_port(
    std::string_view text);

}  // namespace fogrig::rig::plan
