#pragma once
/// The run store: one SQLite file (schema in docs/schema.md) holding runs, their segments, raw
/// and filtered samples, table telemetry, events and analysis results, readable with sqlite3 or
/// pandas without fogrig. WAL mode; the schema is versioned (PRAGMA user_version) and migrated
/// when a writer opens it; a database from a newer fogrig is refused.
///
/// Readers (Open::read_only: `runs`, `show`, `serve`, the analyses) open the file read-only:
/// they never create a file or a schema, never migrate (an older schema is read as it is), and
/// never checkpoint the write-ahead log (not even the last connection's checkpoint on close), so
/// a reader leaves the database file's bytes as it found them, a dead writer's log included.
///
/// Threading: a RunStore owns one connection guarded by an internal mutex, so its methods may be
/// called from any thread (a RunRecorder writes through it from its writer thread). Other
/// processes (the monitor, `fogrig show` during a run) open their own RunStore; WAL lets them
/// read while a run is recorded.
///
/// The implementation is split by responsibility (rig/store/): database.cpp (opening, schema,
/// migrations), runs.cpp (runs, segments, events, gaps, counters, telemetry, analysis results),
/// samples.cpp (sample and filter series, envelopes, refilter's writes), export.cpp (CSV),
/// liveness.cpp (writers' liveness, recover).
///
/// Errors: std::system_error with a store_errc (missing file, not a fogrig database, newer
/// schema, unknown run); SQLite::Exception (a std::runtime_error) for SQLite failures.
#include <atomic>
#include <cstdio>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "fogrig/rig/store_liveness.hpp"
#include "fogrig/rig/store_types.hpp"

namespace SQLite {
class Database;
}

namespace fogrig::rig::store {

class RunRecorder;

/// Rows read so far of a migration's `total` (docs/schema.md, "Migrations").
using MigrationProgress = std::function<void(std::int64_t done, std::int64_t total)>;

/// One file written by export_csv.
struct ExportedFile {
  std::string path;
  std::int64_t rows = 0;
};

class RunStore {
 public:
  enum class Open : std::uint8_t {
    create,     ///< create the file (and schema) if missing: writers
    existing,   ///< the file must exist (store_errc::missing_database); migrated: writers
    read_only,  ///< the file must exist and be a fogrig database; nothing written: readers
  };
  /// Opens (and migrates) the database at `path`; ":memory:" gives a private in-memory store.
  /// `progress` hears about a migration that reads every row (schema 3's kept counts).
  explicit RunStore(const std::string& path, Open mode = Open::create,
                    MigrationProgress progress = {});
  ~RunStore();
  RunStore(const RunStore&) = delete;
  RunStore& operator=(const RunStore&) = delete;

  [[nodiscard]] const std::string& path() const noexcept { return path_; }
  /// While `*flag` is true, every statement on this store's connection fails within about a
  /// thousand SQLite VM steps (an SQLite::Exception, SQLITE_INTERRUPT). Another thread may set
  /// the flag at any time, without a lock: for a reader that abandons a long query (the monitor,
  /// when the client that asked has gone or the server stops; docs/monitor.md). nullptr removes
  /// it; the flag must outlive the store or the next call.
  void set_abort_flag(const std::atomic<bool>* flag);
  [[nodiscard]] int schema_version();
  [[nodiscard]] bool read_only() const noexcept { return read_only_; }
  /// PRAGMA integrity_check: "ok" or the problems found.
  [[nodiscard]] std::string integrity_check();

  // ---- runs ----------------------------------------------------------------------------
  /// Inserts a run with status `running`, the wall-clock start and this process as its writer.
  RunId create_run(const NewRun& run);
  /// Ends a running run: status (completed/aborted), reason, end time; open segments become
  /// aborted. Throws store_errc::bad_input when the run is not `running` or status is.
  void finish_run(RunId run, RunStatus status, const std::string& reason = {});
  [[nodiscard]] std::vector<RunInfo> list_runs();
  /// Throws store_errc::unknown_run.
  [[nodiscard]] RunInfo run(RunId run);
  [[nodiscard]] bool has_run(RunId run);
  /// Marks runs left `running` by a dead writer as `interrupted` (and their open segments).
  /// `liveness` is injectable for tests.
  RecoverReport recover(
      const std::function<Liveness(const WriterIdentity&)>& liveness = writer_liveness);

