// Runs and the small tables that describe them: creating and ending runs, listing them, their
// segments, events, gaps, filters, counters, telemetry and analysis results.
#include <SQLiteCpp/Database.h>
#include <SQLiteCpp/Statement.h>
#include <SQLiteCpp/Transaction.h>

#include <chrono>
#include <cmath>
#include <ctime>

#include "fogrig/protocols/turntable_map.hpp"
#include "fogrig/rig/run_store.hpp"
#include "store_internal.hpp"
#include "store_sql.hpp"

namespace fogrig::rig::store {

using detail::bind_opt;
using detail::bind_text_or_null;
using detail::fail;
using detail::opt_f64;
using detail::opt_i64;
using detail::require_run;
using detail::text;

namespace {

SegmentStatus parse_segment_status(const std::string& s) {
  if (s == "complete") return SegmentStatus::complete;
  if (s == "aborted") return SegmentStatus::aborted;
  if (s == "interrupted") return SegmentStatus::interrupted;
  return SegmentStatus::open;
}

Severity parse_severity(const std::string& s) {
  if (s == "warning") return Severity::warning;
  if (s == "error") return Severity::error;
  return Severity::info;
}

// The stored name of a register enum back to its code (the names are protocols/'s to_string).
template <class Code>
std::uint16_t code_by_name(const std::string& name) {
  for (std::uint16_t c = 0; c < 256; ++c)
    if (protocols::turntable::to_string(static_cast<Code>(c)) == name) return c;
  return 0;
}

}  // namespace

constexpr const char* kRunColumnsV1 =
    "run_id, campaign, plan_name, plan_path, plan_text, profile_path, profile_text, devices_json, "
    "software_version, git_revision, gyro_rate_hz, step_count, started_at, ended_at, status, "
    "status_reason, resume_of, writer_host, writer_pid, writer_boot_id, writer_start_time, "
    "sample_count, last_t_ns";
// Schema 2 added the not-stored counts; a reader of a schema-1 file selects zeros instead.
std::string detail::run_columns(int version) {
  return std::string(kRunColumnsV1) +
         (version >= 2 ? ", samples_not_stored, rows_not_stored" : ", 0, 0");
}

RunInfo detail::read_run(SQLite::Statement& q) {
  RunInfo r;
  r.run_id = q.getColumn(0).getInt64();
  r.campaign = text(q.getColumn(1));
  r.plan_name = text(q.getColumn(2));
  r.plan_path = text(q.getColumn(3));
  r.plan_text = text(q.getColumn(4));
  r.profile_path = text(q.getColumn(5));
  r.profile_text = text(q.getColumn(6));
  r.devices_json = text(q.getColumn(7));
  r.software_version = text(q.getColumn(8));
  r.git_revision = text(q.getColumn(9));
  r.gyro_rate_hz = q.getColumn(10).isNull() ? 0.0 : q.getColumn(10).getDouble();
  r.step_count = q.getColumn(11).getInt64();
  r.started_at = text(q.getColumn(12));
  r.ended_at = text(q.getColumn(13));
  r.status = parse_run_status(text(q.getColumn(14))).value_or(RunStatus::running);
  r.status_reason = text(q.getColumn(15));
  r.resume_of = opt_i64(q.getColumn(16));
  r.writer.host = text(q.getColumn(17));
  r.writer.pid = q.getColumn(18).isNull() ? 0 : q.getColumn(18).getInt64();
  r.writer.boot_id = text(q.getColumn(19));
  r.writer.start_time = q.getColumn(20).isNull() ? 0 : q.getColumn(20).getInt64();
  r.sample_count = q.getColumn(21).getInt64();
  r.last_t_ns = opt_i64(q.getColumn(22));
  r.samples_not_stored = q.getColumn(23).getInt64();
  r.rows_not_stored = q.getColumn(24).getInt64();
  return r;
}

bool detail::run_exists(SQLite::Database& db, RunId run) {
  SQLite::Statement q(db, "SELECT 1 FROM runs WHERE run_id = ?");
  q.bind(1, static_cast<std::int64_t>(run));
  return q.executeStep();
}

void detail::require_run(SQLite::Database& db, RunId run) {
  if (!run_exists(db, run)) fail(store_errc::unknown_run, "no run " + std::to_string(run));
}

const char* to_string(RunStatus s) noexcept {
  switch (s) {
    case RunStatus::running:
      return "running";
    case RunStatus::completed:
      return "completed";
    case RunStatus::aborted:
      return "aborted";
    case RunStatus::interrupted:
      return "interrupted";
  }
  return "?";
}

std::optional<RunStatus> parse_run_status(std::string_view s) noexcept {
  if (s == "running") return RunStatus::running;
  if (s == "completed") return RunStatus::completed;
  if (s == "aborted") return RunStatus::aborted;
  if (s == "interrupted") return RunStatus::interrupted;
  return std::nullopt;
}

const char* to_string(SegmentStatus s) noexcept {
  switch (s) {
    case SegmentStatus::open:
      return "open";
    case SegmentStatus::complete:
      return "complete";
    case SegmentStatus::aborted:
      return "aborted";
    case SegmentStatus::interrupted:
      return "interrupted";
  }
  return "?";
}

const char* to_string(Severity s) noexcept {
  switch (s) {
    case Severity::info:
      return "info";
    case Severity::warning:
      return "warning";
    case Severity::error:
      return "error";
  }
  return "?";
}

std::string utc_now_iso() {
  const auto now = std::chrono::system_clock::now();
  const auto ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count();
  const std::time_t secs = static_cast<std::time_t>(ms / 1000);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[96];  // room for any int the format could print (the compiler checks the worst case)
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec,
                static_cast<int>(ms % 1000));
  return buf;
}
// ---- runs --------------------------------------------------------------------------------------

