// allan_json(): the Allan deviation of a stored run's rate (raw or filtered, whole run or one
// segment's dwell), with the noise terms and the lines a log-log plot draws.
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "fogrig/filters/analysis/allan.hpp"
#include "fogrig/filters/analysis/noise_terms.hpp"
#include "run_data.hpp"

namespace fogrig::rig::analysis {
namespace {

namespace an = filters::analysis;
using detail::opt;

nlohmann::ordered_json terms_json(const an::NoiseTerms& t) {
  return {{"Q_urad", opt(t.q_urad)},
          {"N_deg_rt_h", opt(t.n_deg_rt_h)},
          {"B_deg_h", opt(t.b_deg_h)},
          {"K_deg_h15", opt(t.k_deg_h15)},
          {"R_deg_h2", opt(t.r_deg_h2)}};
}

// Each present term as the line adev(tau) = coefficient * tau^slope [deg/s, tau in s], from its
// AVAR model (noise_terms.hpp) converted back from the report units.
nlohmann::ordered_json lines_json(const an::NoiseTerms& t) {
  nlohmann::ordered_json lines = nlohmann::ordered_json::array();
  const auto add = [&](const char* term, const std::optional<double>& v, double slope,
                       double coefficient_dps) {
    if (!v) return;
    lines.push_back({{"term", term}, {"slope", slope}, {"coefficient", coefficient_dps}});
  };
  constexpr double kDegPerUrad = 1e-6 * 180.0 / std::numbers::pi;
  if (t.q_urad) add("Q", t.q_urad, -1.0, std::sqrt(3.0) * *t.q_urad * kDegPerUrad);
  if (t.n_deg_rt_h) add("N", t.n_deg_rt_h, -0.5, *t.n_deg_rt_h / 60.0);
  if (t.b_deg_h)
    add("B", t.b_deg_h, 0.0,
        std::sqrt(2.0 * std::numbers::ln2 / std::numbers::pi) * *t.b_deg_h / 3600.0);
  if (t.k_deg_h15) add("K", t.k_deg_h15, 0.5, *t.k_deg_h15 / 216000.0 / std::sqrt(3.0));
  if (t.r_deg_h2) add("R", t.r_deg_h2, 1.0, *t.r_deg_h2 / 1.296e7 / std::sqrt(2.0));
  return lines;
}

}  // namespace

nlohmann::ordered_json allan_json(store::RunStore& store, store::RunId run,
                                  const AllanRunOptions& o) {
  const store::RunInfo info = detail::require_run(store, run);
  const double fs = detail::run_rate_hz(info);
  if (o.method != "fit" && o.method != "slope")
    detail::bad_request("method '" + o.method + "': use fit or slope");
  if (!(o.confidence > 0.0 && o.confidence < 1.0))
    detail::bad_request("confidence " + std::to_string(o.confidence) + " is not in (0, 1)");

  store::SampleRange range;
  nlohmann::ordered_json seg_j = nullptr;
  if (o.segment) {
    const auto segs = store.segments(run);
    const store::Segment* found = nullptr;
    for (const auto& s : segs)
      if (s.segment_index == *o.segment) found = &s;
    if (!found)
      detail::bad_request(detail::run_name(run) + " has no segment " + std::to_string(*o.segment) +
                          " (it has " + std::to_string(segs.size()) + ")");
    if (!found->dwell_start_index || !found->dwell_end_index ||
        *found->dwell_end_index <= *found->dwell_start_index)
      detail::unusable(detail::run_name(run) + " segment " + std::to_string(*o.segment) +
                       " has no recorded dwell");
    range = {*found->dwell_start_index, *found->dwell_end_index - 1};
    seg_j = {{"segment_index", found->segment_index},
             {"kind", found->kind},
             {"input_axis_rate_dps", opt(found->input_axis_rate_dps)},
             {"first_sample_index", range.first},
             {"last_sample_index", range.last}};
  }

  std::vector<double> rate;
  std::vector<std::int64_t> index;
  if (o.filter.empty()) {
    auto cols = store.samples(run, range);
    rate = std::move(cols.rate_dps);
    index = std::move(cols.sample_index);
  } else {
    detail::require_filter(store, run, o.filter);
    auto cols = store.filtered(run, o.filter, range);
    rate = std::move(cols.value);
    index = std::move(cols.sample_index);
  }
  const std::string what = detail::run_name(run) +
                           (o.filter.empty() ? "" : " filter '" + o.filter + "'") +
                           (o.segment ? " segment " + std::to_string(*o.segment) : "");
  for (std::size_t i = 0; i < rate.size(); ++i)
    if (!std::isfinite(rate[i]))
      detail::unusable(what + ": no value at sample_index " + std::to_string(index[i]) +
                       " (the Allan deviation needs a gap-free series)");
  if (rate.size() < 3)
    detail::unusable(what + ": " + std::to_string(rate.size()) +
                     " samples; the Allan deviation needs at least 3");

  an::AllanOptions ao;
  ao.confidence = o.confidence;
  std::vector<std::size_t> m;
  try {
    m = an::parse_tau_set(o.taus, rate.size(), fs, ao.kind);
  } catch (const std::invalid_argument& e) {
    detail::bad_request(std::string("taus: ") + e.what());
  }
  if (m.empty()) detail::bad_request("taus '" + o.taus + "' gives no usable averaging time");
  const auto pts = an::allan_deviation(rate, fs, m, ao);
  const auto slope = an::noise_terms_slope(pts);
  const auto fit = an::noise_terms_fit(pts);
  const auto& chosen = o.method == "slope" ? slope : fit;

  nlohmann::ordered_json j;
  j["run_id"] = run;
  j["signal"] = o.filter.empty() ? "raw" : o.filter;
  j["segment"] = seg_j;
  j["first_sample_index"] = index.front();
  j["n"] = rate.size();
  j["fs"] = fs;
  j["unit"] = "deg/s";
  j["kind"] = "overlapping";
  j["confidence"] = o.confidence;
  // Arrays first: ordered_json keeps members in a vector, a reference into it would dangle.
  nlohmann::ordered_json tau, adev, lo, hi, edf, noise;
  for (const auto& p : pts) {
    tau.push_back(p.tau_s);
    adev.push_back(p.adev);
    lo.push_back(p.adev_lo);
    hi.push_back(p.adev_hi);
    edf.push_back(p.edf);
    noise.push_back(an::noise_name(p.noise));
  }
  j["tau"] = std::move(tau);
  j["adev"] = std::move(adev);
  j["adev_lo"] = std::move(lo);
  j["adev_hi"] = std::move(hi);
  j["edf"] = std::move(edf);
  j["noise"] = std::move(noise);
  j["method"] = o.method;
  j["terms"] = terms_json(chosen);
  j["terms_slope"] = terms_json(slope);
  j["terms_fit"] = terms_json(fit);
  j["lines"] = lines_json(chosen);
  return j;
}

}  // namespace fogrig::rig::analysis
