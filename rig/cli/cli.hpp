#pragma once
/// The `fogrig` subcommands. Each lives in its own cmd_<name>.cpp and registers itself on the
/// CLI11 app through one add_<name>_command() function listed in register_commands(); the
/// commands are thin: parse, call the library, print.
#include <CLI/CLI.hpp>

#include <memory>
#include <stdexcept>
#include <string>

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

}  // namespace fogrig::cli