RunId RunStore::create_run(const NewRun& r) {
  std::lock_guard lk(mutex_);
  const WriterIdentity w = current_writer();
  const std::string now = utc_now_iso();
  SQLite::Transaction tx(*db_);
  if (r.resume_of) require_run(*db_, *r.resume_of);
  SQLite::Statement ins(
      *db_,
      "INSERT INTO runs (campaign, plan_name, plan_path, plan_text, profile_path, "
      "profile_text, devices_json, software_version, git_revision, gyro_rate_hz, "
      "step_count, started_at, status, resume_of, writer_host, writer_pid, "
      "writer_boot_id, writer_start_time) "
      "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, 'running', ?, ?, ?, ?, ?)");
  bind_text_or_null(ins, 1, r.campaign);
  ins.bind(2, r.plan_name);
  bind_text_or_null(ins, 3, r.plan_path);
  ins.bind(4, r.plan_text);
  bind_text_or_null(ins, 5, r.profile_path);
  bind_text_or_null(ins, 6, r.profile_text);
  ins.bind(7, r.devices_json.empty() ? std::string("{}") : r.devices_json);
  ins.bind(8, r.software_version);
  ins.bind(9, r.git_revision);
  detail::bind_real(ins, 10, r.gyro_rate_hz);
  ins.bind(11, static_cast<std::int64_t>(r.step_count));
  ins.bind(12, now);
  bind_opt(ins, 13, r.resume_of);
  ins.bind(14, w.host);
  ins.bind(15, static_cast<std::int64_t>(w.pid));
  ins.bind(16, w.boot_id);
  ins.bind(17, static_cast<std::int64_t>(w.start_time));
  ins.exec();
  const RunId id = db_->getLastInsertRowid();
  SQLite::Statement f(
      *db_,
      "INSERT INTO run_filters (run_id, filter, filter_index, type, params_json, source, "
      "created_at) VALUES (?, ?, ?, ?, ?, ?, ?)");
  std::int64_t index = 0;
  for (const auto& fi : r.filters) {
    f.bind(1, static_cast<std::int64_t>(id));
    f.bind(2, fi.filter);
    f.bind(3, index++);
    f.bind(4, fi.type);
    f.bind(5, fi.params_json.empty() ? std::string("{}") : fi.params_json);
    f.bind(6, fi.source.empty() ? std::string("live") : fi.source);
    f.bind(7, now);
    f.exec();
    f.reset();
  }
  tx.commit();
  return id;
}

