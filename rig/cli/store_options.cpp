#include "cli_util.hpp"
#include "store_options.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <memory>

#include "cli.hpp"
#include "fogrig/filters/registry.hpp"
#include "fogrig/rig/logical_run.hpp"
#include "fogrig/rig/run_analysis.hpp"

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

namespace {
// "run:12" -> "12"; an error message for anything that is not a run reference.
CLI::Validator run_ref_transform() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        const auto id = rig::analysis::parse_run_ref(text);
        if (!id) return "'" + text + "' is not a run id (give N or run:N, see `fogrig runs`)";
        text = std::to_string(*id);
        return {};
      },
      "RUN", "run reference");
}
}  // namespace

CLI::Option* add_run_option(CLI::App& sub, const std::string& name, store::RunId& run,
                            const std::string& description) {
  return sub.add_option(name, run, description)->transform(run_ref_transform());
}

CLI::Option* add_run_option(CLI::App& sub, const std::string& name,
                            std::optional<store::RunId>& run, const std::string& description) {
  return sub.add_option(name, run, description)->transform(run_ref_transform());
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

DeviceClock::DeviceClock(store::RunStore& s, store::RunId run) : store_(&s), run_(run) {
  const auto info = s.run(run);
  period_s_ = info.gyro_rate_hz > 0.0 ? 1.0 / info.gyro_rate_hz : 0.0;
  const auto last = s.last_sample_index(run);
  if (!last) return;
  const auto first = s.samples(run, {0, 0});
  const auto end = s.samples(run, {*last, *last});
  if (first.size() == 0 || end.size() == 0) return;
  origin_ns_ = first.device_t_ns.front();
  last_ns_ = end.device_t_ns.front();
  last_index_ = *last;
}

std::optional<double> DeviceClock::at(std::optional<std::int64_t> sample_index) const {
  if (!sample_index || !origin_ns_ || *sample_index < 0) return std::nullopt;
  if (*sample_index > last_index_)
    return of(*last_ns_) + static_cast<double>(*sample_index - last_index_) * period_s_;
  const auto c = store_->samples(run_, {*sample_index, *sample_index});
  if (c.size() == 0) return std::nullopt;
  return of(c.device_t_ns.front());
}

double DeviceClock::of(std::int64_t device_t_ns) const {
  return origin_ns_ ? static_cast<double>(device_t_ns - *origin_ns_) * 1e-9 : 0.0;
}

nlohmann::json segment_json(const store::Segment& s, const DeviceClock& clock) {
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
          {"settle_start_device_s", or_null(clock.at(s.settle_start_index))},
          {"dwell_start_index", or_null(s.dwell_start_index)},
          {"dwell_start_t_ns", or_null(s.dwell_start_t_ns)},
          {"dwell_start_device_s", or_null(clock.at(s.dwell_start_index))},
          {"dwell_end_index", or_null(s.dwell_end_index)},
          {"dwell_end_t_ns", or_null(s.dwell_end_t_ns)},
          {"dwell_end_device_s", or_null(clock.at(s.dwell_end_index))},
          {"status", store::to_string(s.status)},
          {"dwell_gaps", s.dwell_gaps},
          {"dwell_gap_frames", s.dwell_gap_frames}};
}

nlohmann::json gap_json(const store::Gap& g, const DeviceClock& clock) {
  return {{"gap_index", g.gap_index},
          {"segment_index", or_null(g.segment_index)},
          {"sample_index", g.sample_index},
          {"frames_missed", g.frames_missed},
          {"device_start_t_ns", g.device_start_t_ns},
          {"device_end_t_ns", g.device_end_t_ns},
          {"device_start_s", clock.has_samples() ? nlohmann::json(clock.of(g.device_start_t_ns))
                                                 : nlohmann::json(nullptr)},
          {"t_ns", g.t_ns},
          {"phase", g.phase},
          {"action", g.action}};
}

nlohmann::json event_json(const store::StoredEvent& e, const DeviceClock& clock) {
  nlohmann::json details = nullptr;
  if (!e.details_json.empty()) details = nlohmann::json::parse(e.details_json, nullptr, false);
  return {{"event_id", e.event_id},
          {"t_ns", e.t_ns},
          {"device_t_s", or_null(clock.at(e.sample_index))},
          {"sample_index", or_null(e.sample_index)},
          {"kind", e.kind},
          {"severity", store::to_string(e.severity)},
          {"message", e.message},
          {"details", details}};
}

nlohmann::json logical_run_json(store::RunStore& s, store::RunId run) {
  const auto all = s.list_runs();
  const auto lr = store::logical_run(all, run);
  nlohmann::json members = nlohmann::json::array();
  for (const auto id : lr.runs) {
    const auto it = std::find_if(all.begin(), all.end(),
                                 [&](const store::RunInfo& r) { return r.run_id == id; });
    if (it == all.end()) continue;
    const auto segs = s.segments(id);
    std::int64_t complete = 0;
    std::optional<std::int64_t> first_step;
    for (const auto& g : segs) {
      complete += g.status == store::SegmentStatus::complete ? 1 : 0;
      if (!first_step || g.step_index < *first_step) first_step = g.step_index;
    }
    members.push_back({{"run_id", id},
                       {"resume_of", or_null(it->resume_of)},
                       {"status", store::to_string(it->status)},
                       {"status_reason", it->status_reason},
                       {"step_count", it->step_count},
                       {"first_step", or_null(first_step)},
                       {"segments", segs.size()},
                       {"segments_complete", complete},
                       {"sample_count", it->sample_count}});
  }
  return {{"root", lr.root}, {"status", store::to_string(lr.status)}, {"runs", members}};
}

nlohmann::json run_detail_json(store::RunStore& s, store::RunId run) {
  const DeviceClock clock(s, run);
  nlohmann::json j;
  j["run"] = run_json(s.run(run), true);
  j["filters"] = filters_json(s.filters(run));
  j["counters"] = counters_json(s.counters(run));
  j["segments"] = nlohmann::json::array();
  for (const auto& seg : s.segments(run)) j["segments"].push_back(segment_json(seg, clock));
  j["events"] = nlohmann::json::array();
  for (const auto& e : s.events(run)) j["events"].push_back(event_json(e, clock));
  j["gaps"] = nlohmann::json::array();
  for (const auto& g : s.gaps(run)) j["gaps"].push_back(gap_json(g, clock));
  j["logical_run"] = logical_run_json(s, run);
  j["time_base"] =
      "*_device_s, device_t_s: device time [s] since the run's first sample (the gyro's clock, "
      "missed frames counted); *_t_ns: host time since the run start (wall clock)";
  return j;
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
  for (const auto& f : filters) {
    a.push_back({{"filter", f.filter},
                 {"type", f.type},
                 {"params", nlohmann::json::parse(f.params_json, nullptr, false)},
                 {"source", f.source}});
    // What the filter is, for the report page (filter_description in the registry).
    if (const auto kind = filters::parse_filter_name(f.type))
      a.back()["description"] = std::string(filters::filter_description(*kind));
  }
  return a;
}

}  // namespace fogrig::cli
