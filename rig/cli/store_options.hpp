#pragma once
/// What the store commands (runs, show, export, recover) share: the --db option, opening the
/// database with user-facing errors, run ids, and the JSON form of a run.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <memory>
#include <string>
#include <vector>

#include "fogrig/rig/run_store.hpp"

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

/// Run metadata as JSON (without the plan and profile texts unless `with_texts`).
nlohmann::json run_json(const rig::store::RunInfo& r, bool with_texts);

/// The JSON forms `fogrig show --json` prints (and the monitor's /api/runs/{id} serves).
nlohmann::json segment_json(const rig::store::Segment& s);
nlohmann::json event_json(const rig::store::StoredEvent& e);
nlohmann::json gap_json(const rig::store::Gap& g);
nlohmann::json counters_json(const rig::store::RunCounters& c);
nlohmann::json filters_json(const std::vector<rig::store::FilterInfo>& filters);

/// A stored ISO 8601 UTC time as "YYYY-MM-DD HH:MM:SS".
std::string display_time(const std::string& iso);

/// The message of a store error without the category's text appended by std::system_error.
std::string store_message(const std::system_error& e);

/// Seconds from nanoseconds, "%.3f".
std::string seconds_text(std::int64_t ns);

}  // namespace fogrig::cli
