// `fogrig allan INPUT`: Allan deviation with confidence intervals and the IEEE Std 952 noise
// terms of a rate record (CSV or .npy). Thin: load, call fogrig::filters::analysis, print.
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>

#include "cli.hpp"
#include "fogrig/filters/analysis/allan.hpp"
#include "fogrig/filters/analysis/noise_terms.hpp"
#include "run_analysis_cli.hpp"
#include "series_input.hpp"
#include "store_options.hpp"

namespace fogrig::cli {
namespace {

namespace an = filters::analysis;

struct AllanCmdOptions {
  std::string input;
  double fs_hz = 0.0;
  std::string taus = "octave";
  bool json = false;
  std::string csv;
  std::string kind = "overlapping";
  double confidence = 0.683;
  std::string noise = "auto";
  std::string method = "fit";
  std::string unit = "dps";
  // A stored run (INPUT is a run id):
  std::string db;
  std::string filter;
  std::optional<std::int64_t> segment;
};

std::string fmt(const std::optional<double>& v) {
  if (!v) return "-";
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", *v);
  return b;
}

// INPUT named a stored run: rig::analysis::allan_json, printed as JSON or as the file mode's
// table.
void run_allan_stored(const AllanCmdOptions& o, rig::store::RunId run, const CLI::App& sub) {
  for (const char* file_only : {"--fs", "--kind", "--noise", "--unit"})
    if (sub.count(file_only) > 0)
      throw Failure(kExitUsage, std::string(file_only) +
                                    " applies to files; a stored run is deg/s at its gyro rate, "
                                    "overlapping ADEV");
  auto store = open_store(o.db);
  rig::analysis::AllanRunOptions ao;
  ao.filter = o.filter;
  ao.segment = o.segment;
  ao.taus = o.taus;
  ao.confidence = o.confidence;
  ao.method = o.method;
  nlohmann::ordered_json j;
  with_analysis_errors([&] { j = rig::analysis::allan_json(*store, run, ao); });
  if (!o.csv.empty()) {
    std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(o.csv.c_str(), "wb"),
                                                      &std::fclose);
    if (!f) throw Failure(kExitUsage, "cannot create '" + o.csv + "': " + std::strerror(errno));
    std::fprintf(f.get(), "tau_s,adev,adev_lo,adev_hi,edf,noise\n");
    for (std::size_t i = 0; i < j["tau"].size(); ++i)
      std::fprintf(f.get(), "%.17g,%.17g,%.17g,%.17g,%.6g,%s\n", j["tau"][i].get<double>(),
                   j["adev"][i].get<double>(), j["adev_lo"][i].get<double>(),
                   j["adev_hi"][i].get<double>(), j["edf"][i].get<double>(),
                   j["noise"][i].get<std::string>().c_str());
    if (std::fflush(f.get()) != 0 || std::ferror(f.get()))
      throw Failure(kExitFailure, "error writing '" + o.csv + "': " + std::strerror(errno));
  }
  if (o.json) {
    std::printf("%s\n", j.dump().c_str());
    return;
  }
  std::printf("run %lld %s%s: n=%zu fs=%g Hz, overlapping Allan deviation, %.1f %% intervals\n",
              static_cast<long long>(run), j["signal"].get<std::string>().c_str(),
              o.segment ? (" segment " + std::to_string(*o.segment)).c_str() : "",
              j["n"].get<std::size_t>(), j["fs"].get<double>(), 100.0 * o.confidence);
  std::printf("%14s %14s %14s %14s %10s %5s\n", "tau [s]", "adev", "adev_lo", "adev_hi", "edf",
              "noise");
  for (std::size_t i = 0; i < j["tau"].size(); ++i)
    std::printf("%14.6g %14.6g %14.6g %14.6g %10.4g %5s\n", j["tau"][i].get<double>(),
                j["adev"][i].get<double>(), j["adev_lo"][i].get<double>(),
                j["adev_hi"][i].get<double>(), j["edf"][i].get<double>(),
                j["noise"][i].get<std::string>().c_str());
  std::printf("\nIEEE Std 952 noise terms (deg/s)             slope-line        fit\n");
  const auto row = [&](const char* name, const char* key) {
    std::printf("  %-38s %-16s %s\n", name, cell(j["terms_slope"][key]).c_str(),
                cell(j["terms_fit"][key]).c_str());
  };
  row("Q  quantization [urad]", "Q_urad");
  row("N  angle random walk [deg/sqrt(h)]", "N_deg_rt_h");
  row("B  bias instability [deg/h]", "B_deg_h");
  row("K  rate random walk [deg/h^1.5]", "K_deg_h15");
  row("R  rate ramp [deg/h^2]", "R_deg_h2");
}

void run_allan(const AllanCmdOptions& o) {
  const Series s = load_series(o.input);
  double fs = o.fs_hz;
  if (fs <= 0.0) {
    if (s.fs_hz) {
      fs = *s.fs_hz;
    } else if (!s.t.empty()) {
      throw Failure(kExitUsage, o.input +
                                    ": column t is not evenly spaced (intervals differ by more "
                                    "than 1 %); give the sample rate with --fs");
    } else {
      throw Failure(kExitUsage,
                    o.input + ": no t column to derive the sample rate from; give --fs HZ");
    }
  }
  if (s.rate.size() < 3)
    throw Failure(kExitUsage, o.input + ": " + std::to_string(s.rate.size()) +
                                  " samples; the Allan deviation needs at least 3");

  an::AllanOptions ao;
  ao.kind = o.kind == "non-overlapping" ? an::AllanKind::non_overlapping
            : o.kind == "modified"      ? an::AllanKind::modified
                                        : an::AllanKind::overlapping;
  ao.confidence = o.confidence;
  if (o.noise != "auto") {
    const std::pair<const char*, an::PowerLawNoise> names[] = {
        {"wpm", an::PowerLawNoise::white_pm},
        {"fpm", an::PowerLawNoise::flicker_pm},
        {"wfm", an::PowerLawNoise::white_fm},
        {"ffm", an::PowerLawNoise::flicker_fm},
        {"rwfm", an::PowerLawNoise::random_walk_fm}};
    for (const auto& [name, value] : names) {
      if (o.noise == name) ao.noise = value;
    }
  }
  std::vector<std::size_t> m;
  try {
    m = an::parse_tau_set(o.taus, s.rate.size(), fs, ao.kind);
  } catch (const std::invalid_argument& e) {
    throw Failure(kExitUsage, std::string("--taus: ") + e.what());
  }
  if (m.empty())
    throw Failure(kExitUsage, "--taus '" + o.taus + "' gives no usable averaging time");
  std::vector<an::AllanPoint> pts;
  try {
    pts = an::allan_deviation(s.rate, fs, m, ao);
  } catch (const std::invalid_argument& e) {  // a NaN/inf sample (numbered from 0)
    throw Failure(kExitUsage, o.input + ": " + e.what());
  }
  const auto unit = o.unit == "dph" ? an::RateUnit::deg_per_h : an::RateUnit::deg_per_s;
  const auto slope = an::noise_terms_slope(pts, unit);
  const auto fit = an::noise_terms_fit(pts, unit);
  const auto& chosen = o.method == "slope" ? slope : fit;
  // The terms are the deviations times unit factors (up to 3600^2 for R): for samples near the
  // double range they can overflow where the deviations did not. Refused, never printed as inf.
  for (const auto* t : {&slope, &fit})
    for (const auto& v : {t->q_urad, t->n_deg_rt_h, t->b_deg_h, t->k_deg_h15, t->r_deg_h2})
      if (v && !std::isfinite(*v))
        throw Failure(kExitUsage, o.input +
                                      ": the IEEE Std 952 noise terms of these samples are "
                                      "beyond the range of a double (1.8e308); rescale them");

  if (!o.csv.empty()) {
    std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(o.csv.c_str(), "wb"),
                                                      &std::fclose);
    if (!f) throw Failure(kExitUsage, "cannot create '" + o.csv + "': " + std::strerror(errno));
    std::fprintf(f.get(), "tau_s,m,adev,adev_lo,adev_hi,edf,noise\n");
    for (const auto& p : pts)
      std::fprintf(f.get(), "%.17g,%zu,%.17g,%.17g,%.17g,%.6g,%s\n", p.tau_s, p.m, p.adev,
                   p.adev_lo, p.adev_hi, p.edf, an::noise_name(p.noise));
    if (std::fflush(f.get()) != 0 || std::ferror(f.get()))
      throw Failure(kExitFailure, "error writing '" + o.csv + "': " + std::strerror(errno));
  }