void detail::finish_run_in(SQLite::Database& db, RunId run, RunStatus status,
                           const std::string& reason) {
  if (status != RunStatus::completed && status != RunStatus::aborted)
    fail(store_errc::bad_input,
         "a run ends completed or aborted, not " + std::string(to_string(status)));
  SQLite::Statement q(db, "SELECT status FROM runs WHERE run_id = ?");
  q.bind(1, static_cast<std::int64_t>(run));
  if (!q.executeStep()) fail(store_errc::unknown_run, "no run " + std::to_string(run));
  const std::string current = q.getColumn(0).getString();
  if (current != "running")
    fail(store_errc::bad_input, "run " + std::to_string(run) + " is " + current + ", not running");
  SQLite::Statement up(
      db, "UPDATE runs SET status = ?, status_reason = ?, ended_at = ? WHERE run_id = ?");
  up.bind(1, std::string(to_string(status)));
  bind_text_or_null(up, 2, reason);
  up.bind(3, utc_now_iso());
  up.bind(4, static_cast<std::int64_t>(run));
  up.exec();
  SQLite::Statement seg(
      db, "UPDATE segments SET status = 'aborted' WHERE run_id = ? AND status = 'open'");
  seg.bind(1, static_cast<std::int64_t>(run));
  seg.exec();
}

void RunStore::finish_run(RunId run, RunStatus status, const std::string& reason) {
  std::lock_guard lk(mutex_);
  SQLite::Transaction tx(*db_);
  detail::finish_run_in(*db_, run, status, reason);
  tx.commit();
}

std::vector<RunInfo> RunStore::list_runs() {
  std::lock_guard lk(mutex_);
  SQLite::Statement q(*db_,
                      "SELECT " + detail::run_columns(version_) + " FROM runs ORDER BY run_id");
  std::vector<RunInfo> out;
  while (q.executeStep()) out.push_back(detail::read_run(q));
  return out;
}

RunInfo RunStore::run(RunId run) {
  std::lock_guard lk(mutex_);
  SQLite::Statement q(*db_,
                      "SELECT " + detail::run_columns(version_) + " FROM runs WHERE run_id = ?");
  q.bind(1, static_cast<std::int64_t>(run));
  if (!q.executeStep())
    fail(store_errc::unknown_run, "no run " + std::to_string(run) + " in '" + path_ + "'");
  return detail::read_run(q);
}

bool RunStore::has_run(RunId run) {
  std::lock_guard lk(mutex_);
  return detail::run_exists(*db_, run);
}

// ---- reading -----------------------------------------------------------------------------------

