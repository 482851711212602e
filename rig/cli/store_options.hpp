#pragma once
/// What the store commands (runs, show, export, recover) share: the --db option, opening the
/// database with user-facing errors, run ids. The JSON forms of a run are the library's
/// (fogrig/rig/run_views.hpp: the monitor serves the same), named here for the commands.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "fogrig/rig/run_store.hpp"
#include "fogrig/rig/run_views.hpp"

namespace fogrig::cli {

/// The default run database: fogrig.db in the working directory (a contract).
inline constexpr const char* kDefaultDb = "fogrig.db";

/// Adds `--db PATH` (default fogrig.db).
void add_db_option(CLI::App& sub, std::string& path);

/// Opens an existing run database, read-only unless `write` (recover, refilter): a reader
/// never creates, migrates or checkpoints it. A missing file, an empty one, a file that is not
/// a fogrig database or a newer schema become a Failure with exit code 2 and a message naming
/// the file.
std::unique_ptr<rig::store::RunStore> open_store(const std::string& path, bool write = false);

/// Progress of a long migration on stderr when it is a terminal (nothing otherwise); writers'
/// open_store() uses it.
rig::store::MigrationProgress migration_progress(const std::string& path);

/// Checks the run exists: a Failure with exit code 2 naming it and the database otherwise.
void require_run(rig::store::RunStore& store, rig::store::RunId run);

/// A RUN argument (positional "RUN" or an option such as "--resume"): a run id given as `N` or
/// `run:N`, through the one parser of run references (rig::analysis::parse_run_ref) that every
/// command taking a run uses; anything else is a usage error naming the argument.
CLI::Option* add_run_option(CLI::App& sub, const std::string& name, rig::store::RunId& run,
                            const std::string& description);
CLI::Option* add_run_option(CLI::App& sub, const std::string& name,
                            std::optional<rig::store::RunId>& run, const std::string& description);

using rig::analysis::counters_json;
using rig::analysis::DeviceClock;
using rig::analysis::event_json;
using rig::analysis::filters_json;
using rig::analysis::gap_json;
using rig::analysis::logical_run_json;
using rig::analysis::run_detail_json;
using rig::analysis::run_json;
using rig::analysis::segment_json;
using rig::analysis::store_message;

/// A stored ISO 8601 UTC time as "YYYY-MM-DD HH:MM:SS".
std::string display_time(const std::string& iso);

/// Seconds from nanoseconds, "%.3f".
std::string seconds_text(std::int64_t ns);

}  // namespace fogrig::cli
