#pragma once
/// What the store commands (runs, show, export, recover) share: the --db option, opening the
/// database with user-facing errors, run ids, and the JSON form of a run.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdint>
#include <memory>
#include <optional>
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

/// A RUN argument (positional "RUN" or an option such as "--resume"): a run id given as `N` or
/// `run:N`, through the one parser of run references (rig::analysis::parse_run_ref) that every
/// command taking a run uses; anything else is a usage error naming the argument.
CLI::Option* add_run_option(CLI::App& sub, const std::string& name, rig::store::RunId& run,
                            const std::string& description);
CLI::Option* add_run_option(CLI::App& sub, const std::string& name,
                            std::optional<rig::store::RunId>& run, const std::string& description);

/// Run metadata as JSON (without the plan and profile texts unless `with_texts`).
nlohmann::json run_json(const rig::store::RunInfo& r, bool with_texts);

/// Device time [s] since a run's first sample, of its sample indices: the experiment's clock,
/// which `show`, the report and the live views show (host times `t_ns` are wall time since the
/// start; they differ from it by the arrival latency, and by the factor with --speed).
class DeviceClock {
 public:
  DeviceClock(rig::store::RunStore& store, rig::store::RunId run);
  /// The device time of the sample (an index one past the last: the last plus one period);
  /// empty without an index or samples.
  [[nodiscard]] std::optional<double> at(std::optional<std::int64_t> sample_index) const;
  /// The same for a device_t_ns read from the samples table.
  [[nodiscard]] double of(std::int64_t device_t_ns) const;
  [[nodiscard]] bool has_samples() const noexcept { return origin_ns_.has_value(); }

 private:
  rig::store::RunStore* store_;
  rig::store::RunId run_;
  std::optional<std::int64_t> origin_ns_, last_ns_;
  std::int64_t last_index_ = -1;
  double period_s_ = 0.0;
};

/// The JSON forms `fogrig show --json` prints (and the monitor's /api/runs/{id} serves): each
/// time has its host value (`*_t_ns`) and its device time (`*_device_s`, `device_t_s`).
nlohmann::json segment_json(const rig::store::Segment& s, const DeviceClock& clock);
nlohmann::json event_json(const rig::store::StoredEvent& e, const DeviceClock& clock);
/// A gap (table gaps) as JSON, with the device time of its first missing frame.
nlohmann::json gap_json(const rig::store::Gap& g, const DeviceClock& clock);
nlohmann::json counters_json(const rig::store::RunCounters& c);
nlohmann::json filters_json(const std::vector<rig::store::FilterInfo>& filters);
/// {"root", "runs": [{"run_id", "status", "status_reason", "step_count", "first_step",
/// "segments", "segments_complete"}...]} of the logical run `run` belongs to (a run and its
/// resumptions, store::logical_run()).
nlohmann::json logical_run_json(rig::store::RunStore& store, rig::store::RunId run);
/// Everything `fogrig show RUN --json` prints and /api/runs/{id} serves: run, filters,
/// counters, segments, events, gaps, logical_run, time_base.
nlohmann::json run_detail_json(rig::store::RunStore& store, rig::store::RunId run);

/// A stored ISO 8601 UTC time as "YYYY-MM-DD HH:MM:SS".
std::string display_time(const std::string& iso);

/// The message of a store error without the category's text appended by std::system_error.
std::string store_message(const std::system_error& e);

/// Seconds from nanoseconds, "%.3f".
std::string seconds_text(std::int64_t ns);

}  // namespace fogrig::cli
