// `fogrig show RUN [--json]`: one run's metadata, counters, segments and events.
#include <cstdio>
#include <memory>
#include <string>

#include "cli.hpp"
#include "fogrig/rig/plan_timeline.hpp"
#include "store_options.hpp"

namespace fogrig::cli {
namespace {

namespace store = rig::store;

struct ShowOptions {
  std::string db;
  store::RunId run = 0;
  bool json = false;
};

std::string opt_num(const std::optional<double>& v) {
  if (!v) return "-";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%+g", *v);
  return buf;
}

std::string opt_time(const std::optional<double>& s) {
  if (!s) return "-";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f", *s);
  return buf;
}

void run_show(const ShowOptions& o) {
  auto s = open_store(o.db);
  require_run(*s, o.run);
  if (o.json) {
    std::printf("%s\n", run_detail_json(*s, o.run).dump(2).c_str());
    return;
  }
  const auto r = s->run(o.run);
  const auto filters = s->filters(o.run);
  const auto counters = s->counters(o.run);
  const auto segments = s->segments(o.run);
  const auto events = s->events(o.run);
  const DeviceClock clock(*s, o.run);
  const auto gaps = s->gaps(o.run);
  std::printf("run %lld: %s%s%s\n", static_cast<long long>(r.run_id), store::to_string(r.status),
              r.status_reason.empty() ? "" : ": ", r.status_reason.c_str());
  std::printf("  plan       %s%s%s, %lld steps\n", r.plan_name.c_str(),
              r.plan_path.empty() ? "" : " from ", r.plan_path.c_str(),
              static_cast<long long>(r.step_count));
  std::printf("  campaign   %s\n", r.campaign.empty() ? "-" : r.campaign.c_str());
  std::printf("  started    %s UTC\n", display_time(r.started_at).c_str());
  std::printf("  ended      %s\n",
              r.ended_at.empty() ? "- (running)" : (display_time(r.ended_at) + " UTC").c_str());
  std::printf("  software   fogrig %s (git %s)\n", r.software_version.c_str(),
              r.git_revision.c_str());
  std::printf("  gyro       %g Hz\n", r.gyro_rate_hz);
  std::printf("  writer     pid %lld on %s\n", static_cast<long long>(r.writer.pid),
              r.writer.host.c_str());
  if (r.resume_of) std::printf("  resumes    run %lld\n", static_cast<long long>(*r.resume_of));
  // A run and its resumptions are one logical run: list them together.
  const auto lr = logical_run_json(*s, o.run);
  if (lr["runs"].size() > 1) {
    std::printf(
        "logical run (run %lld and its resumptions, one experiment: `fogrig calibrate` "
        "and the report take them together)\n",
        lr["root"].get<long long>());
    for (const auto& m : lr["runs"]) {
      const auto first = m["first_step"];
      std::printf(
          "  %s run %-5lld %-11s steps %s-..., %lld/%lld segments complete, %lld "
          "samples%s%s\n",
          m["run_id"].get<long long>() == o.run ? "*" : " ", m["run_id"].get<long long>(),
          m["status"].get<std::string>().c_str(),
          first.is_null() ? "-" : std::to_string(first.get<long long>() + 1).c_str(),
          m["segments_complete"].get<long long>(), m["segments"].get<long long>(),
          m["sample_count"].get<long long>(), m["resume_of"].is_null() ? "" : ", resumes run ",
          m["resume_of"].is_null() ? "" : std::to_string(m["resume_of"].get<long long>()).c_str());
    }
  }
  std::printf("counters\n");
  std::printf("  samples    %lld (missed %lld, invalid %lld, suspect %lld)",
              static_cast<long long>(counters.samples),
              static_cast<long long>(counters.missed_frames),
              static_cast<long long>(counters.invalid), static_cast<long long>(counters.suspect));
  if (counters.first_t_ns && clock.has_samples())
    std::printf(", device time 0 .. %s s (wall time %s .. %s s)",
                opt_time(clock.at(counters.samples - 1)).c_str(),
                seconds_text(*counters.first_t_ns).c_str(),
                seconds_text(*counters.last_t_ns).c_str());
  std::printf("\n");
  for (const auto& f : filters) {
    const auto it = counters.filtered.find(f.filter);
    std::printf("  filter     %s (%s, %s): %lld values\n", f.filter.c_str(), f.type.c_str(),
                f.source.c_str(),
                static_cast<long long>(it == counters.filtered.end() ? 0 : it->second));
  }
  std::printf("  telemetry  %lld rows\n", static_cast<long long>(counters.telemetry_rows));
  std::printf("  gaps       %lld (%lld frames lost)\n", static_cast<long long>(counters.gaps),
              static_cast<long long>(counters.gap_frames));
  std::printf("  not stored %lld samples, %lld other rows\n",
              static_cast<long long>(counters.samples_not_stored),
              static_cast<long long>(counters.rows_not_stored));
  std::string ev;
  for (const auto& [k, n] : counters.events)
    ev.append(ev.empty() ? "" : ", ").append(k).append(" ").append(std::to_string(n));
  std::printf("  events     %s\n", ev.empty() ? "none" : ev.c_str());
  std::printf("segments (%lld, %lld complete), times in device seconds since the first sample\n",
              static_cast<long long>(counters.segments),
              static_cast<long long>(counters.segments_complete));
  if (!segments.empty())
    std::printf("  %4s %4s  %-8s %4s %10s  %10s  %10s  %10s  %9s  %s\n", "#", "step", "kind",
                "axis", "rate_dps", "settle_at_s", "dwell_at_s", "end_at_s", "samples", "status");
  for (const auto& seg : segments) {
    const long long n = seg.dwell_start_index && seg.dwell_end_index
                            ? static_cast<long long>(*seg.dwell_end_index - *seg.dwell_start_index)
                            : 0;
    const std::string gap_note =
        seg.dwell_gaps == 0 ? ""
                            : "  [" + std::to_string(seg.dwell_gaps) + " gap" +
                                  (seg.dwell_gaps == 1 ? "" : "s") + " in the dwell, " +
                                  std::to_string(seg.dwell_gap_frames) + " frames]";
    std::printf(
        "  %4lld %4lld  %-8s %4s %10s  %10s  %10s  %10s  %9lld  %s%s%s%s\n",
        static_cast<long long>(seg.segment_index), static_cast<long long>(seg.step_index + 1),
        seg.kind.c_str(), seg.axis ? std::to_string(*seg.axis).c_str() : "-",
        opt_num(seg.commanded_rate_dps).c_str(), opt_time(clock.at(seg.settle_start_index)).c_str(),
        opt_time(clock.at(seg.dwell_start_index)).c_str(),
        opt_time(clock.at(seg.dwell_end_index)).c_str(), n, store::to_string(seg.status),
        seg.label.empty() ? "" : "  ", seg.label.c_str(), gap_note.c_str());
  }
  if (!gaps.empty()) {
    std::printf("gaps (%zu; device s: device time of the first missing frame)\n", gaps.size());
    std::printf("  %4s %7s  %10s  %8s  %10s  %-8s  %s\n", "#", "segment", "before", "frames",
                "device s", "phase", "action");
    for (const auto& g : gaps)
      std::printf("  %4lld %7s  %10lld  %8lld  %10s  %-8s  %s\n",
                  static_cast<long long>(g.gap_index),
                  g.segment_index ? std::to_string(*g.segment_index).c_str() : "-",
                  static_cast<long long>(g.sample_index), static_cast<long long>(g.frames_missed),
                  opt_time(clock.has_samples() ? std::optional<double>(clock.of(g.device_start_t_ns))
                                               : std::nullopt)
                      .c_str(),
                  g.phase.c_str(), g.action.c_str());
  }
  std::printf(
      "events (%zu; device s: device time of the newest sample, - before the first; "
      "wall s: host time since the start)\n",
      events.size());
  if (!events.empty())
    std::printf("  %10s  %10s  %-7s  %-12s %s\n", "device s", "wall s", "level", "kind", "message");
  for (const auto& e : events)
    std::printf("  %10s  %10s  %-7s  %-12s %s%s%s\n", opt_time(clock.at(e.sample_index)).c_str(),
                seconds_text(e.t_ns).c_str(), store::to_string(e.severity), e.kind.c_str(),
                e.message.c_str(), e.details_json.empty() ? "" : "  ", e.details_json.c_str());
}

}  // namespace

void add_show_command(CLI::App& app, Context&) {
  auto o = std::make_shared<ShowOptions>();
  auto* sub = app.add_subcommand("show", "Show one run: metadata, counters, segments, events");
  add_run_option(*sub, "RUN", o->run, "Run id: N or run:N (see `fogrig runs`)")->required();
  add_db_option(*sub, o->db);
  sub->add_flag("--json", o->json, "One JSON object (run, filters, counters, segments, events, gaps)");
  sub->footer(
      "Times are device time: seconds since the run's first sample on the gyro's clock (the\n"
      "experiment's time); events also give the host's wall time since the start, which differs\n"
      "with --speed. A run and its resumptions are listed together (logical run). Segment sample\n"
      "counts are the dwell's. Exit status: 0, or 2 for a missing database or an unknown run.");
  sub->callback([o] { run_show(*o); });
}

}  // namespace fogrig::cli