  // ---- reading a run (what refilter, allan, calibrate, segments build on) -----------------
  [[nodiscard]] std::vector<Segment> segments(RunId run);
  [[nodiscard]] std::vector<StoredEvent> events(RunId run);
  /// The run's gaps in sample order (empty for a database of schema 1).
  [[nodiscard]] std::vector<Gap> gaps(RunId run);
  [[nodiscard]] std::vector<FilterInfo> filters(RunId run);
  [[nodiscard]] RunCounters counters(RunId run);
  /// Raw samples in sample order, as columns.
  [[nodiscard]] SampleColumns samples(RunId run, SampleRange range = {});
  /// Streams raw samples in sample order without holding them all; `fn` returns false to stop.
  /// `fn` runs with the store locked: it must not call this RunStore.
  void for_each_sample(RunId run, SampleRange range, const std::function<bool(const Sample&)>& fn);
  /// One filter's values in sample order.
  [[nodiscard]] FilteredColumns filtered(RunId run, const std::string& filter,
                                         SampleRange range = {});
  [[nodiscard]] std::vector<TableTelemetry> telemetry(RunId run);

  // ---- decimated reads (the monitor: plots of long runs without loading every row) ----------
  /// The last sample index of the run, nullopt when it has none (an index lookup).
  [[nodiscard]] std::optional<std::int64_t> last_sample_index(RunId run);
  /// The first sample index whose t_ns >= `t_ns` (binary search over the primary key, relying on
  /// t_ns rising with the index as the recorder writes it); nullopt when every sample is earlier.
  [[nodiscard]] std::optional<std::int64_t> first_sample_at(RunId run, std::int64_t t_ns);
  /// Min/max/mean of the raw rate over `range` in buckets of `bucket_samples` indices, computed
  /// by SQLite (GROUP BY): only the buckets leave the database. bucket_samples >= 1.
  [[nodiscard]] Envelope sample_envelope(RunId run, SampleRange range, std::int64_t bucket_samples);
  /// The same for one filter's values (t_ns left empty: align on `bucket` with the raw one).
  [[nodiscard]] Envelope filtered_envelope(RunId run, const std::string& filter, SampleRange range,
                                           std::int64_t bucket_samples);

  // ---- writing after the run ----------------------------------------------------------------
  /// Adds a filter's values to a stored run (offline re-filtering), in one transaction.
  /// Throws store_errc::bad_input when the run already has a filter with that label.
  void add_filtered(RunId run, const FilterInfo& filter, std::span<const FilteredValue> values);
  std::int64_t add_analysis_result(const AnalysisResult& result);
  [[nodiscard]] std::vector<AnalysisResult> analysis_results(RunId run);

  // ---- export -----------------------------------------------------------------------------
  /// Writes one CSV per table (runs, run_filters, segments, samples, filtered_samples,
  /// table_telemetry, events, analysis_results) holding the run's rows into `dir` (created if
  /// missing, its parent must exist). Refuses (store_errc::export_exists) to overwrite a file
  /// unless `overwrite`. Columns are the table's; NULL is an empty field. All or nothing: the
  /// files are written into a temporary folder and moved into place only when every one is
  /// complete; on any failure (a corrupt database: SQLite::Exception) nothing is left behind.
  std::vector<ExportedFile> export_csv(RunId run, const std::string& dir, bool overwrite = false);

 private:
  friend class RunRecorder;
  void open(Open mode, const MigrationProgress& progress);
  void migrate(const MigrationProgress& progress);
  void close_reader() noexcept;
  std::string path_;
  bool read_only_ = false;
  int version_ = 0;  ///< the schema version as opened (a reader may see an older one)
  std::unique_ptr<SQLite::Database> db_;
  std::mutex mutex_;  ///< guards db_ (the connection is opened without SQLite's own mutex)
};

/// Current UTC wall-clock time, ISO 8601 with milliseconds ("2024-05-01T12:00:00.123Z").
[[nodiscard]] std::string utc_now_iso();

}  // namespace fogrig::rig::store
