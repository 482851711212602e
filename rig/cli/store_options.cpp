#include "cli_util.hpp"
#include "store_options.hpp"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <memory>

#include "cli.hpp"

namespace fogrig::cli {

namespace store = rig::store;

void add_db_option(CLI::App& sub, std::string& path) {
  path = kDefaultDb;
  sub.add_option("--db", path, "Run database (SQLite)")->capture_default_str();
}

store::MigrationProgress migration_progress(const std::string& path) {
  if (isatty(STDERR_FILENO) == 0) return {};
  // One line, redrawn at most 4 times a second: a day at 1 kHz is minutes of counting.
  auto last = std::make_shared<std::chrono::steady_clock::time_point>();
  const auto t0 = std::chrono::steady_clock::now();
  return [path, last, t0](std::int64_t done, std::int64_t total) {
    const auto now = std::chrono::steady_clock::now();
    if (done < total && now - *last < std::chrono::milliseconds(250)) return;
    *last = now;
    std::fprintf(stderr, "\rmigrating '%s': %3.0f %% (%.1f of %.1f M rows), %.0f s%s", path.c_str(),
                 total > 0 ? 100.0 * static_cast<double>(done) / total : 100.0,
                 static_cast<double>(done) / 1e6, static_cast<double>(total) / 1e6,
                 std::chrono::duration<double>(now - t0).count(), done >= total ? "\n" : "");
    std::fflush(stderr);
  };
}

std::unique_ptr<store::RunStore> open_store(const std::string& path, bool write) {
  try {
    return std::make_unique<store::RunStore>(
        path, write ? store::RunStore::Open::existing : store::RunStore::Open::read_only,
        write ? migration_progress(path) : store::MigrationProgress{});
  } catch (const std::system_error& e) {
    if (e.code() == store::store_errc::missing_database)
      throw Failure(kExitUsage, "no run database at '" + path +
                                    "' (give one with --db PATH; `fogrig run` creates it)");
    if (e.code().category() == store::store_category()) throw Failure(kExitUsage, store_message(e));
    throw;
  } catch (const std::runtime_error& e) {  // SQLite::Exception: unreadable, locked, corrupt
    throw Failure(kExitUsage, "cannot open run database '" + path + "': " + e.what());
  }
}

void require_run(store::RunStore& s, store::RunId run) {
  if (!s.has_run(run))
    throw Failure(kExitUsage,
                  "no run " + std::to_string(run) + " in '" + s.path() + "' (see `fogrig runs`)");
}

nlohmann::json run_json(const store::RunInfo& r, bool with_texts) {
  nlohmann::json j = {
      {"run_id", r.run_id},
      {"campaign", r.campaign},
      {"plan_name", r.plan_name},
      {"plan_path", r.plan_path},
      {"status", store::to_string(r.status)},
      {"status_reason", r.status_reason},
      {"started_at", r.started_at},
      {"ended_at", r.ended_at.empty() ? nlohmann::json(nullptr) : nlohmann::json(r.ended_at)},
      {"software_version", r.software_version},
      {"git_revision", r.git_revision},
      {"gyro_rate_hz", r.gyro_rate_hz},
      {"step_count", r.step_count},
      {"sample_count", r.sample_count},
      {"last_t_ns", r.last_t_ns ? nlohmann::json(*r.last_t_ns) : nlohmann::json(nullptr)},
      {"resume_of", r.resume_of ? nlohmann::json(*r.resume_of) : nlohmann::json(nullptr)},
      {"writer", {{"host", r.writer.host}, {"pid", r.writer.pid}}},
      {"samples_not_stored", r.samples_not_stored},
      {"rows_not_stored", r.rows_not_stored},
  };
  if (with_texts) {
    j["plan_text"] = r.plan_text;
    j["profile_path"] = r.profile_path;
    j["profile_text"] = r.profile_text;
    j["devices"] = nlohmann::json::parse(r.devices_json, nullptr, false);
  }
  return j;
}

std::string display_time(const std::string& iso) {
  // 2024-05-01T12:00:00.123Z -> 2024-05-01 12:00:00
  if (iso.size() < 19) return iso;
  std::string s = iso.substr(0, 19);
  s[10] = ' ';
  return s;
}

std::string store_message(const std::system_error& e) {
  std::string s = e.what();
  const std::string tail = ": " + e.code().message();
  if (s.size() > tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0)
    s.resize(s.size() - tail.size());
  return s;
}

std::string seconds_text(std::int64_t ns) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f", static_cast<double>(ns) / 1e9);
  return buf;
}


nlohmann::json segment_json(const store::Segment& s) {
  return {{"segment_index", s.segment_index},
          {"step_index", s.step_index},
          {"kind", s.kind},
          {"axis", or_null(s.axis)},
          {"commanded_rate_dps", or_null(s.commanded_rate_dps)},
          {"commanded_position_deg", or_null(s.commanded_position_deg)},
          {"input_axis_rate_dps", or_null(s.input_axis_rate_dps)},
          {"label", s.label},
          {"description", s.description},
          {"settle_start_index", or_null(s.settle_start_index)},
          {"settle_start_t_ns", or_null(s.settle_start_t_ns)},
          {"dwell_start_index", or_null(s.dwell_start_index)},
          {"dwell_start_t_ns", or_null(s.dwell_start_t_ns)},
          {"dwell_end_index", or_null(s.dwell_end_index)},
          {"dwell_end_t_ns", or_null(s.dwell_end_t_ns)},
          {"status", store::to_string(s.status)},
          {"dwell_gaps", s.dwell_gaps},
          {"dwell_gap_frames", s.dwell_gap_frames}};
}

nlohmann::json gap_json(const store::Gap& g) {
  return {{"gap_index", g.gap_index},
          {"segment_index", or_null(g.segment_index)},
          {"sample_index", g.sample_index},
          {"frames_missed", g.frames_missed},
          {"device_start_t_ns", g.device_start_t_ns},
          {"device_end_t_ns", g.device_end_t_ns},
          {"t_ns", g.t_ns},
          {"phase", g.phase},
          {"action", g.action}};
}

nlohmann::json event_json(const store::StoredEvent& e) {
  nlohmann::json details = nullptr;
  if (!e.details_json.empty()) details = nlohmann::json::parse(e.details_json, nullptr, false);
  return {{"event_id", e.event_id},
          {"t_ns", e.t_ns},
          {"sample_index", or_null(e.sample_index)},
          {"kind", e.kind},
          {"severity", store::to_string(e.severity)},
          {"message", e.message},
          {"details", details}};
}

nlohmann::json counters_json(const store::RunCounters& c) {
  return {{"samples", c.samples},
          {"first_t_ns", or_null(c.first_t_ns)},
          {"last_t_ns", or_null(c.last_t_ns)},
          {"missed_frames", c.missed_frames},
          {"invalid", c.invalid},
          {"suspect", c.suspect},
          {"telemetry_rows", c.telemetry_rows},
          {"segments", c.segments},
          {"segments_complete", c.segments_complete},
          {"filtered", c.filtered},
          {"events", c.events},
          {"gaps", c.gaps},
          {"gap_frames", c.gap_frames},
          {"samples_not_stored", c.samples_not_stored},
          {"rows_not_stored", c.rows_not_stored}};
}

nlohmann::json filters_json(const std::vector<store::FilterInfo>& filters) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& f : filters)
    a.push_back({{"filter", f.filter},
                 {"type", f.type},
                 {"params", nlohmann::json::parse(f.params_json, nullptr, false)},
                 {"source", f.source}});
  return a;
}

}  // namespace fogrig::cli