std::vector<Segment> RunStore::segments(RunId run) {
  std::lock_guard lk(mutex_);
  require_run(*db_, run);
  SQLite::Statement q(*db_,
                      "SELECT segment_index, step_index, kind, axis, commanded_rate_dps, "
                      "commanded_position_deg, input_axis_rate_dps, label, description, "
                      "settle_start_index, settle_start_t_ns, dwell_start_index, dwell_start_t_ns, "
                      "dwell_end_index, dwell_end_t_ns, status, " +
                          std::string(version_ >= 2 ? "dwell_gaps, dwell_gap_frames" : "0, 0") +
                          " FROM segments WHERE run_id = ? ORDER BY segment_index");
  q.bind(1, static_cast<std::int64_t>(run));
  std::vector<Segment> out;
  while (q.executeStep()) {
    Segment s;
    s.run_id = run;
    s.segment_index = q.getColumn(0).getInt64();
    s.step_index = q.getColumn(1).getInt64();
    s.kind = text(q.getColumn(2));
    if (auto a = opt_i64(q.getColumn(3))) s.axis = static_cast<int>(*a);
    s.commanded_rate_dps = opt_f64(q.getColumn(4));
    s.commanded_position_deg = opt_f64(q.getColumn(5));
    s.input_axis_rate_dps = opt_f64(q.getColumn(6));
    s.label = text(q.getColumn(7));
    s.description = text(q.getColumn(8));
    s.settle_start_index = opt_i64(q.getColumn(9));
    s.settle_start_t_ns = opt_i64(q.getColumn(10));
    s.dwell_start_index = opt_i64(q.getColumn(11));
    s.dwell_start_t_ns = opt_i64(q.getColumn(12));
    s.dwell_end_index = opt_i64(q.getColumn(13));
    s.dwell_end_t_ns = opt_i64(q.getColumn(14));
    s.status = parse_segment_status(text(q.getColumn(15)));
    s.dwell_gaps = q.getColumn(16).getInt64();
    s.dwell_gap_frames = q.getColumn(17).getInt64();
    out.push_back(std::move(s));
  }
  return out;
}

std::vector<StoredEvent> RunStore::events(RunId run) {
  std::lock_guard lk(mutex_);
  require_run(*db_, run);
  SQLite::Statement q(*db_,
                      "SELECT event_id, t_ns, sample_index, kind, severity, message, details_json "
                      "FROM events WHERE run_id = ? ORDER BY t_ns, event_id");
  q.bind(1, static_cast<std::int64_t>(run));
  std::vector<StoredEvent> out;
  while (q.executeStep()) {
    StoredEvent e;
    e.event_id = q.getColumn(0).getInt64();
    e.t_ns = q.getColumn(1).getInt64();
    e.sample_index = opt_i64(q.getColumn(2));
    e.kind = text(q.getColumn(3));
    e.severity = parse_severity(text(q.getColumn(4)));
    e.message = text(q.getColumn(5));
    e.details_json = text(q.getColumn(6));
    out.push_back(std::move(e));
  }
  return out;
}

std::vector<Gap> RunStore::gaps(RunId run) {
  std::lock_guard lk(mutex_);
  require_run(*db_, run);
  std::vector<Gap> out;
  if (version_ < 2) return out;
  SQLite::Statement q(*db_,
                      "SELECT gap_index, segment_index, sample_index, frames_missed, "
                      "device_start_t_ns, device_end_t_ns, t_ns, phase, action FROM gaps "
                      "WHERE run_id = ? ORDER BY sample_index, gap_index");
  q.bind(1, static_cast<std::int64_t>(run));
  while (q.executeStep()) {
    Gap g;
    g.gap_index = q.getColumn(0).getInt64();
    g.segment_index = opt_i64(q.getColumn(1));
    g.sample_index = q.getColumn(2).getInt64();
    g.frames_missed = q.getColumn(3).getInt64();
    g.device_start_t_ns = q.getColumn(4).getInt64();
    g.device_end_t_ns = q.getColumn(5).getInt64();
    g.t_ns = q.getColumn(6).isNull() ? 0 : q.getColumn(6).getInt64();
    g.phase = text(q.getColumn(7));
    g.action = text(q.getColumn(8));
    out.push_back(std::move(g));
  }
  return out;
}

std::vector<FilterInfo> RunStore::filters(RunId run) {
  std::lock_guard lk(mutex_);
  require_run(*db_, run);
  SQLite::Statement q(*db_,
                      "SELECT filter, type, params_json, source, created_at FROM run_filters "
                      "WHERE run_id = ? ORDER BY filter_index");
  q.bind(1, static_cast<std::int64_t>(run));
  std::vector<FilterInfo> out;
  while (q.executeStep())
    out.push_back({text(q.getColumn(0)), text(q.getColumn(1)), text(q.getColumn(2)),
                   text(q.getColumn(3)), text(q.getColumn(4))});
  return out;
}

