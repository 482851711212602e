// segments_json(): docs/algorithms.md §10 metrics per segment and per series (raw and filters) of a
// stored run, against a truth built from the stored segments and the run's mounting.
#include <algorithm>
#include <cmath>
#include <limits>
#include <span>
#include <stdexcept>

#include "fogrig/filters/analysis/segments.hpp"
#include "run_data.hpp"

namespace fogrig::rig::analysis {
namespace {

namespace an = filters::analysis;
using detail::num;
using detail::opt;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct Span {
  const store::Segment* seg = nullptr;
  std::int64_t begin = 0, end = 0;  // sample indices [begin, end)
};

}  // namespace

const char* to_string(TruthModel m) noexcept {
  switch (m) {
    case TruthModel::calibrated:
      return "calibrated";
    case TruthModel::nominal:
      return "nominal";
    case TruthModel::commanded:
      return "commanded";
  }
  return "?";
}

std::optional<TruthModel> parse_truth_model(const std::string& s) noexcept {
  for (auto m : {TruthModel::calibrated, TruthModel::nominal, TruthModel::commanded})
    if (s == to_string(m)) return m;
  return std::nullopt;
}

nlohmann::ordered_json segments_json(store::RunStore& store, store::RunId run,
                                     const SegmentsRunOptions& o) {
  const store::RunInfo info = detail::require_run(store, run);
  const double fs = detail::run_rate_hz(info);
  const plan::Mounting mounting = run_mounting(store, run);

  std::vector<std::string> labels = o.filters;
  if (labels.empty())
    for (const auto& f : store.filters(run)) labels.push_back(f.filter);
  for (const auto& l : labels) detail::require_filter(store, run, l);
  if (labels.empty() && !o.include_raw) detail::bad_request("nothing to evaluate: no series");

  // Segment spans: from the command (settle start) to the next segment's command.
  const auto segs = store.segments(run);
  std::vector<Span> spans;
  for (std::size_t i = 0; i < segs.size(); ++i) {
    if (!segs[i].settle_start_index) continue;
    Span sp{&segs[i], *segs[i].settle_start_index, 0};
    std::optional<std::int64_t> next;
    for (std::size_t k = i + 1; k < segs.size() && !next; ++k) next = segs[k].settle_start_index;
    if (next) {
      sp.end = *next;
    } else if (segs[i].dwell_end_index) {
      sp.end = *segs[i].dwell_end_index;
    } else {
      sp.end = info.sample_count;
    }
    sp.end = std::min(sp.end, info.sample_count);
    if (sp.end > sp.begin) spans.push_back(sp);
  }
  if (spans.empty())
    detail::unusable(detail::run_name(run) + " has no segment with recorded samples");
  const std::int64_t first = spans.front().begin;
  const std::int64_t end = spans.back().end;
  const auto n = static_cast<std::size_t>(end - first);

  // The series, aligned on sample_index (NaN where a filter has no value).
  std::vector<std::string> names;
  std::vector<std::vector<double>> values;
  if (o.include_raw) {
    names.emplace_back("raw");
    auto cols = store.samples(run, {first, end - 1});
    std::vector<double> v(n, kNaN);
    for (std::size_t i = 0; i < cols.size(); ++i)
      v[static_cast<std::size_t>(cols.sample_index[i] - first)] = cols.rate_dps[i];
    values.push_back(std::move(v));
  }
  for (const auto& l : labels) {
    names.push_back(l);
    const auto cols = store.filtered(run, l, {first, end - 1});
    std::vector<double> v(n, kNaN);
    for (std::size_t i = 0; i < cols.size(); ++i)
      v[static_cast<std::size_t>(cols.sample_index[i] - first)] = cols.value[i];
    values.push_back(std::move(v));
  }

  // Truth: r(t) = the commanded input-axis rate, ramped from the previous one at the step's
  // acceleration (if known and asked for) from the command on.
  const std::vector<double> accels = o.ramp ? detail::step_accels(info) : std::vector<double>{};
  std::vector<double> r(n, 0.0);
  double rate = 0.0;
  for (const auto& sp : spans) {
    const auto b = static_cast<std::size_t>(sp.begin - first);
    const auto e = static_cast<std::size_t>(sp.end - first);
    if (!detail::constant_rate_segment(*sp.seg)) {
      rate = 0.0;  // position and sine steps start and end at rest
      continue;
    }
    const double target = mounting.polarity * *sp.seg->input_axis_rate_dps;
    const auto si = static_cast<std::size_t>(sp.seg->step_index);
    const double accel = si < accels.size() ? accels[si] : 0.0;
    for (std::size_t k = b; k < e; ++k) {
      if (accel > 0.0) {
        const double step = accel / fs;
        rate = std::abs(target - rate) <= step ? target : rate + (target > rate ? step : -step);
      } else {
        rate = target;
      }
      r[k] = rate;
    }
  }

  nlohmann::ordered_json truth_j;
  truth_j["model"] = to_string(o.truth);
  double sf = 1.0, bias_dps = 0.0, earth_dps = detail::earth_rate_dps(mounting);
  // The calibration's separate positive and negative scale factors (IEEE 952 model), if any.
  double sf_pos = 1.0, sf_neg = 1.0;
  TruthModel used = o.truth;
  if (o.truth == TruthModel::calibrated) {
    try {
      const store::RunId ids[] = {run};
      const auto cal = calibration_json(store, ids);
      const auto& c = cal["runs"][0];
      sf = sf_pos = sf_neg = c["scale_factor"].get<double>();
      if (c["scale_factor_positive"].is_number() && c["scale_factor_negative"].is_number()) {
        sf_pos = c["scale_factor_positive"].get<double>();
        sf_neg = c["scale_factor_negative"].get<double>();
      }
      bias_dps = c["bias_deg_h"].get<double>() / 3600.0;
      earth_dps = c["earth_rate_deg_h"].get<double>() / 3600.0;
      truth_j["calibration_model"] = c["model"];
    } catch (const AnalysisError& e) {
      used = TruthModel::nominal;
      truth_j["fallback_reason"] = e.what();
    }
  }
  if (o.truth == TruthModel::commanded) earth_dps = 0.0;
  truth_j["used"] = to_string(used);
  truth_j["scale_factor"] = sf;
  truth_j["scale_factor_positive"] = sf_pos;
  truth_j["scale_factor_negative"] = sf_neg;
  truth_j["bias_deg_h"] = bias_dps * 3600.0;
  truth_j["earth_rate_deg_h"] = earth_dps * 3600.0;
  truth_j["polarity"] = mounting.polarity;
  truth_j["ramped"] = !accels.empty();
  truth_j["definition"] =
      "K * (polarity * r(t) + earth_rate) + bias, K = scale_factor_positive where the input is "
      ">= 0, else scale_factor_negative (both the calibration's scale_factor without one), "
      "r(t) = the commanded input-axis rate from each segment's command (settle start), ramped "
      "at the step's acceleration";
  const auto truth_of = [&](double commanded) {
    const double in = commanded + earth_dps;
    return (in >= 0.0 ? sf_pos : sf_neg) * in + bias_dps;
  };
  std::vector<double> truth(n);
  for (std::size_t k = 0; k < n; ++k) truth[k] = truth_of(r[k]);

  // Evaluation starts where every series has a value (live filters start at the first dwell).
  std::size_t start = 0;
  while (start < n && std::any_of(values.begin(), values.end(),
                                  [&](const auto& v) { return !std::isfinite(v[start]); }))
    ++start;

  nlohmann::ordered_json skipped = nlohmann::ordered_json::array();
  std::vector<an::SegmentBounds> bounds;
  std::vector<const Span*> used_spans;
  for (const auto& sp : spans) {
    const auto b = std::max(static_cast<std::size_t>(sp.begin - first), start);
    const auto e = static_cast<std::size_t>(sp.end - first);
    const auto skip = [&](const char* reason) {
      skipped.push_back(
          {{"segment_index", sp.seg->segment_index}, {"kind", sp.seg->kind}, {"reason", reason}});
    };
    if (!detail::constant_rate_segment(*sp.seg)) {
      skip("not a constant-rate step");
      continue;
    }
    if (e <= b) {
      skip("before the first sample every series has a value");
      continue;
    }
    bounds.push_back({b, e, mounting.polarity * *sp.seg->input_axis_rate_dps});
    used_spans.push_back(&sp);
  }
  if (bounds.empty())
    detail::unusable(detail::run_name(run) +
                     " has no constant-rate segment where every series has values");

  // segment_metrics() smooths with prefix sums over the whole arrays: a NaN before the start
  // would poison every later T_conv, so the arrays handed over begin at the start.
  const std::span<const double> truth_eval(truth.data() + start, n - start);
  for (auto& b : bounds) {
    b.begin -= start;
    b.end -= start;
  }
  std::vector<an::NamedSeries> series;
  for (std::size_t i = 0; i < names.size(); ++i)
    series.push_back({names[i], std::span<const double>(values[i].data() + start, n - start)});
  an::SegmentMetricOptions mo;
  mo.guard_s = o.guard_s;
  mo.pre_s = o.pre_s;
  mo.startup_s = o.startup_s;
  const auto res = an::segment_metrics(truth_eval, series, bounds, fs, mo);

  nlohmann::ordered_json j;
  j["run_id"] = run;
  j["fs"] = fs;
  j["truth"] = std::move(truth_j);
  j["series"] = names;
  j["guard_s"] = o.guard_s;
  j["pre_s"] = o.pre_s;
  j["eps_abs_dps"] = num(res.eps_abs_dps);
  j["evaluation_start_sample_index"] = first + static_cast<std::int64_t>(start);
  nlohmann::ordered_json out = nlohmann::ordered_json::array();
  for (std::size_t s = 0; s < bounds.size(); ++s) {
    const auto& sp = *used_spans[s];
    nlohmann::ordered_json sj;
    sj["segment_index"] = sp.seg->segment_index;
    sj["step_index"] = sp.seg->step_index;
    sj["kind"] = sp.seg->kind;
    sj["label"] = sp.seg->label;
    sj["commanded_dps"] = bounds[s].commanded_dps;
    sj["truth_dps"] = truth_of(bounds[s].commanded_dps);
    const auto offset = first + static_cast<std::int64_t>(start);
    sj["first_sample_index"] = offset + static_cast<std::int64_t>(bounds[s].begin);
    sj["end_sample_index"] = offset + static_cast<std::int64_t>(bounds[s].end);
    sj["duration_s"] = static_cast<double>(bounds[s].end - bounds[s].begin) / fs;
    sj["step_dps"] = res.per_filter.front()[s].step_dps;
    nlohmann::ordered_json m;
    for (std::size_t f = 0; f < names.size(); ++f) {
      const auto& x = res.per_filter[f][s];
      m[names[f]] = {{"rmse_full", num(x.rmse_full)},
                     {"rmse_steady", num(x.rmse_steady)},
                     {"n_full", x.n_full},
                     {"n_steady", x.n_steady},
                     {"t_conv_s", opt(x.t_conv_s)},
                     {"conv_beyond_segment", x.conv_beyond_segment},
                     {"band_dps", num(x.band_dps)}};
    }
    sj["metrics"] = std::move(m);
    out.push_back(std::move(sj));
  }
  j["segments"] = std::move(out);
  j["skipped_segments"] = std::move(skipped);
  return j;
}

}  // namespace fogrig::rig::analysis
