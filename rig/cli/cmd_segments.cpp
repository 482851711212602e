// `fogrig segments RUN`: per segment and per filter (and raw) RMSE_full, RMSE_steady and T_conv
// of a stored run (docs/algorithms.md §10). Thin: parse, call rig::analysis, print.
#include <cstdio>
#include <memory>
#include <string>

#include "cli.hpp"
#include "run_analysis_cli.hpp"
#include "store_options.hpp"

namespace fogrig::cli {
namespace {

namespace ra = rig::analysis;

struct SegmentsCmdOptions {
  std::string db;
  std::string run;
  bool json = false;
  std::vector<std::string> filters;
  std::string truth = "calibrated";
  bool no_ramp = false;
  bool no_raw = false;
  double guard_s = 2.0;
  double pre_s = 0.5;
  double startup_s = 20.0;
};

void print_table(const nlohmann::ordered_json& j) {
  const auto& t = j["truth"];
  std::printf(
      "run %lld: %zu segments evaluated, truth %s (scale factor %.8g, bias %.5g deg/h, "
      "Earth's rate %.4g deg/h, %s)\n",
      j["run_id"].get<long long>(), j["segments"].size(), t["used"].get<std::string>().c_str(),
      t["scale_factor"].get<double>(), t["bias_deg_h"].get<double>(),
      t["earth_rate_deg_h"].get<double>(), t["ramped"].get<bool>() ? "ramped" : "steps");
  if (t.contains("fallback_reason"))
    std::printf("  (calibrated truth not available: %s)\n",
                t["fallback_reason"].get<std::string>().c_str());
  std::printf(
      "  eps_abs %s deg/s; RMSE [deg/s]: full segment, steady = [onset + %.3g s, end - "
      "%.3g s]; T_conv [s]\n",
      cell(j["eps_abs_dps"]).c_str(), j["guard_s"].get<double>(), j["pre_s"].get<double>());
  std::printf("  %4s %-6s %10s", "seg", "kind", "commanded");
  for (const auto& s : j["series"]) std::printf(" | %-29s", s.get<std::string>().c_str());
  std::printf("\n  %4s %-6s %10s", "", "", "[deg/s]");
  for (std::size_t i = 0; i < j["series"].size(); ++i)
    std::printf(" | %9s %9s %9s", "full", "steady", "T_conv");
  std::printf("\n");
  for (const auto& s : j["segments"]) {
    std::printf("  %4lld %-6s %10.4g", s["segment_index"].get<long long>(),
                s["kind"].get<std::string>().c_str(), s["commanded_dps"].get<double>());
    for (const auto& name : j["series"]) {
      const auto& m = s["metrics"][name.get<std::string>()];
      std::string tc = cell(m["t_conv_s"]);
      if (m["conv_beyond_segment"].get<bool>()) tc = ">seg";
      std::printf(" | %9s %9s %9s", cell(m["rmse_full"]).c_str(), cell(m["rmse_steady"]).c_str(),
                  tc.c_str());
    }
    std::printf("\n");
  }
  for (const auto& s : j["skipped_segments"])
    std::printf("  segment %lld (%s) skipped: %s\n", s["segment_index"].get<long long>(),
                s["kind"].get<std::string>().c_str(), s["reason"].get<std::string>().c_str());
}

void run_segments(const SegmentsCmdOptions& o) {
  const auto run = require_run_ref(o.run);
  auto store = open_store(o.db);
  ra::SegmentsRunOptions so;
  so.truth = *ra::parse_truth_model(o.truth);
  so.ramp = !o.no_ramp;
  so.include_raw = !o.no_raw;
  so.filters = o.filters;
  so.guard_s = o.guard_s;
  so.pre_s = o.pre_s;
  so.startup_s = o.startup_s;
  nlohmann::ordered_json j;
  with_analysis_errors([&] { j = ra::segments_json(*store, run, so); });
  if (o.json) {
    std::printf("%s\n", j.dump().c_str());
    return;
  }
  print_table(j);
}

}  // namespace

void add_segments_command(CLI::App& app, Context&) {
  auto o = std::make_shared<SegmentsCmdOptions>();
  auto* sub = app.add_subcommand(
      "segments", "Per-segment RMSE and convergence time of each filter of a stored run");
  sub->add_option("RUN", o->run, "Run id (N or run:N, see `fogrig runs`)")->required();
  add_db_option(*sub, o->db);
  sub->add_flag("--json", o->json, "Print one JSON object instead of the table");
  sub->add_option("--filter", o->filters, "Only these filter labels (default: every filter)");
  sub->add_option("--truth", o->truth,
                  "What the filters are compared with: calibrated (default: SF * (commanded + "
                  "Earth) + bias from this run's calibration), nominal (commanded + Earth), "
                  "commanded")
      ->check(CLI::IsMember({"calibrated", "nominal", "commanded"}));
  sub->add_flag("--no-ramp", o->no_ramp,
                "Truth steps at each command instead of ramping at the step's acceleration");
  sub->add_flag("--no-raw", o->no_raw, "Leave out the raw rate");
  sub->add_option("--guard", o->guard_s, "T_guard [s] of RMSE_steady (default 2)")
      ->check(duration_s(true));
  sub->add_option("--pre", o->pre_s, "T_pre [s] (default 0.5)")->check(duration_s(true));
  sub->add_option("--startup", o->startup_s,
                  "Skipped at the start of the first segment for eps_abs [s] (default 20)")
      ->check(duration_s(true));
  sub->footer(
      "Segments run from one command (settle start) to the next; only constant-rate steps\n"
      "(rate, rest, dwell, wait) are evaluated. See docs/analysis.md, \"Stored runs\".\n"
      "Exit status: 0 ok, 1 no evaluable segment, 2 missing database, unknown run or filter.");
  sub->callback([o] { run_segments(*o); });
}

}  // namespace fogrig::cli
