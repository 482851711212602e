#pragma once
/// The `fogrig` subcommands. Each lives in its own cmd_<name>.cpp and registers itself on the
/// CLI11 app through one add_<name>_command() function listed in register_commands(); the
/// commands are thin: parse, call the library, print.
#include <CLI/CLI.hpp>

#include <cstdint>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>

#include "fogrig/drivers/input_checks.hpp"

namespace fogrig::devices {
struct Description;
enum class DescriptionKind : std::uint8_t;
}  // namespace fogrig::devices

namespace fogrig::cli {

/// Exit codes shared by every command (a contract for scripts).
inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure =
    1;                                ///< the command ran and failed (device refused, check failed)
inline constexpr int kExitUsage = 2;  ///< bad arguments, unreadable/unwritable file

/// Thrown by a command to end with a message on stderr and an exit code.
class Failure : public std::runtime_error {
 public:
  Failure(int exit_code, const std::string& message)
      : std::runtime_error(message), exit_code_(exit_code) {}
  [[nodiscard]] int exit_code() const noexcept { return exit_code_; }

 private:
  int exit_code_;
};

/// A `--table-device` / `--gyro-device` option: loads SPEC (a shipped name or a file), prints its
/// diagnostics (FILE:LINE:COLUMN) on stderr, and throws Failure (exit 2) naming the option when it
/// cannot be read, is invalid, or describes another kind of device (device_option.cpp).
devices::Description load_device_option(std::string_view option, const std::string& spec,
                                        devices::DescriptionKind want);

/// Checks of numeric options (CLI11 validators, one implementation: input::number_check): a
/// finite decimal number in the range, or the option is refused (exit 2) with a message naming
/// the option and the value. CLI11's own Range/PositiveNumber let NaN through.
inline CLI::Validator finite_number() {
  return CLI::Validator(input::number_check({}), "FINITE");
}
inline CLI::Validator positive_number() {
  return CLI::Validator(input::number_check({.low = 0.0, .low_open = true}), "POSITIVE");
}
inline CLI::Validator positive_up_to(double high) {
  return CLI::Validator(input::number_check({.low = 0.0, .high = high, .low_open = true}),
                        "in (0, " + CLI::detail::to_string(high) + "]");
}
inline CLI::Validator non_negative_number() {
  return CLI::Validator(input::number_check({.low = 0.0}), "NONNEGATIVE");
}
inline CLI::Validator number_in(double low, double high) {
  return CLI::Validator(input::number_check({.low = low, .high = high}),
                        "in [" + CLI::detail::to_string(low) + ", " +
                            CLI::detail::to_string(high) + "]");
}

/// A duration in seconds: finite, > 0 (>= 0 with zero_ok) and at most 1e9 s (31 years), so that
/// it converts to any std::chrono duration (nanoseconds included) and to sample counts.
inline CLI::Validator duration_s(bool zero_ok = false) {
  return CLI::Validator(input::number_check({.low = 0.0, .high = 1e9, .low_open = !zero_ok}),
                        zero_ok ? "SECONDS >= 0" : "SECONDS > 0");
}
/// A value sent to the table as float32 (docs/protocols.md §2): finite and within float's range.
inline CLI::Validator float32_number(bool non_negative = false) {
  constexpr double kMax = std::numeric_limits<float>::max();
  return CLI::Validator(input::number_check({.low = non_negative ? 0.0 : -kMax, .high = kMax}),
                        non_negative ? "FLOAT32 >= 0" : "FLOAT32");
}

/// What main() hands to the commands: things only the executable may create.
struct Context;

/// Registers every subcommand on `app`.
void register_commands(CLI::App& app, Context& ctx);

// One function per command file.
void add_ports_command(CLI::App& app, Context& ctx);
void add_decode_command(CLI::App& app, Context& ctx);
void add_selfcheck_command(CLI::App& app, Context& ctx);
void add_filter_command(CLI::App& app, Context& ctx);
void add_allan_command(CLI::App& app, Context& ctx);
void add_calibrate_command(CLI::App& app, Context& ctx);
void add_replicate_command(CLI::App& app, Context& ctx);
void add_table_command(CLI::App& app, Context& ctx);
void add_gyro_command(CLI::App& app, Context& ctx);
void add_plan_command(CLI::App& app, Context& ctx);
void add_runs_command(CLI::App& app, Context& ctx);
void add_show_command(CLI::App& app, Context& ctx);
void add_export_command(CLI::App& app, Context& ctx);
void add_recover_command(CLI::App& app, Context& ctx);
void add_migrate_command(CLI::App& app, Context& ctx);
void add_segments_command(CLI::App& app, Context& ctx);
void add_refilter_command(CLI::App& app, Context& ctx);
void add_run_command(CLI::App& app, Context& ctx);
void add_serve_command(CLI::App& app, Context& ctx);
void add_report_command(CLI::App& app, Context& ctx);
void add_devices_command(CLI::App& app, Context& ctx);

}  // namespace fogrig::cli
