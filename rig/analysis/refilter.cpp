// refilter(): the registry's filters run offline over a stored run's raw rate, stored as new
// filtered columns. Everything is checked before the first write.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <memory>
#include <set>

#include <nlohmann/json.hpp>

#include "fogrig/filters/registry.hpp"
#include "fogrig/rig/plan_loader.hpp"
#include "run_data.hpp"

namespace fogrig::rig::analysis {
namespace {

// The plans' rule (docs/plans.md, Filters): the label names a stored column.
bool usable_label(const std::string& s) {
  if (s.empty() || s.size() > 64) return false;
  return std::all_of(s.begin(), s.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.' ||
           c == '+';
  });
}

/// The command hints of a stored run on the raw sample index (docs/algorithms.md §13): the runner's
/// "hint" events (what the live filters were given), or, for a run recorded before them, one per
/// constant-rate segment whose input-axis rate differs from the previous one, at its settle
/// start (the command), with the step's acceleration.
struct RunHints {
  std::vector<filters::CommandHint> hints;
  std::vector<double> at_rate;
  // The newest recorded sample each position was extrapolated from (the events' base_sample;
  // NaN for events without it: the sample the position falls on).
  std::vector<double> hint_base, at_rate_base;
  std::string source = "none";
};

RunHints run_hints(store::RunStore& store, store::RunId run, const store::RunInfo& info) {
  RunHints h;
  for (const auto& e : store.events(run)) {
    if (e.kind != "hint" || e.details_json.empty()) continue;
    const auto j = nlohmann::json::parse(e.details_json, nullptr, false);
    if (!j.is_object() || !j.contains("sample") || !j["sample"].is_number()) continue;
    const std::string type = j.value("type", "");
    if (type == "command") {
      filters::CommandHint c;
      c.sample = j["sample"].get<double>();
      c.spread_samples = j.value("spread_samples", 0.0);
      c.delta_dps = j.value("delta_dps", 0.0);
      c.accel_dps2 = j.value("accel_dps2", 0.0);
      h.hints.push_back(c);
      h.hint_base.push_back(j.value("base_sample", std::nan("")));
    } else if (type == "at_rate") {
      h.at_rate.push_back(j["sample"].get<double>());
      h.at_rate_base.push_back(j.value("base_sample", std::nan("")));
    }
  }
  if (!h.hints.empty()) {
    h.source = "events";
    return h;
  }
  const plan::Mounting mounting = run_mounting(store, run);
  const auto accels = detail::step_accels(info);
  double rate = 0.0;  // the table starts at rest; position and sine steps end at rest
  for (const auto& sg : store.segments(run)) {
    if (!detail::constant_rate_segment(sg)) {
      if (sg.kind == "position" || sg.kind == "sine") rate = 0.0;
      continue;
    }
    const double target = mounting.polarity * *sg.input_axis_rate_dps;
    if (sg.settle_start_index && target != rate) {
      filters::CommandHint c;
      c.sample = static_cast<double>(*sg.settle_start_index) - 1.0;  // sent after that sample
      c.delta_dps = target - rate;
      const auto si = static_cast<std::size_t>(sg.step_index);
      c.accel_dps2 = si < accels.size() ? accels[si] : 0.0;
      h.hints.push_back(c);
      h.hint_base.push_back(std::nan(""));
    }
    rate = target;
  }
  if (!h.hints.empty()) h.source = "segments";
  return h;
}

}  // namespace

FilterSpec parse_filter_spec(const std::string& spec) {
  FilterSpec f;
  const auto colon = spec.find(':');
  f.type = spec.substr(0, colon);
  if (f.type.empty())
    detail::bad_request("filter spec '" + spec + "': no filter type before ':' (valid: " +
                        filters::filter_names_list() + ")");
  if (colon != std::string::npos) {
    const std::string rest = spec.substr(colon + 1);
    std::size_t pos = 0;
    while (pos <= rest.size()) {
      const auto comma = std::min(rest.find(',', pos), rest.size());
      const std::string item = rest.substr(pos, comma - pos);
      const auto eq = item.find('=');
      if (eq == std::string::npos || eq == 0 || eq + 1 == item.size())
        detail::bad_request("filter spec '" + spec + "': '" + item +
                            "' is not KEY=VALUE (syntax: TYPE[:KEY=VALUE,...])");
      const std::string key = item.substr(0, eq);
      const std::string value = item.substr(eq + 1);
      if (key == "label") {
        f.label = value;
      } else if (!f.params.emplace(key, value).second) {
        detail::bad_request("filter spec '" + spec + "': parameter '" + key + "' given twice");
      }
      pos = comma + 1;
    }
  }
  if (f.label.empty()) f.label = f.type;
  return f;
}

