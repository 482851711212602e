// `fogrig calibrate INPUT...`: IEEE Std 952 rate-test calibration from records with columns
// t, rate, commanded (optionally temperature_c) or of stored runs: constant-rate segments from
// the command, settling excluded, the IEEE 952 two-slope model (scale factor, asymmetry, bias
// with Earth's rate removed, nonlinearity as its residuals) beside the single-slope line, bias
// stability, and the repeatability over several records. Thin: load, hand the dwells to
// rig::analysis::CalibrationRecord (the one implementation both inputs share), print.
#include <cmath>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "cli.hpp"
#include "cli_util.hpp"
#include "fogrig/filters/analysis/calibration.hpp"
#include "fogrig/filters/analysis/segments.hpp"
#include "fogrig/rig/logical_run.hpp"
#include "run_analysis_cli.hpp"
#include "series_input.hpp"
#include "store_options.hpp"

namespace fogrig::cli {
namespace {

namespace an = filters::analysis;
namespace ra = rig::analysis;
using ojson = nlohmann::ordered_json;

struct CalibrateOptions {
  std::vector<std::string> inputs;
  bool json = false;
  double settle_s = 2.0;
  std::optional<double> latitude_deg;
  std::string axis = "up";
  double full_scale_dps = 0.0;
  double stability_tau_s = 10.0;
  // Stored runs:
  std::string db;
  std::string campaign;
  bool keep_earth_rate = false;
};

struct Run {
  std::string input;
  ra::CalibrationRecord record;
  an::CalibrationResult cal;
};

an::InputAxis parse_axis(const std::string& a) {
  if (a == "down") return an::InputAxis::down;
  if (a == "north") return an::InputAxis::north;
  if (a == "south") return an::InputAxis::south;
  if (a == "east") return an::InputAxis::east;
  if (a == "west") return an::InputAxis::west;
  return an::InputAxis::up;
}

an::CalibrationOptions cal_options(const CalibrateOptions& o) {
  an::CalibrationOptions c;
  if (o.latitude_deg) c.earth = an::EarthRateSetup{*o.latitude_deg, parse_axis(o.axis)};
  c.full_scale_dps = o.full_scale_dps;
  return c;
}

Run load_run(const std::string& input, const CalibrateOptions& o) {
  const Series s = load_series(input, {.need_time = true, .need_commanded = true});
  Run run;
  run.input = input;
  const std::span<const double> t(s.t), rate(s.rate), temp(s.temperature_c);
  for (const auto& b : an::find_constant_segments(s.commanded)) {
    const std::size_t n = b.end - b.begin;
    run.record.add_dwell(b.commanded_dps, t.subspan(b.begin, n), rate.subspan(b.begin, n),
                         temp.empty() ? temp : temp.subspan(b.begin, n), s.t[b.begin], o.settle_s,
                         ojson{{"t_start_s", s.t[b.begin]}});
  }
  run.record.set_rate_hz(s.fs_hz);
  with_analysis_errors([&] { run.cal = run.record.calibrate(cal_options(o), input); });
  return run;
}

// ---- printing (both inputs: the same JSON, the same table) ----------------------------------

std::string pm(const ojson& v, const ojson& sigma, const char* unit = "") {
  return cell(v) + " +- " + cell(sigma) + unit;
}

void print_calibration(const ojson& r, const std::string& earth_hint) {
  const bool stored = r["segments"].empty() || r["segments"][0].contains("segment_index");
  const bool several_runs = !r["segments"].empty() && r["segments"][0].contains("run_id");
  std::printf("  %s%4s %10s %16s %8s %9s %8s %14s %14s\n", several_runs ? "  run " : "",
              stored ? "seg" : "", "commanded", "mean [deg/s]", "n", "dwell[s]", "T[degC]",
              "resid[ppm FS]", "1-slope[ppmFS]");
  for (const auto& s : r["segments"]) {
    std::printf("  ");
    if (several_runs) std::printf("%5lld ", s["run_id"].get<long long>());
    if (stored) {
      std::printf("%4lld ", s["segment_index"].get<long long>());
    } else {
      std::printf("%4s ", "");
    }
    std::printf("%10.6g %16.9g %8zu %9.2f %8s %14s %14s\n", s["commanded"].get<double>(),
                s["mean"].get<double>(), s["n"].get<std::size_t>(), s["dwell_s"].get<double>(),
                cell(s["temperature_c"]).c_str(), cell(s["residual_ppm_fs"]).c_str(),
                cell(s["single_slope_residual_ppm_fs"]).c_str());
  }
  const std::string model = r["model"].get<std::string>();
  const std::string tag = "  [" + model + "]";
  std::printf("  model               %s: %s\n", model.c_str(),
              r["model_description"].get<std::string>().c_str());
  if (r.contains("uncertainty"))
    std::printf("  uncertainties       %s\n", r["uncertainty"].get<std::string>().c_str());
  std::printf("  scale factor        %.8f +- %.3g (%.3f ppm)%s\n", r["scale_factor"].get<double>(),
              r["scale_factor_sigma"].get<double>(), r["scale_factor_sigma_ppm"].get<double>(),
              tag.c_str());
  if (r["scale_factor_positive"].is_number())
    std::printf("  K+ / K-             %.8f +- %.3g / %.8f +- %.3g%s\n",
                r["scale_factor_positive"].get<double>(),
                r["scale_factor_positive_sigma"].get<double>(),
                r["scale_factor_negative"].get<double>(),
                r["scale_factor_negative_sigma"].get<double>(), tag.c_str());
  std::printf("  asymmetry           %s%s\n",
              r["asymmetry_ppm"].is_number()
                  ? pm(r["asymmetry_ppm"], r["asymmetry_sigma_ppm"], " ppm").c_str()
                  : "- (needs + and - rates, 3 distinct rates, 4 dwells)",
              r["asymmetry_ppm"].is_number() ? tag.c_str() : "");
  const bool removed = r["earth_rate_removed"].get<bool>();
  std::printf("  bias                %.5g +- %.3g deg/h (Earth's rate %s: %.4g deg/h)  [%s, %s]\n",
              r["bias_deg_h"].get<double>(), r["bias_sigma_deg_h"].get<double>(),
              removed ? "removed" : earth_hint.c_str(), r["earth_rate_deg_h"].get<double>(),
              r["bias_source"].get<std::string>().c_str(), model.c_str());
  const auto& t = r["temperature"];
  if (t["coefficient_deg_h_per_c"].is_number()) {
    std::printf("  temperature         %s deg/h/degC, %s; bias at %s degC (dwells span %s degC)\n",
                pm(t["coefficient_deg_h_per_c"], t["coefficient_sigma_deg_h_per_c"]).c_str(),
                t["used"].get<bool>() ? "in the model" : "not significant, left out",
                cell(t["ref_c"]).c_str(), cell(t["span_c"]).c_str());
  } else if (t["ref_c"].is_number()) {
    std::printf("  temperature         no term (dwells span %s degC); bias at the mean %s degC\n",
                cell(t["span_c"]).c_str(), cell(t["ref_c"]).c_str());
  }
  const auto& nl = r["nonlinearity"];
  std::printf(
      "  nonlinearity        max %s ppm FS, 1-sigma %s ppm FS; of input max %s, 1-sigma %s ppm; "
      "noise floor %s ppm FS  [residuals of %s]\n",
      cell(nl["max_ppm_fs"]).c_str(), cell(nl["sigma_ppm_fs"]).c_str(),
      cell(nl["max_ppm_input"]).c_str(), cell(nl["sigma_ppm_input"]).c_str(),
      cell(nl["noise_ppm_fs"]).c_str(), model.c_str());
  const auto& ss = r["single_slope"];
  std::printf(
      "  single slope        scale factor %.8f +- %.3g ppm, bias %.5g +- %.3g deg/h, "
      "nonlinearity max %s ppm FS  [single-slope, for comparison]\n",
      ss["scale_factor"].get<double>(), ss["scale_factor_sigma_ppm"].get<double>(),
      ss["bias_deg_h"].get<double>(), ss["bias_sigma_deg_h"].get<double>(),
      cell(ss["nonlinearity_ppm"]).c_str());
  if (r["bias_stability_deg_h"].is_number()) {
    std::printf(
        "  bias stability      %s deg/h at tau = %.3g s (1-sigma of %.3g s averages, "
        "zero-rate dwells)\n",
        cell(r["bias_stability_deg_h"]).c_str(), r["bias_stability_tau_s"].get<double>(),
        r["bias_stability_tau_s"].get<double>());
  } else {
    std::printf(
        "  bias stability      - at tau = %.3g s (needs evenly sampled zero-rate dwells of "
        "2 x %.3g s)\n",
        r["bias_stability_tau_s"].get<double>(), r["bias_stability_tau_s"].get<double>());
  }
  for (const auto& s : r["skipped_segments"]) {
    std::string where = s.contains("segment_index")
                            ? "segment " + std::to_string(s["segment_index"].get<long long>())
                            : "segment at t = " + cell(s["t_start_s"]) + " s";
    if (s.contains("run_id"))
      where = "run " + std::to_string(s["run_id"].get<long long>()) + " " + where;
    if (s.contains("kind")) where += " (" + s["kind"].get<std::string>() + ")";
    std::printf("  %s skipped: %s\n", where.c_str(), s["reason"].get<std::string>().c_str());
  }
}

void print_together(const ojson& pooled, const ojson& rep, std::size_t n, const char* what) {
  const std::string model = pooled["model"].get<std::string>();
  std::printf("all %zu %s together:\n", n, what);
  std::printf("  scale factor        %.8f +- %.3g  [%s]\n", pooled["scale_factor"].get<double>(),
              pooled["scale_factor_sigma"].get<double>(), model.c_str());
  std::printf("  bias                %.5g +- %.3g deg/h  [%s]\n",
              pooled["bias_deg_h"].get<double>(), pooled["bias_sigma_deg_h"].get<double>(),
              model.c_str());
  std::printf(
      "  repeatability       scale factor %.4g ppm (1-sigma), bias %.4g deg/h (1-sigma), %zu "
      "%s  [%s]\n",
      rep["scale_factor_sigma_ppm"].get<double>(), rep["bias_sigma_deg_h"].get<double>(),
      rep["runs"].get<std::size_t>(), what, rep["model"].get<std::string>().c_str());
}

// ---- stored runs ------------------------------------------------------------------------------

void print_stored_run(const ojson& r) {
  const auto& m = r["mounting"];
  std::string logical;
  if (r["logical_run"]["runs"].size() > 1) {
    logical = "; logical run of runs";
    for (const auto& id : r["logical_run"]["runs"])
      logical += " " + std::to_string(id.get<long long>());
    logical += " (resumed)";
  }
  std::printf(
      "run %lld (campaign '%s'): %zu dwells; input axis %d, polarity %+d, %s, latitude %.4g "
      "deg%s\n",
      r["run_id"].get<long long>(), r["campaign"].get<std::string>().c_str(), r["segments"].size(),
      m["input_axis"].get<int>(), m["polarity"].get<int>(),
      m["orientation"].get<std::string>().c_str(), m["latitude_deg"].get<double>(),
      logical.c_str());
  print_calibration(r, "NOT removed");
}

// Stored runs: rig::analysis::calibration_json over the runs (or a campaign's logical runs).
void run_calibrate_stored(const CalibrateOptions& o, const CLI::App& sub) {
  for (const char* file_only : {"--latitude", "--axis"})
    if (sub.count(file_only) > 0)
      throw Failure(kExitUsage, std::string(file_only) +
                                    " applies to files; a stored run's mounting comes with it");
  auto store = open_store(o.db);
  std::vector<rig::store::RunId> runs;
  ojson not_completed = ojson::array();
  if (!o.campaign.empty()) {
    // A run and its resumptions are one logical run: one repetition, complete when its newest
    // member completed (calibration_json() then takes every member's dwells).
    const auto all = store->list_runs();
    for (const auto& lr :
         rig::store::logical_runs(all, rig::analysis::campaign_runs(*store, o.campaign))) {
      if (lr.status == rig::store::RunStatus::completed) {
        runs.push_back(lr.root);
      } else {
        not_completed.push_back({{"run_id", lr.root},
                                 {"status", rig::store::to_string(lr.status)},
                                 {"logical_run", lr.runs}});
      }
    }
    if (runs.empty())
      throw Failure(kExitFailure, "campaign '" + o.campaign + "' has no completed run in '" + o.db +
                                      "' (see `fogrig runs --campaign " + o.campaign + "`)");
  }
  for (const auto& in : o.inputs) runs.push_back(require_run_ref(in));
  rig::analysis::CalibrationRunOptions co;
  co.settle_s = sub.count("--settle") > 0 ? o.settle_s : 0.0;
  co.full_scale_dps = o.full_scale_dps;
  co.remove_earth_rate = !o.keep_earth_rate;
  co.stability_tau_s = o.stability_tau_s;
  ojson j;
  with_analysis_errors([&] { j = rig::analysis::calibration_json(*store, runs, co); });
  if (!o.campaign.empty()) {
    j["campaign"] = o.campaign;
    j["runs_not_completed"] = not_completed;
  }
  if (o.json) {
    std::printf("%s\n", j.dump().c_str());
    return;
  }
  for (const auto& r : j["runs"]) print_stored_run(r);
  for (const auto& r : not_completed)
    std::printf("run %lld of the campaign left out: %s\n", r["run_id"].get<long long>(),
                r["status"].get<std::string>().c_str());
  if (!j["repeatability"].is_null())
    print_together(j["pooled"], j["repeatability"], j["runs"].size(), "runs");
}

// ---- CSV records ------------------------------------------------------------------------------

void run_calibrate(const CalibrateOptions& o) {
  std::vector<Run> runs;
  for (const auto& in : o.inputs) runs.push_back(load_run(in, o));
  const bool earth = o.latitude_deg.has_value();
  // One input: its calibration. Several: one fit over all their segments at the top level,
  // each run's own result under "runs", and the run-to-run spread.
  ojson j;
  if (runs.size() == 1) {
    j = runs[0].record.json(runs[0].cal, earth, o.stability_tau_s);
    j["input"] = runs[0].input;
  } else {
    std::vector<const ra::CalibrationRecord*> recs;
    for (const auto& r : runs) recs.push_back(&r.record);
    const auto all = ra::CalibrationRecord::pooled(recs, {});
    an::CalibrationResult pooled;
    with_analysis_errors([&] { pooled = all.calibrate(cal_options(o), "all inputs together"); });
    j = all.json(pooled, earth, o.stability_tau_s);
    for (const char* k : {"bias_stability_deg_h", "bias_stability_tau_s", "bias_stability_from",
                          "skipped_segments"})
      j.erase(k);
    ojson arr = ojson::array();
    std::vector<an::CalibrationResult> cals;
    for (const auto& r : runs) {
      ojson rj = r.record.json(r.cal, earth, o.stability_tau_s);
      rj["input"] = r.input;
      arr.push_back(std::move(rj));
      cals.push_back(r.cal);
    }
    j["runs"] = std::move(arr);
    j["repeatability"] = ra::repeatability_json(cals);
  }
  j["settle_s"] = o.settle_s;
  j["bias_stability_tau_s"] = o.stability_tau_s;

  if (o.json) {
    std::printf("%s\n", j.dump().c_str());
    return;
  }
  const auto one = [&](const ojson& r) {
    std::printf("%s: %zu segments (settle %.3g s excluded)%s\n",
                r["input"].get<std::string>().c_str(), r["segments"].size(), o.settle_s,
                r["skipped_segments"].empty() ? "" : ", some skipped");
    print_calibration(r, "NOT removed, no --latitude");
  };
  if (runs.size() == 1) {
    one(j);
  } else {
    for (const auto& r : j["runs"]) one(r);
    print_together(j, j["repeatability"], runs.size(), "inputs");
  }
}

}  // namespace

void add_calibrate_command(CLI::App& app, Context&) {
  auto o = std::make_shared<CalibrateOptions>();
  auto* sub = app.add_subcommand(
      "calibrate", "Scale factor, bias, nonlinearity and asymmetry from constant-rate segments");
  sub->add_option("INPUT", o->inputs,
                  "CSV record(s) with columns t [s], rate [deg/s] (gyro output), commanded [deg/s] "
                  "(table rate), optionally temperature_c [degC]; several files: pooled fit plus "
                  "run-to-run repeatability; or, when no such file exists, stored runs: N or "
                  "run:N (with --db)");
  add_db_option(*sub, o->db);
  sub->add_option("--campaign", o->campaign,
                  "Stored runs: every completed logical run (a run and its resumptions) of this "
                  "campaign (plus any RUN given)");
  sub->add_flag("--keep-earth-rate", o->keep_earth_rate,
                "Stored runs: do not remove Earth's rate from the bias");
  sub->add_flag("--json", o->json, "Print one JSON object instead of the table");
  sub->add_option("--settle", o->settle_s,
                  "Seconds after each command change excluded from the segment mean (default 2)")
      ->check(duration_s(true));
  sub->add_option("--latitude", o->latitude_deg,
                  "Site latitude [deg]: removes Earth's rate (15.041067 deg/h) along the input "
                  "axis from the bias")
      ->check(number_in(-90.0, 90.0));
  sub->add_option("--axis", o->axis,
                  "Input axis orientation: up (default), down, north, south, east, west")
      ->check(CLI::IsMember({"up", "down", "north", "south", "east", "west"}));
  sub->add_option(
         "--full-scale", o->full_scale_dps,
         "Full-scale rate [deg/s] for the nonlinearity in ppm FS (default: largest |commanded|)")
      ->check(positive_number());
  sub->add_option("--stability-tau", o->stability_tau_s,
                  "Averaging time [s] of the bias stability (zero-rate segments; default 10)")
      ->check(duration_s());
  sub->footer(
      "Model: IEEE Std 952 rate test with separate positive and negative scale factors\n"
      "(\"model\": ieee952-two-slope, with a temperature term when the dwells' temperatures call\n"
      "for it); docs/analysis.md states it. JSON keys: model, scale_factor ((K+ + K-)/2),\n"
      "bias_deg_h (the model's intercept, bias_source), nonlinearity_ppm (max of the model's\n"
      "residuals, ppm of full scale), asymmetry_ppm, their *_sigma*, scale_factor_positive/\n"
      "negative, temperature {...}, single_slope {...} (the straight line, for comparison),\n"
      "segments [{commanded, mean, n, ...}], earth_rate_deg_h, bias_stability_deg_h at\n"
      "bias_stability_tau_s; with several inputs also runs [...] and repeatability {...}.\n"
      "Exit status: 0 ok, 1 too few usable segments, 2 bad arguments or unreadable/malformed "
      "input.");
  sub->callback([o, sub] {
    std::size_t refs = 0;
    for (const auto& in : o->inputs) refs += run_ref_unless_file(in).has_value() ? 1 : 0;
    if (o->inputs.empty() && o->campaign.empty())
      throw Failure(kExitUsage, "give INPUT files, RUN ids or --campaign NAME");
    if (!o->campaign.empty() || (refs > 0 && refs == o->inputs.size()))
      return run_calibrate_stored(*o, *sub);
    if (refs > 0)
      throw Failure(kExitUsage, "mixing files and run ids: give either CSV files or runs");
    if (o->keep_earth_rate)
      throw Failure(kExitUsage,
                    "--keep-earth-rate applies to stored runs (files: omit --latitude)");
    run_calibrate(*o);
  });
}

}  // namespace fogrig::cli