RunCounters RunStore::counters(RunId run) {
  std::lock_guard lk(mutex_);
  require_run(*db_, run);
  RunCounters c;
  const auto id = static_cast<std::int64_t>(run);
  double rate_hz = 0.0;
  {
    SQLite::Statement q(*db_, "SELECT gyro_rate_hz FROM runs WHERE run_id = ?");
    q.bind(1, id);
    if (q.executeStep() && !q.getColumn(0).isNull()) rate_hz = q.getColumn(0).getDouble();
  }
  {
    // Schema 3 keeps these counts beside the run (the recorder updates them with the rows);
    // an older file is counted, row by row.
    SQLite::Statement q(
        *db_,
        version_ >= 3
            ? "SELECT sample_count, first_t_ns, last_t_ns, first_device_t_ns, last_device_t_ns, "
              "invalid_count, suspect_count FROM runs WHERE run_id = ?"
            : "SELECT count(*), min(t_ns), max(t_ns), min(device_t_ns), max(device_t_ns), "
              "total(status & 4 = 0), total(suspect) FROM samples WHERE run_id = ?");
    q.bind(1, id);
    q.executeStep();
    c.samples = q.getColumn(0).getInt64();
    c.first_t_ns = opt_i64(q.getColumn(1));
    c.last_t_ns = opt_i64(q.getColumn(2));
    c.invalid = static_cast<std::int64_t>(q.getColumn(5).getDouble());
    c.suspect = static_cast<std::int64_t>(q.getColumn(6).getDouble());
    const auto d0 = opt_i64(q.getColumn(3)), d1 = opt_i64(q.getColumn(4));
    if (d0 && d1 && rate_hz > 0.0) {
      const auto sent = std::llround(static_cast<double>(*d1 - *d0) * rate_hz / 1e9) + 1;
      c.missed_frames = std::max<std::int64_t>(0, sent - c.samples);
    }
  }
  auto count = [&](const char* sql) {
    SQLite::Statement q(*db_, sql);
    q.bind(1, id);
    q.executeStep();
    return q.getColumn(0).getInt64();
  };
  c.telemetry_rows = count(version_ >= 3 ? "SELECT telemetry_count FROM runs WHERE run_id = ?"
                                         : "SELECT count(*) FROM table_telemetry WHERE run_id = ?");
  c.segments = count("SELECT count(*) FROM segments WHERE run_id = ?");
  c.segments_complete =
      count("SELECT count(*) FROM segments WHERE run_id = ? AND status = 'complete'");
  {
    // A filter without values has no entry, as when they were counted.
    SQLite::Statement q(*db_, version_ >= 3
                                  ? "SELECT filter, value_count FROM run_filters WHERE run_id = ? "
                                    "AND value_count > 0"
                                  : "SELECT filter, count(*) FROM filtered_samples WHERE "
                                    "run_id = ? GROUP BY filter");
    q.bind(1, id);
    while (q.executeStep()) c.filtered[q.getColumn(0).getString()] = q.getColumn(1).getInt64();
  }
  {
    SQLite::Statement q(*db_, "SELECT kind, count(*) FROM events WHERE run_id = ? GROUP BY kind");
    q.bind(1, id);
    while (q.executeStep()) c.events[q.getColumn(0).getString()] = q.getColumn(1).getInt64();
  }
  if (version_ >= 2) {
    SQLite::Statement q(*db_,
                        "SELECT count(*), coalesce(sum(frames_missed), 0) FROM gaps "
                        "WHERE run_id = ?");
    q.bind(1, id);
    q.executeStep();
    c.gaps = q.getColumn(0).getInt64();
    c.gap_frames = q.getColumn(1).getInt64();
    SQLite::Statement r(*db_,
                        "SELECT samples_not_stored, rows_not_stored FROM runs "
                        "WHERE run_id = ?");
    r.bind(1, id);
    r.executeStep();
    c.samples_not_stored = r.getColumn(0).getInt64();
    c.rows_not_stored = r.getColumn(1).getInt64();
  }
  return c;
}
std::vector<TableTelemetry> RunStore::telemetry(RunId run) {
  std::lock_guard lk(mutex_);
  require_run(*db_, run);
  SQLite::Statement q(
      *db_,
      "SELECT t_ns, sample_index, axis, mode, status, rate_dps, position_deg, accel_dps2, "
      "following_error_deg, fault, reject, temperature_c, controller_counter, "
      "controller_time_us FROM table_telemetry WHERE run_id = ? ORDER BY t_ns, axis");
  q.bind(1, static_cast<std::int64_t>(run));
  std::vector<TableTelemetry> out;
  namespace tt = protocols::turntable;
  while (q.executeStep()) {
    TableTelemetry t;
    t.t_ns = q.getColumn(0).getInt64();
    t.sample_index = opt_i64(q.getColumn(1));
    t.axis = q.getColumn(2).getInt();
    t.mode =
        static_cast<std::uint16_t>(tt::parse_mode(text(q.getColumn(3))).value_or(tt::Mode::off));
    t.status = static_cast<std::uint16_t>(q.getColumn(4).getInt());
    t.rate_dps = detail::real_or_nan(q.getColumn(5));
    t.position_deg = detail::real_or_nan(q.getColumn(6));
    t.accel_dps2 = detail::real_or_nan(q.getColumn(7));
    t.following_error_deg = detail::real_or_nan(q.getColumn(8));
    t.fault_code = code_by_name<tt::FaultCode>(text(q.getColumn(9)));
    t.reject_code = code_by_name<tt::RejectCode>(text(q.getColumn(10)));
    t.temperature_c = detail::real_or_nan(q.getColumn(11));
    t.controller_counter = static_cast<std::uint32_t>(q.getColumn(12).getInt64());
    t.controller_time_us = static_cast<std::uint32_t>(q.getColumn(13).getInt64());
    out.push_back(t);
  }
  return out;
}