  if (o.json) {
    nlohmann::ordered_json j;
    j["n"] = s.rate.size();
    j["fs"] = fs;
    j["kind"] = o.kind;
    j["confidence"] = o.confidence;
    j.update(rig::analysis::allan_curve_json(pts, ao.noise.has_value()));
    j["method"] = o.method;
    j["terms"] = rig::analysis::noise_terms_json(chosen);
    j["terms_slope"] = rig::analysis::noise_terms_json(slope);
    j["terms_fit"] = rig::analysis::noise_terms_json(fit);
    std::printf("%s\n", j.dump().c_str());
    return;
  }
  std::printf("%s: n=%zu fs=%g Hz, %s Allan deviation, %.1f %% confidence intervals\n",
              o.input.c_str(), s.rate.size(), fs, o.kind.c_str(), 100.0 * o.confidence);
  std::printf("%14s %10s %14s %14s %14s %10s %5s\n", "tau [s]", "m", "adev", "adev_lo", "adev_hi",
              "edf", "noise");
  bool unidentified = false;
  for (const auto& p : pts) {
    const bool guessed = !p.noise_from_acf && !ao.noise;
    unidentified = unidentified || guessed;
    std::printf("%14.6g %10zu %14.6g %14.6g %14.6g %10.4g %5s%s\n", p.tau_s, p.m, p.adev, p.adev_lo,
                p.adev_hi, p.edf, an::noise_name(p.noise), guessed ? "*" : "");
  }
  if (unidentified)
    std::printf(
        "  * fewer than 32 averages: noise not identified, the most conservative edf is used\n");
  std::printf("\nIEEE Std 952 noise terms (rate unit %s)   slope-line        fit\n",
              unit == an::RateUnit::deg_per_h ? "deg/h" : "deg/s");
  const auto row = [](const char* name, const std::optional<double>& a,
                      const std::optional<double>& b) {
    std::printf("  %-38s %-16s %s\n", name, fmt(a).c_str(), fmt(b).c_str());
  };
  row("Q  quantization [urad]", slope.q_urad, fit.q_urad);
  row("N  angle random walk [deg/sqrt(h)]", slope.n_deg_rt_h, fit.n_deg_rt_h);
  row("B  bias instability [deg/h]", slope.b_deg_h, fit.b_deg_h);
  row("K  rate random walk [deg/h^1.5]", slope.k_deg_h15, fit.k_deg_h15);
  row("R  rate ramp [deg/h^2]", slope.r_deg_h2, fit.r_deg_h2);
}

}  // namespace