RefilterResult refilter(store::RunStore& store, store::RunId run,
                        const std::vector<FilterSpec>& specs, const RefilterOptions& o) {
  const store::RunInfo info = detail::require_run(store, run);
  const double fs = detail::run_rate_hz(info);
  if (specs.empty())
    detail::bad_request("no filter given (valid: " + filters::filter_names_list() + ")");

  std::set<std::string> taken;
  for (const auto& f : store.filters(run)) taken.insert(f.filter);
  std::set<std::string> labels;
  std::vector<std::unique_ptr<filters::Filter>> made;
  for (const auto& s : specs) {
    const std::string label = s.label.empty() ? s.type : s.label;
    const std::string ctx = "filter '" + label + "'";
    if (!filters::parse_filter_name(s.type))
      detail::bad_request(ctx + ": unknown filter type '" + s.type +
                          "' (valid: " + filters::filter_names_list() + ")");
    if (!usable_label(label))
      detail::bad_request(ctx + ": a label must be 1-64 letters, digits or - _ . +");
    if (taken.count(label))
      detail::bad_request(detail::run_name(run) + " already has a filter labelled '" + label +
                          "' (give another with label=NAME)");
    if (!labels.insert(label).second)
      detail::bad_request("two filters labelled '" + label + "' (give one label=NAME)");
    const auto issues = plan::check_with_registry(s, fs);
    if (!issues.empty()) {
      std::string msg = ctx + ":";
      for (const auto& i : issues)
        msg +=
            (i.key.empty() ? std::string(" ") : " parameter '" + i.key + "': ") + i.message + ";";
      msg.pop_back();
      detail::bad_request(msg);
    }
    filters::FilterParams base;
    base.fs_hz = fs;
    made.push_back(filters::make_filter(s.type, s.params, base));
  }

  std::int64_t first = 0;
  if (o.start == RefilterStart::first_dwell) {
    bool found = false;
    for (const auto& sg : store.segments(run))
      if (sg.dwell_start_index && !found) {
        first = *sg.dwell_start_index;
        found = true;
      }
    if (!found) detail::unusable(detail::run_name(run) + " has no recorded dwell to start at");
  }
  const auto cols = store.samples(run, {first, INT64_MAX});
  if (cols.size() == 0)
    detail::unusable(detail::run_name(run) + " has no samples from sample_index " +
                     std::to_string(first));

  // The filters' input is what the live pipeline gave them: the stored samples from `first`
  // and, where frames never arrived (table gaps), one missing measurement (NaN) per lost frame
  // before the sample after the gap. `raw_of[i]` is input i's sample index, -1 for a lost frame
  // (no stored row, as live).
  std::vector<store::Gap> gaps;
  for (auto& g : store.gaps(run))
    if (g.sample_index > first && g.frames_missed > 0) gaps.push_back(std::move(g));
  std::sort(gaps.begin(), gaps.end(),
            [](const auto& a, const auto& b) { return a.sample_index < b.sample_index; });
  std::vector<double> input;
  std::vector<std::int64_t> raw_of;
  {
    std::int64_t lost = 0;
    for (const auto& g : gaps) lost += g.frames_missed;
    input.reserve(cols.size() + static_cast<std::size_t>(lost));
    raw_of.reserve(input.capacity());
    std::size_t gi = 0;
    for (std::size_t i = 0; i < cols.size(); ++i) {
      for (; gi < gaps.size() && gaps[gi].sample_index <= cols.sample_index[i]; ++gi)
        if (gaps[gi].sample_index == cols.sample_index[i])
          for (std::int64_t k = 0; k < gaps[gi].frames_missed; ++k) {
            input.push_back(std::numeric_limits<double>::quiet_NaN());
            raw_of.push_back(-1);
          }
      input.push_back(cols.rate_dps[i]);
      raw_of.push_back(cols.sample_index[i]);
    }
  }
  // A raw position on the input index: as live, from the newest sample it was extrapolated from
  // (its input index, lost frames before it counted) plus the frames since.
  const auto to_input = [&](double sample, double base) {
    const double m = std::isfinite(base) ? base : std::floor(sample);
    std::int64_t lost = 0;
    for (const auto& g : gaps) {
      if (static_cast<double>(g.sample_index) > m) break;
      lost += g.frames_missed;
    }
    return sample - static_cast<double>(first) + static_cast<double>(lost);
  };

  // Hints on the filters' input index.
  RunHints hints;
  const bool any_hints = std::any_of(made.begin(), made.end(),
                                     [](const auto& f) { return f->accepts_hints(); });
  if (any_hints) {
    hints = run_hints(store, run, info);
    for (std::size_t i = 0; i < hints.hints.size(); ++i)
      hints.hints[i].sample = to_input(hints.hints[i].sample, hints.hint_base[i]);
    for (std::size_t i = 0; i < hints.at_rate.size(); ++i)
      hints.at_rate[i] = to_input(hints.at_rate[i], hints.at_rate_base[i]);
  }

  RefilterResult result;
  const filters::Seconds dt(1.0 / fs);
  for (std::size_t i = 0; i < specs.size(); ++i) {
    const auto out = made[i]->run(input, dt, hints.hints, hints.at_rate);
    std::vector<store::FilteredValue> values;
    values.reserve(cols.size());
    std::int64_t flagged = 0;
    for (const auto& v : out) {
      const std::int64_t raw = raw_of[v.sample_index];
      if (raw < 0) continue;  // a frame that never arrived has no row (as live)
      const bool failed = v.result == filters::UpdateResult::numerical_failure;
      values.push_back({raw,
                        failed ? std::numeric_limits<double>::quiet_NaN() : v.value_dps,
                        v.flag ? 1 : 0});
      flagged += v.flag ? 1 : 0;
    }
    store::FilterInfo fi;
    fi.filter = specs[i].label.empty() ? specs[i].type : specs[i].label;
    fi.type = specs[i].type;
    fi.params_json = plan::params_json(specs[i]);
    fi.source = "refilter";
    store.add_filtered(run, fi, values);
    RefilterResult::Added added;
    added.label = fi.filter;
    added.type = fi.type;
    added.params_json = fi.params_json;
    added.rows = static_cast<std::int64_t>(values.size());
    added.first_sample_index = first;
    added.flagged = flagged;
    if (made[i]->accepts_hints()) {
      added.hints = static_cast<std::int64_t>(hints.hints.size());
      added.hint_source = hints.source;
    }
    result.added.push_back(std::move(added));
  }
  return result;
}

}  // namespace fogrig::rig::analysis
