// calibration_json(): IEEE Std 952 rate-test calibration of stored runs (each as its logical run)
// from their dwells, and the run-to-run repeatability; CalibrationRecord: the one path from
// dwell samples to the calibration JSON, shared with `fogrig calibrate FILE`.
#include <cmath>
#include <stdexcept>

#include "fogrig/filters/analysis/calibration.hpp"
#include "fogrig/rig/logical_run.hpp"
#include "run_data.hpp"

namespace fogrig::rig::analysis {
namespace {

namespace an = filters::analysis;
using detail::num;
using detail::opt;

struct RunCal {
  store::RunId run = 0;
  store::LogicalRun logical;
  std::string campaign;
  plan::Mounting mounting;
  CalibrationRecord record;
  an::CalibrationResult cal;
};

an::CalibrationOptions cal_options(const plan::Mounting& m, const CalibrationRunOptions& o) {
  an::CalibrationOptions c;
  if (o.remove_earth_rate) c.earth = plan::earth_rate_setup(m);
  c.full_scale_dps = o.full_scale_dps;
  return c;
}

// The dwells of one stored run into `rec`; `tag` the keys naming the run (a logical run of
// several runs) or nothing.
void add_run_dwells(store::RunStore& store, store::RunId run, const plan::Mounting& mounting,
                    const CalibrationRunOptions& o, const nlohmann::ordered_json& tag,
                    CalibrationRecord& rec) {
  for (const auto& s : store.segments(run)) {
    if (s.kind == "wait") continue;  // nothing recorded
    nlohmann::ordered_json where = tag;
    where["segment_index"] = s.segment_index;
    where["kind"] = s.kind;
    const nlohmann::ordered_json& skip_where = where;
    if (!(s.kind == "rate" || s.kind == "rest" || s.kind == "dwell") || !s.input_axis_rate_dps) {
      rec.skip(skip_where, "not a constant-rate step");
      continue;
    }
    if (s.status != store::SegmentStatus::complete) {
      rec.skip(skip_where, "dwell not complete");
      continue;
    }
    if (!s.dwell_start_index || !s.dwell_end_index || *s.dwell_end_index <= *s.dwell_start_index) {
      rec.skip(skip_where, "no recorded dwell");
      continue;
    }
    const auto cols = store.samples(run, {*s.dwell_start_index, *s.dwell_end_index - 1});
    if (cols.size() == 0) {
      rec.skip(skip_where, "no recorded dwell");
      continue;
    }
    // Device time: the experiment's clock (docs/analysis.md, "Times").
    std::vector<double> t(cols.size());
    for (std::size_t i = 0; i < t.size(); ++i)
      t[i] = static_cast<double>(cols.device_t_ns[i]) * 1e-9;
    rec.add_dwell(mounting.polarity * *s.input_axis_rate_dps, t, cols.rate_dps, cols.temperature_c,
                  t.front(), o.settle_s, std::move(where), cols.sample_index);
  }
}

RunCal load_run(store::RunStore& store, const store::LogicalRun& lr, store::RunId run,
                const CalibrationRunOptions& o) {
  RunCal rc;
  rc.run = run;
  rc.logical = lr;
  const store::RunInfo info = detail::require_run(store, lr.root);
  rc.campaign = detail::require_run(store, run).campaign;
  rc.mounting = run_mounting(store, lr.root);
  rc.record.set_rate_hz(detail::run_rate_hz(info));
  for (const store::RunId member : lr.runs) {
    nlohmann::ordered_json tag = nlohmann::ordered_json::object();
    if (!lr.single()) tag["run_id"] = member;
    add_run_dwells(store, member, rc.mounting, o, tag, rc.record);
  }
  rc.cal = rc.record.calibrate(cal_options(rc.mounting, o), detail::run_name(run));
  return rc;
}

nlohmann::ordered_json mounting_json(const plan::Mounting& m) {
  return {{"input_axis", m.input_axis},
          {"polarity", m.polarity},
          {"orientation", plan::to_string(m.orientation)},
          {"latitude_deg", m.latitude_deg}};
}

nlohmann::ordered_json fit_json(const an::RateFit& f) {
  nlohmann::ordered_json j;
  j["model"] = an::to_string(an::CalibrationModel::single_slope);
  j["scale_factor"] = f.scale_factor;
  j["scale_factor_sigma"] = f.scale_factor_sigma;
  j["scale_factor_sigma_ppm"] = num(f.scale_factor_sigma / std::abs(f.scale_factor) * 1e6);
  j["bias_deg_h"] = f.bias_deg_h;
  j["bias_sigma_deg_h"] = f.bias_sigma_deg_h;
  j["nonlinearity_ppm"] = num(f.nonlinearity_max_ppm_fs);
  j["nonlinearity"] = {{"max_ppm_fs", num(f.nonlinearity_max_ppm_fs)},
                       {"sigma_ppm_fs", num(f.nonlinearity_1sigma_ppm_fs)},
                       {"max_ppm_input", opt(f.nonlinearity_max_ppm_input)},
                       {"sigma_ppm_input", opt(f.nonlinearity_1sigma_ppm_input)}};
  j["residual_sigma_dps"] = f.residual_sigma_dps;
  j["dof"] = f.dof;
  return j;
}

}  // namespace

// ---- CalibrationRecord ----------------------------------------------------------------------

void CalibrationRecord::add_dwell(double commanded_dps, std::span<const double> t_s,
                                  std::span<const double> rate_dps,
                                  std::span<const double> temperature_c, double t_start_s,
                                  double settle_s, nlohmann::ordered_json where,
                                  std::span<const std::int64_t> sample_index) {
  const an::DwellStatistics d =
      an::dwell_statistics(t_s, rate_dps, temperature_c, t_start_s, settle_s);
  if (sample_index.size() == rate_dps.size() && d.first < d.end) {
    where["first_sample_index"] = sample_index[d.first];  // the samples averaged, inclusive
    where["last_sample_index"] = sample_index[d.end - 1];
  }
  if (!d.rejected.empty()) {
    where["commanded"] = commanded_dps;
    skip(std::move(where), d.rejected);
    return;
  }
  Dwell w;
  w.seg = {commanded_dps, d.mean_dps, d.n, d.dwell_s, d.mean_sigma_dps, d.temperature_c};
  w.non_finite = d.non_finite;
  w.where = std::move(where);
  dwells_.push_back(std::move(w));
  if (commanded_dps == 0.0) {
    std::vector<double> z;
    z.reserve(d.n);
    for (std::size_t k = d.first; k < d.end; ++k)
      if (std::isfinite(rate_dps[k])) z.push_back(rate_dps[k]);
    zero_rate_dps_.push_back(std::move(z));
  }
}

void CalibrationRecord::skip(nlohmann::ordered_json where, const std::string& reason) {
  where["reason"] = reason;
  skipped_.push_back(std::move(where));
}

an::CalibrationResult CalibrationRecord::calibrate(const an::CalibrationOptions& options,
                                                   const std::string& what) const {
  std::vector<an::RateSegment> segs;
  segs.reserve(dwells_.size());
  for (const auto& d : dwells_) segs.push_back(d.seg);
  try {
    return an::calibrate(segs, options);
  } catch (const std::invalid_argument& e) {
    detail::unusable(what + ": " + e.what());
  }
}

nlohmann::ordered_json CalibrationRecord::json(const an::CalibrationResult& c,
                                               bool earth_rate_removed,
                                               double stability_tau_s) const {
  nlohmann::ordered_json j = calibration_summary_json(c, earth_rate_removed);
  const double fs_out = std::abs(c.scale_factor) * c.full_scale_dps;
  const double fs_out_1 = std::abs(c.single_slope.scale_factor) * c.full_scale_dps;
  nlohmann::ordered_json points = nlohmann::ordered_json::array();
  for (std::size_t i = 0; i < dwells_.size(); ++i) {
    const auto& d = dwells_[i];
    const double out = c.scale_factor * d.seg.commanded_dps;
    nlohmann::ordered_json p = d.where;
    p["commanded"] = d.seg.commanded_dps;
    p["mean"] = d.seg.mean_dps;
    p["mean_sigma"] = opt(d.seg.mean_sigma_dps);
    p["n"] = d.seg.n;
    p["non_finite"] = d.non_finite;
    p["dwell_s"] = d.seg.dwell_s;
    p["temperature_c"] = opt(d.seg.temperature_c);
    p["residual_dps"] = c.residual_dps[i];
    p["residual_ppm_fs"] = num(c.residual_dps[i] / fs_out * 1e6);
    p["residual_ppm_input"] = d.seg.commanded_dps == 0.0
                                  ? nlohmann::ordered_json(nullptr)
                                  : num(c.residual_dps[i] / std::abs(out) * 1e6);
    p["single_slope_residual_dps"] = c.single_slope.residual_dps[i];
    p["single_slope_residual_ppm_fs"] = num(c.single_slope.residual_dps[i] / fs_out_1 * 1e6);
    points.push_back(std::move(p));
  }
  j["segments"] = std::move(points);
  std::optional<double> stability;
  if (fs_hz_) {
    std::vector<std::span<const double>> stretches(zero_rate_dps_.begin(), zero_rate_dps_.end());
    stability = an::bias_stability_deg_h(stretches, *fs_hz_, stability_tau_s);
  }
  j["bias_stability_deg_h"] = opt(stability);
  j["bias_stability_tau_s"] = stability_tau_s;
  j["bias_stability_from"] = "zero-rate dwells, 1-sigma of non-overlapping tau averages";
  j["skipped_segments"] = skipped_;
  return j;
}

CalibrationRecord CalibrationRecord::pooled(
    const std::vector<const CalibrationRecord*>& records,
    const std::function<nlohmann::ordered_json(std::size_t)>& tag) {
  CalibrationRecord all;
  for (std::size_t i = 0; i < records.size(); ++i) {
    const auto extra = tag ? tag(i) : nlohmann::ordered_json::object();
    for (const auto& d : records[i]->dwells_) {
      Dwell x = d;
      nlohmann::ordered_json where = extra;
      for (const auto& [k, v] : d.where.items()) where[k] = v;
      x.where = std::move(where);
      all.dwells_.push_back(std::move(x));
    }
  }
  return all;
}

nlohmann::ordered_json repeatability_json(std::span<const an::CalibrationResult> runs) {
  const auto rep = an::repeatability(runs);
  if (!rep) return nullptr;
  return {{"runs", rep->runs},
          {"scale_factor_sigma_ppm", rep->scale_factor_sigma_ppm},
          {"bias_sigma_deg_h", rep->bias_sigma_deg_h},
          {"scale_factor_mean", rep->scale_factor_mean},
          {"bias_mean_deg_h", rep->bias_mean_deg_h},
          {"model", an::to_string(runs.front().model)}};
}

nlohmann::ordered_json calibration_summary_json(const an::CalibrationResult& c,
                                                bool earth_rate_removed) {
  nlohmann::ordered_json j;
  j["model"] = an::to_string(c.model);
  j["model_description"] = an::describe(c.model);
  // What every *_sigma is (docs/analysis.md, "Uncertainties").
  j["uncertainty"] =
      c.nonlinearity_noise_ppm_fs
          ? "1 sigma: the larger of the least-squares one scaled by the residual variance and the "
            "one the dwells' standard errors give through the fit"
          : "1 sigma: the least-squares one scaled by the residual variance (a dwell without a "
            "standard error)";
  j["scale_factor"] = c.scale_factor;
  j["scale_factor_sigma"] = c.scale_factor_sigma;
  j["scale_factor_sigma_ppm"] = c.scale_factor_sigma / std::abs(c.scale_factor) * 1e6;
  j["bias_deg_h"] = c.bias_deg_h;
  j["bias_sigma_deg_h"] = c.bias_sigma_deg_h;
  j["bias_source"] = c.model == an::CalibrationModel::ieee952_two_slope_temperature
                         ? "intercept of the model at temperature.ref_c"
                         : "intercept of the model";
  j["earth_rate_deg_h"] = c.earth_rate_deg_h;
  j["earth_rate_removed"] = earth_rate_removed;
  j["nonlinearity_ppm"] = c.nonlinearity_max_ppm_fs;
  j["nonlinearity"] = {{"max_ppm_fs", c.nonlinearity_max_ppm_fs},
                       {"sigma_ppm_fs", c.nonlinearity_1sigma_ppm_fs},
                       {"max_ppm_input", opt(c.nonlinearity_max_ppm_input)},
                       {"sigma_ppm_input", opt(c.nonlinearity_1sigma_ppm_input)},
                       {"noise_ppm_fs", opt(c.nonlinearity_noise_ppm_fs)},
                       {"of", "the model's residuals"}};
  j["asymmetry_ppm"] = opt(c.asymmetry_ppm);
  j["asymmetry_sigma_ppm"] = opt(c.asymmetry_sigma_ppm);
  j["scale_factor_positive"] = opt(c.scale_factor_positive);
  j["scale_factor_positive_sigma"] = opt(c.scale_factor_positive_sigma);
  j["scale_factor_negative"] = opt(c.scale_factor_negative);
  j["scale_factor_negative_sigma"] = opt(c.scale_factor_negative_sigma);
  j["temperature"] = {
      {"used", c.temperature_term_used},
      {"ref_c", opt(c.temperature_ref_c)},
      {"span_c", opt(c.temperature_span_c)},
      {"coefficient_deg_h_per_c", opt(c.temperature_coefficient_deg_h_per_c)},
      {"coefficient_sigma_deg_h_per_c", opt(c.temperature_coefficient_sigma_deg_h_per_c)}};
  j["full_scale_dps"] = c.full_scale_dps;
  j["residual_sigma_dps"] = c.residual_sigma_dps;
  j["dof"] = c.dof;
  j["single_slope"] = fit_json(c.single_slope);
  return j;
}

// ---- stored runs ----------------------------------------------------------------------------

nlohmann::ordered_json calibration_json(store::RunStore& store, std::span<const store::RunId> runs,
                                        const CalibrationRunOptions& o) {
  if (runs.empty()) detail::bad_request("no runs to calibrate");
  if (o.settle_s < 0.0) detail::bad_request("settle_s must not be negative");
  if (!(o.stability_tau_s > 0.0)) detail::bad_request("stability_tau_s must be positive");
  for (store::RunId r : runs) (void)detail::require_run(store, r);
  const auto all_runs = store.list_runs();
  std::vector<RunCal> cals;
  for (store::RunId r : runs) {
    const auto lr = store::logical_run(all_runs, r);
    for (const auto& c : cals) {
      if (c.run == r) detail::bad_request(detail::run_name(r) + " given twice");
      if (c.logical.root == lr.root)
        detail::bad_request(detail::run_name(r) + " and " + detail::run_name(c.run) +
                            " are one logical run (linked by resume_of): give one of them");
    }
    cals.push_back(load_run(store, lr, r, o));
  }
  const auto run_json = [&](const RunCal& rc) {
    nlohmann::ordered_json j = rc.record.json(rc.cal, o.remove_earth_rate, o.stability_tau_s);
    j["run_id"] = rc.run;
    j["logical_run"] = {{"root", rc.logical.root},
                        {"runs", rc.logical.runs},
                        {"status", store::to_string(rc.logical.status)}};
    j["campaign"] = rc.campaign;
    j["mounting"] = mounting_json(rc.mounting);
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
  // Pooled: one fit through every run's dwells. Earth's rate: removed with the first run's
  // mounting (the runs of one gyro on one rig share it; differing ones are flagged).
  bool same_mounting = true;
  std::vector<const CalibrationRecord*> recs;
  for (const auto& rc : cals) {
    const auto& m0 = cals.front().mounting;
    same_mounting = same_mounting && rc.mounting.orientation == m0.orientation &&
                    rc.mounting.latitude_deg == m0.latitude_deg;
    recs.push_back(&rc.record);
  }
  const auto all = CalibrationRecord::pooled(recs, [&](std::size_t i) {
    return nlohmann::ordered_json{{"run_id", cals[i].run}};
  });
  const auto pooled = all.calibrate(cal_options(cals.front().mounting, o), "all runs together");
  nlohmann::ordered_json pj = all.json(pooled, o.remove_earth_rate, o.stability_tau_s);
  for (const char* k :
       {"bias_stability_deg_h", "bias_stability_tau_s", "bias_stability_from", "skipped_segments"})
    pj.erase(k);
  pj["same_mounting"] = same_mounting;
  j["pooled"] = std::move(pj);
  std::vector<an::CalibrationResult> results;
  for (const auto& rc : cals) results.push_back(rc.cal);
  j["repeatability"] = repeatability_json(results);
  return j;
}

}  // namespace fogrig::rig::analysis