std::int64_t RunStore::add_analysis_result(const AnalysisResult& r) {
  std::lock_guard lk(mutex_);
  if (r.run_id) require_run(*db_, *r.run_id);
  SQLite::Statement q(
      *db_,
      "INSERT INTO analysis_results (run_id, campaign, kind, filter, segment_index, "
      "created_at, software_version, params_json, result_json) "
      "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)");
  bind_opt(q, 1, r.run_id);
  bind_text_or_null(q, 2, r.campaign);
  q.bind(3, r.kind);
  bind_text_or_null(q, 4, r.filter);
  bind_opt(q, 5, r.segment_index);
  q.bind(6, utc_now_iso());
  bind_text_or_null(q, 7, r.software_version);
  q.bind(8, r.params_json.empty() ? std::string("{}") : r.params_json);
  q.bind(9, r.result_json);
  q.exec();
  return db_->getLastInsertRowid();
}

std::vector<AnalysisResult> RunStore::analysis_results(RunId run) {
  std::lock_guard lk(mutex_);
  require_run(*db_, run);
  SQLite::Statement q(
      *db_,
      "SELECT result_id, run_id, campaign, kind, filter, segment_index, created_at, "
      "software_version, params_json, result_json FROM analysis_results "
      "WHERE run_id = ? ORDER BY result_id");
  q.bind(1, static_cast<std::int64_t>(run));
  std::vector<AnalysisResult> out;
  while (q.executeStep()) {
    AnalysisResult r;
    r.result_id = q.getColumn(0).getInt64();
    r.run_id = opt_i64(q.getColumn(1));
    r.campaign = text(q.getColumn(2));
    r.kind = text(q.getColumn(3));
    r.filter = text(q.getColumn(4));
    r.segment_index = opt_i64(q.getColumn(5));
    r.created_at = text(q.getColumn(6));
    r.software_version = text(q.getColumn(7));
    r.params_json = text(q.getColumn(8));
    r.result_json = text(q.getColumn(9));
    out.push_back(std::move(r));
  }
  return out;
}
}  // namespace fogrig::rig::store