void add_allan_command(CLI::App& app, Context&) {
  auto o = std::make_shared<AllanCmdOptions>();
  auto* sub = app.add_subcommand(
      "allan",
      "Allan deviation (with confidence intervals) and IEEE Std 952 noise terms of a rate record");
  sub->add_option(
         "INPUT", o->input,
         "Rate record: CSV with a header and a column `rate` (deg/s; a column `t` [s] gives "
         "the sample rate), or a .npy array (1-D float64/float32, deg/s); or, when no such "
         "file exists, a stored run: N or run:N (with --db)")
      ->required();
  add_db_option(*sub, o->db);
  sub->add_option("--filter", o->filter,
                  "Stored run: a filter label's values instead of the raw rate");
  sub->add_option("--segment", o->segment,
                  "Stored run: only this segment's dwell (segment_index, see `fogrig show`)");
  sub->add_option("--fs", o->fs_hz, "Sample rate [Hz] (needed for .npy and CSV without t)")
      ->check(positive_number());
  sub->add_option(
      "--taus", o->taus,
      "Averaging times: octave (default), decade, log:K, or a list of seconds (0.1,1,10)");
  sub->add_flag("--json", o->json, "Print one JSON object instead of the table");
  sub->add_option("--csv", o->csv, "Also write the curve to this CSV file");
  sub->add_option("--kind", o->kind, "overlapping (default), non-overlapping or modified")
      ->check(CLI::IsMember({"overlapping", "non-overlapping", "modified"}));
  sub->add_option("--confidence", o->confidence,
                  "Two-sided confidence of the intervals (default 0.683)")
      ->check(number_in(0.01, 0.9999));
  sub->add_option("--noise", o->noise,
                  "Noise type for the edf: auto (lag-1 autocorrelation per point, default), wpm, "
                  "fpm, wfm, ffm, rwfm")
      ->check(CLI::IsMember({"auto", "wpm", "fpm", "wfm", "ffm", "rwfm"}));
  sub->add_option(
         "--method", o->method,
         "Noise terms reported as \"terms\" in --json: fit (weighted least squares, default) "
         "or slope (slope-line read-off); both are always in terms_fit / terms_slope")
      ->check(CLI::IsMember({"fit", "slope"}));
  sub->add_option("--unit", o->unit,
                  "Unit of the rate samples: dps (deg/s, default) or dph (deg/h)")
      ->check(CLI::IsMember({"dps", "dph"}));
  sub->footer(
      "JSON: {\"n\", \"fs\", \"tau\", \"adev\", \"adev_lo\", \"adev_hi\", \"terms\": {\"Q_urad\",\n"
      "\"N_deg_rt_h\", \"B_deg_h\", \"K_deg_h15\", \"R_deg_h2\"} (null where the term's region is "
      "absent),\n"
      "plus \"m\", \"edf\", \"noise\", \"noise_identified\", \"kind\", \"confidence\", \"method\", "
      "\"terms_slope\", "
      "\"terms_fit\"}.\n"
      "Exit status: 0 ok, 2 bad arguments or unreadable/malformed input (the message names the "
      "file and line).");
  sub->callback([o, sub] {
    if (const auto run = run_ref_unless_file(o->input)) return run_allan_stored(*o, *run, *sub);
    if (!o->filter.empty() || o->segment)
      throw Failure(kExitUsage,
                    "--filter and --segment apply to stored runs; '" + o->input + "' is a file");
    run_allan(*o);
  });
}

}  // namespace fogrig::cli
