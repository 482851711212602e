// `fogrig replicate`: the seed paper's Tables 1-3 on synthetic data of the paper's character
// (docs/algorithms.md §11.5), every filter of the paper run through the registry, printed beside
// the published values. Thin: generate (filters/analysis/synthetic), filter (registry), measure
// (analysis: Allan, noise terms, segment metrics), print. docs/replication.md reads the output.
#include <cmath>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "cli_util.hpp"
#include "cli.hpp"
#include "fogrig/filters/analysis/allan.hpp"
#include "fogrig/filters/analysis/noise_terms.hpp"
#include "fogrig/filters/analysis/paper_tables.hpp"
#include "fogrig/filters/analysis/segments.hpp"
#include "fogrig/filters/analysis/synthetic.hpp"
#include "fogrig/filters/registry.hpp"

namespace fogrig::cli {
namespace {

namespace an = filters::analysis;
namespace paper = filters::analysis::paper;
using Json = nlohmann::ordered_json;

// The paper's four filters (its tables' columns), registry names in kFilters order, then the
// rig's command-scheduled KF (docs/algorithms.md §13; no paper value), which gets the profile's
// command times as hints.
constexpr std::string_view kNames[] = {"ckf", "rwe-akfg", "dmakf", "dfakf", "cskf"};
constexpr std::size_t kPaperFilters = 4;
constexpr std::size_t kAllFilters = std::size(kNames);

struct ReplicateOptions {
  std::string table = "all";
  std::uint64_t seed = 1;
  bool json = false;
  double sigma_dps = 0.038;       // §11.5: the paper's input level
  double static_sigma_dps = 0.3;  // §11.1: sigma^2 > R for the static set
  double static_hours = 3.0;      // the paper's static record
  double segment_s = 20.0;
  double accel_dps2 = 100.0;
  std::string mode = "offline";  // the paper's frame detector; "live": the causal one (§8.4)
  double hint_error_s = 0.05;    // cskf's hints: command times +- this (uniform, from the seed)
};


std::vector<double> run_filter(std::string_view name, std::span<const double> z, double fs,
                               filters::ModelKind model, const ReplicateOptions& o,
                               std::span<const filters::CommandHint> hints = {}) {
  filters::FilterParams p;
  p.fs_hz = fs;
  // cskf is defined on the dynamic model only (§13): in the static Table 1 it runs on it too.
  p.model = name == "cskf" ? filters::ModelKind::dynamic_arima : model;
  p.mode = o.mode == "live" ? filters::Mode::live : filters::Mode::offline;
  p.seed = o.seed;  // one seed for the RWE family: identical paths where no step is flagged
  auto f = filters::make_filter(name, p);
  const auto out = f->run(z, filters::Seconds(1.0 / fs), hints);
  std::vector<double> v(out.size());
  for (std::size_t i = 0; i < out.size(); ++i) v[i] = out[i].value_dps;
  return v;
}

Json table1(const ReplicateOptions& o) {
  const double fs = paper::kTable1SampleRateHz;
  const auto n = static_cast<std::size_t>(std::llround(o.static_hours * 3600.0 * fs));
  const std::vector<double> zero(n, 0.0);
  an::PaperNoise noise;
  noise.white_sigma_dps = o.static_sigma_dps;
  noise.drift_sigma_dps = 0.015 * o.static_sigma_dps;  // §11.1: a small Gauss-Markov drift
  const auto z = an::paper_measurement(zero, fs, noise, o.seed);
  const auto m = an::octave_cluster_sizes(n);
  Json rows = Json::array();
  const auto add = [&](std::string_view method, std::span<const double> series,
                       const paper::Table1Row& pub) {
    const auto curve = an::overlapping_adev(series, fs, m);
    const auto fit = an::noise_terms_fit(curve);
    const auto slope = an::noise_terms_slope(curve);
    rows.push_back({{"method", std::string(method)},
                    {"N_deg_rt_h", ordered_or_null(fit.n_deg_rt_h)},
                    {"B_deg_h", ordered_or_null(fit.b_deg_h)},
                    {"N_slope", ordered_or_null(slope.n_deg_rt_h)},
                    {"B_slope", ordered_or_null(slope.b_deg_h)},
                    {"Q_urad", ordered_or_null(fit.q_urad)},
                    {"K_deg_h15", ordered_or_null(fit.k_deg_h15)},
                    {"R_deg_h2", ordered_or_null(fit.r_deg_h2)},
                    {"adev_1s", curve.size() > 6 ? Json(curve[6].adev) : Json(nullptr)},
                    {"paper_N", pub.n_deg_rt_h},
                    {"paper_B", pub.b_deg_h}});
  };
  add("Input", z, paper::kTable1[0]);
  for (std::size_t i = 0; i < kPaperFilters; ++i) {
    const auto y = run_filter(kNames[i], z, fs, filters::ModelKind::static_ar2, o);
    add(paper::kFilters[i], y, paper::kTable1[i + 1]);
  }
  // cskf without hints (there are no commands), on its dynamic model; no paper value.
  const auto y = run_filter("cskf", z, fs, filters::ModelKind::dynamic_arima, o);
  add("CSKF", y, paper::Table1Row{"CSKF", std::nan(""), std::nan("")});
  rows.back()["paper_N"] = nullptr;
  rows.back()["paper_B"] = nullptr;
  return {{"fs", fs},
          {"samples", n},
          {"white_sigma_dps", noise.white_sigma_dps},
          {"drift_sigma_dps", noise.drift_sigma_dps},
          {"rows", std::move(rows)}};
}

template <std::size_t Rows>
Json dynamic_table(const std::array<paper::RmseRow, Rows>& pub, std::vector<an::ProfileStep> steps,
                   double fs, const ReplicateOptions& o) {
  const auto prof = an::ramped_profile(steps, fs, o.accel_dps2);
  an::PaperNoise noise;
  noise.white_sigma_dps = o.sigma_dps;
  noise.drift_sigma_dps = 0.015 * o.sigma_dps;
  const auto z = an::paper_measurement(prof.truth_dps, fs, noise, o.seed);
  std::vector<an::SegmentBounds> segs;
  for (std::size_t k = 0; k < prof.onsets.size(); ++k) {
    const std::size_t end = k + 1 < prof.onsets.size() ? prof.onsets[k + 1] : prof.truth_dps.size();
    segs.push_back({prof.onsets[k], end, steps[k].rate_dps});
  }
  // cskf's hints: the profile's command times with a timing error drawn from the seed.
  const auto hints = an::profile_hints(prof, o.accel_dps2, o.hint_error_s, o.seed);
  std::vector<std::vector<double>> est;
  std::vector<an::NamedSeries> named;
  for (const auto name : kNames)
    est.push_back(run_filter(name, z, fs, filters::ModelKind::dynamic_arima, o, hints));
  for (std::size_t i = 0; i < kAllFilters; ++i) named.push_back({std::string(kNames[i]), est[i]});
  const auto met = an::segment_metrics(prof.truth_dps, named, segs, fs);
  const an::NamedSeries input[] = {{"input", z}};
  const auto in = an::segment_metrics(prof.truth_dps, input, segs, fs);
  Json rows = Json::array();
  for (std::size_t k = 0; k < segs.size(); ++k) {
    Json f;
    for (std::size_t i = 0; i < kAllFilters; ++i) {
      const auto& s = met.per_filter[i][k];
      f[std::string(kNames[i])] = {
          {"rmse_steady", s.rmse_steady},
          {"rmse_full", s.rmse_full},
          {"t_conv_s", ordered_or_null(s.t_conv_s)},
          {"conv_beyond_segment", s.conv_beyond_segment},
          {"paper", i < kPaperFilters ? Json(pub[k].filter[i]) : Json(nullptr)}};
    }
    rows.push_back({{"rate", segs[k].commanded_dps},
                    {"step", met.per_filter[0][k].step_dps},
                    {"input", in.per_filter[0][k].rmse_steady},
                    {"input_full", in.per_filter[0][k].rmse_full},
                    {"paper_input", pub[k].input},
                    {"filters", std::move(f)}});
  }
  return {{"fs", fs},
          {"samples", z.size()},
          {"white_sigma_dps", noise.white_sigma_dps},
          {"segment_s", o.segment_s},
          {"accel_dps2", o.accel_dps2},
          {"hint_error_s", o.hint_error_s},
          {"hints", hints.size()},
          {"eps_abs_dps", met.eps_abs_dps},
          {"rows", std::move(rows)}};
}

enum class Fmt { g4, f4, f2 };

std::string num(const Json& v, Fmt f = Fmt::g4) {
  if (v.is_null()) return "-";
  char b[32];
  const double x = v.get<double>();
  switch (f) {
    case Fmt::g4:
      std::snprintf(b, sizeof b, "%.4g", x);
      break;
    case Fmt::f4:
      std::snprintf(b, sizeof b, "%.4f", x);
      break;
    case Fmt::f2:
      std::snprintf(b, sizeof b, "%.2f", x);
      break;
  }
  return b;
}

void print_table1(const Json& t) {
  std::printf(
      "Table 1 (static, %zu samples at %g Hz, white %.3g deg/s + drift): N [deg/sqrt(h)], B "
      "[deg/h]\n",
      t["samples"].get<std::size_t>(), t["fs"].get<double>(), t["white_sigma_dps"].get<double>());
  std::printf("  %-15s %11s %11s %11s %11s | %11s %11s\n", "method", "N fit", "N slope", "B fit",
              "B slope", "paper N", "paper B");
  for (const auto& r : t["rows"])
    std::printf("  %-15s %11s %11s %11s %11s | %11s %11s\n", r["method"].get<std::string>().c_str(),
                num(r["N_deg_rt_h"]).c_str(), num(r["N_slope"]).c_str(), num(r["B_deg_h"]).c_str(),
                num(r["B_slope"]).c_str(), num(r["paper_N"]).c_str(), num(r["paper_B"]).c_str());
}

void print_dynamic(const char* title, const Json& t) {
  std::printf("%s (%g Hz, white %.3g deg/s, %g s segments, ramps %g deg/s^2, eps_abs %.3g deg/s)\n",
              title, t["fs"].get<double>(), t["white_sigma_dps"].get<double>(),
              t["segment_s"].get<double>(), t["accel_dps2"].get<double>(),
              t["eps_abs_dps"].get<double>());
  std::printf("  RMSE_steady [deg/s], ours | paper; T_conv [s] (> = beyond the segment)\n");
  std::printf("  %6s %15s", "rate", "input");
  for (const auto name : kNames) std::printf(" %21s", std::string(name).c_str());
  for (const auto name : kNames)
    std::printf(" %7s", ("T_" + std::string(name)).substr(0, 7).c_str());
  std::printf("\n");
  for (const auto& r : t["rows"]) {
    std::printf("  %6g %7s|%-7s", r["rate"].get<double>(), num(r["input"], Fmt::f4).c_str(),
                num(r["paper_input"], Fmt::f4).c_str());
    for (const auto name : kNames) {
      const auto& f = r["filters"][std::string(name)];
      std::printf(" %10s|%-10s", num(f["rmse_steady"], Fmt::f4).c_str(),
                  num(f["paper"], Fmt::f4).c_str());
    }
    for (const auto name : kNames) {
      const auto& f = r["filters"][std::string(name)];
      std::printf(" %7s",
                  f["conv_beyond_segment"].get<bool>() ? ">" : num(f["t_conv_s"], Fmt::f2).c_str());
    }
    std::printf("\n");
  }
}

void run_replicate(const ReplicateOptions& o) {
  Json out;
  out["seed"] = o.seed;
  out["mode"] = o.mode;
  const bool all = o.table == "all";
  if (all || o.table == "1") out["table1"] = table1(o);
  if (all || o.table == "2")
    out["table2"] = dynamic_table(paper::kTable2, an::paper_table2_steps(o.segment_s, 61.0),
                                  paper::kTable2SampleRateHz, o);
  if (all || o.table == "3")
    out["table3"] = dynamic_table(paper::kTable3, an::paper_table3_steps(o.segment_s, 61.0),
                                  paper::kTable3SampleRateHz, o);
  if (o.json) {
    std::printf("%s\n", out.dump().c_str());
    return;
  }
  if (out.contains("table1")) print_table1(out["table1"]);
  if (out.contains("table2")) print_dynamic("Table 2", out["table2"]);
  if (out.contains("table3")) print_dynamic("Table 3", out["table3"]);
  std::printf(
      "Paper columns: %s, %s, %s, %s (registry ckf, rwe-akfg, dmakf, dfakf). The paper's data\n"
      "are not available: the input here is synthetic (docs/algorithms.md §11.5); compare orders, "
      "not values.\ncskf is not the paper's: the command-scheduled KF, given the profile's command "
      "times (+- --hint-error) as hints (docs/replication.md).\n",
      std::string(paper::kFilters[0]).c_str(), std::string(paper::kFilters[1]).c_str(),
      std::string(paper::kFilters[2]).c_str(), std::string(paper::kFilters[3]).c_str());
}

}  // namespace

void add_replicate_command(CLI::App& app, Context&) {
  auto o = std::make_shared<ReplicateOptions>();
  auto* sub = app.add_subcommand(
      "replicate",
      "The seed paper's Tables 1-3 on synthetic data, every filter, beside the published values");
  sub->add_option("--table", o->table, "1, 2, 3 or all (default)")
      ->check(CLI::IsMember({"1", "2", "3", "all"}));
  sub->add_option("--seed", o->seed,
                  "Seed of the synthetic data and of the filters' weights (default 1)");
  sub->add_flag("--json", o->json, "Print one JSON object instead of the tables");
  sub->add_option("--sigma", o->sigma_dps,
                  "White noise of the dynamic records [deg/s] (default 0.038; at most 1000: more "
                  "than any gyro's full scale, and its squares must fit a double)")
      ->check(positive_up_to(1000.0));
  sub->add_option("--static-sigma", o->static_sigma_dps,
                  "White noise of the static record [deg/s] (default 0.3: sigma^2 > R, §11.1; at "
                  "most 1000)")
      ->check(positive_up_to(1000.0));
  sub->add_option("--static-hours", o->static_hours, "Length of the static record [h] (default 3)")
      ->check(number_in(0.05, 48.0));
  sub->add_option("--segment", o->segment_s,
                  "Dwell of each dynamic segment after the first [s] (default 20)")
      ->check(number_in(5.0, 3600.0));
  sub->add_option("--accel", o->accel_dps2,
                  "Table acceleration limit of the ramps [deg/s^2] (default 100)")
      ->check(positive_number());
  sub->add_option("--hint-error", o->hint_error_s,
                  "cskf's hints: the command times +- this, uniform, drawn from --seed [s] "
                  "(default 0.05)")
      ->check(number_in(0.0, 10.0));
  sub->add_option("--mode", o->mode,
                  "Detector: offline (the paper's frames, default) or live (causal, fixed-lag AMA)")
      ->check(CLI::IsMember({"offline", "live"}));
  sub->footer(
      "Table 1: ADEV noise terms N and B (weighted fit and slope-line) of the input and each "
      "filter\n"
      "(static AR(2) model). Tables 2-3: per segment RMSE_steady (T_guard 2 s, T_pre 0.5 s), "
      "RMSE_full\n"
      "and T_conv (docs/algorithms.md §10) with the dynamic model, offline detector. See "
      "docs/replication.md.");
  sub->callback([o] { run_replicate(*o); });
}

}  // namespace fogrig::cli
