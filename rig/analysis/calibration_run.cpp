// calibration_json(): IEEE Std 952 rate-test calibration of stored runs from their dwells, and
// the run-to-run repeatability.
#include <cmath>
#include <stdexcept>

#include "fogrig/filters/analysis/calibration.hpp"
#include "run_data.hpp"

namespace fogrig::rig::analysis {
namespace {

namespace an = filters::analysis;
using detail::num;
using detail::opt;

struct Dwell {
  an::RateSegment seg;
  std::int64_t segment_index = 0;
  std::int64_t first = 0, last = 0;  // sample indices averaged (inclusive)
};

struct RunCal {
  store::RunId run = 0;
  std::string campaign;
  plan::Mounting mounting;
  std::vector<Dwell> dwells;
  nlohmann::ordered_json skipped = nlohmann::ordered_json::array();
  an::CalibrationResult cal;
  std::optional<double> stability_deg_h;
};

an::InputAxis input_axis(plan::Direction d) {
  switch (d) {
    case plan::Direction::up:
      return an::InputAxis::up;
    case plan::Direction::down:
      return an::InputAxis::down;
    case plan::Direction::north:
      return an::InputAxis::north;
    case plan::Direction::south:
      return an::InputAxis::south;
    case plan::Direction::east:
      return an::InputAxis::east;
    case plan::Direction::west:
      return an::InputAxis::west;
  }
  return an::InputAxis::up;
}

an::CalibrationOptions cal_options(const plan::Mounting& m, const CalibrationRunOptions& o) {
  an::CalibrationOptions c;
  if (o.remove_earth_rate) c.earth = an::EarthRateSetup{m.latitude_deg, input_axis(m.orientation)};
  c.full_scale_dps = o.full_scale_dps;
  return c;
}

an::CalibrationResult calibrate_or_throw(const std::vector<Dwell>& dwells,
                                         const an::CalibrationOptions& c, const std::string& what) {
  std::vector<an::RateSegment> segs;
  for (const auto& d : dwells) segs.push_back(d.seg);
  try {
    return an::calibrate(segs, c);
  } catch (const std::invalid_argument& e) {
    detail::unusable(what + ": " + e.what());
  }
}

RunCal load_run(store::RunStore& store, store::RunId run, const CalibrationRunOptions& o) {
  const store::RunInfo info = detail::require_run(store, run);
  const double fs = detail::run_rate_hz(info);
  RunCal rc;
  rc.run = run;
  rc.campaign = info.campaign;
  rc.mounting = run_mounting(store, run);
  const auto skip_n = static_cast<std::int64_t>(std::llround(o.settle_s * fs));
  std::vector<std::vector<double>> zero_dwells;
  for (const auto& s : store.segments(run)) {
    const auto skip = [&](const char* reason) {
      rc.skipped.push_back(
          {{"segment_index", s.segment_index}, {"kind", s.kind}, {"reason", reason}});
    };
    if (s.kind == "wait") continue;  // nothing recorded
    if (!(s.kind == "rate" || s.kind == "rest" || s.kind == "dwell") || !s.input_axis_rate_dps) {
      skip("not a constant-rate step");
      continue;
    }
    if (s.status != store::SegmentStatus::complete) {
      skip("dwell not complete");
      continue;
    }
    if (!s.dwell_start_index || !s.dwell_end_index) {
      skip("no recorded dwell");
      continue;
    }
    const std::int64_t first = *s.dwell_start_index + skip_n;
    const std::int64_t last = *s.dwell_end_index - 1;
    if (last - first + 1 < 2) {
      skip("fewer than 2 samples in the dwell");
      continue;
    }
    const auto cols = store.samples(run, {first, last});
    double sum = 0.0;
    std::size_t n = 0;
    for (double v : cols.rate_dps)
      if (std::isfinite(v)) sum += v, ++n;
    if (n < 2) {
      skip("fewer than 2 finite samples in the dwell");
      continue;
    }
    const double mean = sum / static_cast<double>(n);
    double ss = 0.0;
    for (double v : cols.rate_dps)
      if (std::isfinite(v)) ss += (v - mean) * (v - mean);
    const double sd = std::sqrt(ss / static_cast<double>(n - 1));
    Dwell d;
    d.seg = {rc.mounting.polarity * *s.input_axis_rate_dps, mean, n, static_cast<double>(n) / fs,
             sd / std::sqrt(static_cast<double>(n))};
    d.segment_index = s.segment_index;
    d.first = first;
    d.last = last;
    rc.dwells.push_back(d);
    if (d.seg.commanded_dps == 0.0) {
      std::vector<double> z;
      for (double v : cols.rate_dps)
        if (std::isfinite(v)) z.push_back(v);
      zero_dwells.push_back(std::move(z));
    }
  }
  rc.cal = calibrate_or_throw(rc.dwells, cal_options(rc.mounting, o), detail::run_name(run));
  std::vector<std::span<const double>> stretches(zero_dwells.begin(), zero_dwells.end());
  rc.stability_deg_h = an::bias_stability_deg_h(stretches, fs, o.stability_tau_s);
  return rc;
}

nlohmann::ordered_json result_json(const an::CalibrationResult& c,
                                   const std::vector<const Dwell*>& dwells,
                                   const std::vector<store::RunId>& dwell_runs, bool earth) {
  nlohmann::ordered_json j;
  j["scale_factor"] = c.scale_factor;
  j["scale_factor_sigma"] = c.scale_factor_sigma;
  j["scale_factor_sigma_ppm"] = c.scale_factor_sigma / std::abs(c.scale_factor) * 1e6;
  j["bias_deg_h"] = c.bias_deg_h;
  j["bias_sigma_deg_h"] = c.bias_sigma_deg_h;
  j["earth_rate_deg_h"] = c.earth_rate_deg_h;
  j["earth_rate_removed"] = earth;
  j["nonlinearity_ppm"] = c.nonlinearity_max_ppm_fs;
  j["nonlinearity"] = {{"max_ppm_fs", c.nonlinearity_max_ppm_fs},
                       {"sigma_ppm_fs", c.nonlinearity_1sigma_ppm_fs},
                       {"max_ppm_input", opt(c.nonlinearity_max_ppm_input)},
                       {"sigma_ppm_input", opt(c.nonlinearity_1sigma_ppm_input)},
                       {"noise_ppm_fs", opt(c.nonlinearity_noise_ppm_fs)}};
  j["asymmetry_ppm"] = opt(c.asymmetry_ppm);
  j["asymmetry_sigma_ppm"] = opt(c.asymmetry_sigma_ppm);
  j["scale_factor_positive"] = opt(c.scale_factor_positive);
  j["scale_factor_negative"] = opt(c.scale_factor_negative);
  j["full_scale_dps"] = c.full_scale_dps;
  j["residual_sigma_dps"] = c.residual_sigma_dps;
  const double fs_out = std::abs(c.scale_factor) * c.full_scale_dps;
  nlohmann::ordered_json points = nlohmann::ordered_json::array();
  for (std::size_t i = 0; i < dwells.size(); ++i) {
    const auto& d = *dwells[i];
    const double out = c.scale_factor * d.seg.commanded_dps;
    nlohmann::ordered_json p;
    if (!dwell_runs.empty()) p["run_id"] = dwell_runs[i];
    p["segment_index"] = d.segment_index;
    p["commanded"] = d.seg.commanded_dps;
    p["mean"] = d.seg.mean_dps;
    p["mean_sigma"] = opt(d.seg.mean_sigma_dps);
    p["n"] = d.seg.n;
    p["dwell_s"] = d.seg.dwell_s;
    p["first_sample_index"] = d.first;
    p["last_sample_index"] = d.last;
    p["residual_dps"] = c.residual_dps[i];
    p["residual_ppm_fs"] = num(c.residual_dps[i] / fs_out * 1e6);
    p["residual_ppm_input"] = d.seg.commanded_dps == 0.0
                                  ? nlohmann::ordered_json(nullptr)
                                  : num(c.residual_dps[i] / std::abs(out) * 1e6);
    points.push_back(std::move(p));
  }
  j["segments"] = std::move(points);
  return j;
}

nlohmann::ordered_json mounting_json(const plan::Mounting& m) {
  return {{"input_axis", m.input_axis},
          {"polarity", m.polarity},
          {"orientation", plan::to_string(m.orientation)},
          {"latitude_deg", m.latitude_deg}};
}

}  // namespace

nlohmann::ordered_json calibration_json(store::RunStore& store, std::span<const store::RunId> runs,
                                        const CalibrationRunOptions& o) {
  if (runs.empty()) detail::bad_request("no runs to calibrate");
  if (o.settle_s < 0.0) detail::bad_request("settle_s must not be negative");
  if (!(o.stability_tau_s > 0.0)) detail::bad_request("stability_tau_s must be positive");
  std::vector<RunCal> cals;
  for (store::RunId r : runs) {
    for (const auto& c : cals)
      if (c.run == r) detail::bad_request(detail::run_name(r) + " given twice");
    cals.push_back(load_run(store, r, o));
  }
  const auto run_json = [&](const RunCal& rc) {
    std::vector<const Dwell*> d;
    for (const auto& x : rc.dwells) d.push_back(&x);
    nlohmann::ordered_json j = result_json(rc.cal, d, {}, o.remove_earth_rate);
    j["run_id"] = rc.run;
    j["campaign"] = rc.campaign;
    j["mounting"] = mounting_json(rc.mounting);
    j["bias_stability_deg_h"] = opt(rc.stability_deg_h);
    j["skipped_segments"] = rc.skipped;
    return j;
  };

  nlohmann::ordered_json j;
  j["run_ids"] = runs;
  j["settle_s"] = o.settle_s;
  j["bias_stability_tau_s"] = o.stability_tau_s;
  j["commanded_is"] = "polarity * input_axis_rate_dps (the table rate about the gyro's input axis)";
  nlohmann::ordered_json arr = nlohmann::ordered_json::array();
  for (const auto& rc : cals) arr.push_back(run_json(rc));
  j["runs"] = std::move(arr);
  if (cals.size() == 1) {
    j["pooled"] = nullptr;
    j["repeatability"] = nullptr;
    return j;
  }
  // Pooled: one straight line through every run's dwells. Earth's rate: removed with the first
  // run's mounting (the runs of one gyro on one rig share it; differing ones are flagged).
  std::vector<Dwell> all;
  std::vector<const Dwell*> ptrs;
  std::vector<store::RunId> owners;
  bool same_mounting = true;
  for (const auto& rc : cals) {
    const auto& m0 = cals.front().mounting;
    same_mounting = same_mounting && rc.mounting.orientation == m0.orientation &&
                    rc.mounting.latitude_deg == m0.latitude_deg;
    for (const auto& d : rc.dwells) {
      all.push_back(d);
      owners.push_back(rc.run);
    }
  }
  for (const auto& d : all) ptrs.push_back(&d);
  const auto pooled =
      calibrate_or_throw(all, cal_options(cals.front().mounting, o), "all runs together");
  nlohmann::ordered_json pj = result_json(pooled, ptrs, owners, o.remove_earth_rate);
  pj["same_mounting"] = same_mounting;
  j["pooled"] = std::move(pj);
  std::vector<an::CalibrationResult> results;
  for (const auto& rc : cals) results.push_back(rc.cal);
  const auto rep = an::repeatability(results);
  j["repeatability"] = {{"runs", rep->runs},
                        {"scale_factor_sigma_ppm", rep->scale_factor_sigma_ppm},
                        {"bias_sigma_deg_h", rep->bias_sigma_deg_h},
                        {"scale_factor_mean", rep->scale_factor_mean},
                        {"bias_mean_deg_h", rep->bias_mean_deg_h}};
  return j;
}

}  // namespace fogrig::rig::analysis
