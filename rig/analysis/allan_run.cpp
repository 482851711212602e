// allan_json(): the Allan deviation of a stored run's rate (raw or filtered) with the noise
// terms and the lines a log-log plot draws. By default over the run's static data, its rest
// dwells (each, and the longest as the result); or one segment's dwell; or the whole run, rate
// steps included (warned, no term identified). Gap-aware throughout: a record is cut into
// stretches wherever samples are not evenly spaced, and the stretches are pooled, never joined
// (filters::analysis::allan_deviation_pooled(); docs/analysis.md, "allan_json").
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <set>
#include <stdexcept>

#include "fogrig/filters/analysis/allan.hpp"
#include "fogrig/filters/analysis/noise_terms.hpp"
#include "fogrig/rig/logical_run.hpp"
#include "run_data.hpp"

namespace fogrig::rig::analysis {
namespace {

namespace an = filters::analysis;
using detail::opt;
using ojson = nlohmann::ordered_json;

constexpr std::array<const char*, 5> kTermKeys = {"Q_urad", "N_deg_rt_h", "B_deg_h", "K_deg_h15",
                                                  "R_deg_h2"};

// Each present term as the line adev(tau) = coefficient * tau^slope [deg/s, tau in s], from its
// AVAR model (noise_terms.hpp) converted back from the report units.
ojson lines_json(const an::NoiseTerms& t) {
  ojson lines = ojson::array();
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

ojson sigmas_json(const an::NoiseTerms& t) {
  return {{"Q_urad", opt(t.q_urad_sigma)},
          {"N_deg_rt_h", opt(t.n_deg_rt_h_sigma)},
          {"B_deg_h", opt(t.b_deg_h_sigma)},
          {"K_deg_h15", opt(t.k_deg_h15_sigma)},
          {"R_deg_h2", opt(t.r_deg_h2_sigma)}};
}

// Per term: identified, absent, unsupported (noise_terms.hpp, TermStatus), or rate_steps (the
// record has rate steps: nothing is identified from it).
ojson status_json(const an::NoiseTerms& t, bool rate_steps) {
  ojson j = ojson::object();
  for (std::size_t k = 0; k < kTermKeys.size(); ++k)
    j[kTermKeys[k]] = rate_steps ? "rate_steps" : an::to_string(t.status[k]);
  return j;
}

// A record cut where its samples are not evenly spaced: [begin, end) into the value arrays.
struct Stretch {
  std::size_t begin = 0, end = 0;
};

// One analysed record: the samples (raw or filtered) of one dwell or run, and its stretches.
struct Record {
  store::RunId run = 0;
  std::vector<double> value;
  std::vector<std::int64_t> index;
  std::vector<Stretch> stretches;  // at least 3 samples each
  // Why it was cut, and what was left out.
  std::int64_t gaps = 0;               // rows of table gaps (frames lost)
  std::int64_t device_time_jumps = 0;  // device time jumps the gaps table does not have
  std::int64_t missing_values = 0;     // NULL/NaN values, left out
  std::int64_t missing_rows = 0;       // sample indices inside without a row (a filter's)
  std::int64_t short_samples = 0;      // samples of stretches shorter than 3, left out
  [[nodiscard]] std::size_t used() const {
    std::size_t n = 0;
    for (const auto& s : stretches) n += s.end - s.begin;
    return n;
  }
  [[nodiscard]] std::size_t longest() const {
    std::size_t n = 0;
    for (const auto& s : stretches) n = std::max(n, s.end - s.begin);
    return n;
  }
};

// The samples of `run` in `range` (raw or the filter's), cut into stretches at: a row of table
// gaps (its sample_index is the first sample after the gap), a device-time step other than one
// frame period (a gap the gaps table does not have: databases of schema 1), a sample index
// without a row (a filter that has no value there), and a missing value (NULL, read as NaN;
// left out). Nothing is interpolated.
Record load_record(store::RunStore& store, store::RunId run, double fs, store::SampleRange range,
                   const std::string& filter) {
  Record r;
  r.run = run;
  auto cols = store.samples(run, range);
  std::vector<std::int64_t> device_t;
  if (filter.empty()) {
    r.value = std::move(cols.rate_dps);
    r.index = std::move(cols.sample_index);
    device_t = std::move(cols.device_t_ns);
  } else {
    auto f = store.filtered(run, filter, range);
    r.value = std::move(f.value);
    r.index = std::move(f.sample_index);
    // The device time of each filtered value's sample (filtered rows are a subset of samples).
    device_t.resize(r.index.size(), 0);
    std::size_t k = 0;
    for (std::size_t i = 0; i < r.index.size(); ++i) {
      while (k < cols.size() && cols.sample_index[k] < r.index[i]) ++k;
      device_t[i] = k < cols.size() && cols.sample_index[k] == r.index[i]
                        ? cols.device_t_ns[k]
                        : std::numeric_limits<std::int64_t>::min();
    }
  }
  std::set<std::int64_t> gap_at;
  for (const auto& g : store.gaps(run))
    if (g.frames_missed > 0) gap_at.insert(g.sample_index);
  const double period_ns = 1e9 / fs;
  std::optional<std::size_t> open;  // start of the stretch being built
  std::optional<std::size_t> prev;  // the last sample taken
  const auto close = [&](std::size_t end) {
    if (!open) return;
    if (end - *open >= 3)
      r.stretches.push_back({*open, end});
    else
      r.short_samples += static_cast<std::int64_t>(end - *open);
    open.reset();
  };
  for (std::size_t i = 0; i < r.value.size(); ++i) {
    if (!std::isfinite(r.value[i])) {
      ++r.missing_values;
      close(i);
      continue;  // `prev` stays: the next value is not adjacent to it
    }
    bool cut = false;
    if (prev) {
      const std::int64_t step_index = r.index[i] - r.index[*prev];
      const bool gap_row = gap_at.count(r.index[i]) > 0 && step_index >= 1;
      if (gap_row) {
        ++r.gaps;
        cut = true;
      }
      if (step_index != 1) {
        if (*prev + 1 == i) r.missing_rows += step_index - 1;  // rows absent, not NaN values
        cut = true;
      } else if (!gap_row) {
        const auto a = device_t[*prev], b = device_t[i];
        const bool known = a != std::numeric_limits<std::int64_t>::min() &&
                           b != std::numeric_limits<std::int64_t>::min();
        if (known && std::abs(static_cast<double>(b - a) - period_ns) > 0.5 * period_ns) {
          ++r.device_time_jumps;
          cut = true;
        }
      }
    }
    if (cut || !open || (prev && *prev + 1 != i)) close(i);
    if (!open) open = i;
    prev = i;
  }
  close(r.value.size());
  return r;
}

ojson stretches_json(const Record& r) {
  ojson a = ojson::array();
  for (const auto& s : r.stretches)
    a.push_back({{"first_sample_index", r.index[s.begin]},
                 {"last_sample_index", r.index[s.end - 1]},
                 {"n", s.end - s.begin}});
  return a;
}

ojson cuts_json(const Record& r) {
  return {{"gaps", r.gaps},
          {"device_time_jumps", r.device_time_jumps},
          {"missing_values", r.missing_values},
          {"missing_rows", r.missing_rows},
          {"samples_left_out",
           r.missing_values + r.short_samples}};
}

// The curve, the terms of both methods and the record's description, for one record. `m`: the
// cluster sizes (of the longest record analysed together); `rate_steps`: no term is identified.
ojson analyse(const Record& r, double fs, const std::vector<std::size_t>& m,
              const AllanRunOptions& o, bool rate_steps) {
  std::vector<std::span<const double>> spans;
  for (const auto& s : r.stretches)
    spans.emplace_back(r.value.data() + s.begin, s.end - s.begin);
  an::AllanOptions ao;
  ao.confidence = o.confidence;
  std::vector<an::AllanPoint> pts;
  try {
    pts = an::allan_deviation_pooled(spans, fs, m, ao);
  } catch (const std::invalid_argument& e) {
    detail::unusable(detail::run_name(r.run) + ": " + e.what());
  }
  an::NoiseTerms slope = an::noise_terms_slope(pts);
  an::NoiseTerms fit = an::noise_terms_fit(pts);
  if (rate_steps) {  // never fitted to steps: the curve is shown, no term is identified
    slope = {};
    fit = {};
  }
  const auto& chosen = o.method == "slope" ? slope : fit;
  ojson j;
  j["first_sample_index"] = r.index[r.stretches.front().begin];
  j["last_sample_index"] = r.index[r.stretches.back().end - 1];
  j["n"] = r.used();
  j["stretch_count"] = r.stretches.size();
  j["stretches"] = stretches_json(r);
  j["cuts"] = cuts_json(r);
  j["curve"] = allan_curve_json(pts);
  j["terms"] = noise_terms_json(chosen);
  j["terms_sigma"] = sigmas_json(chosen);
  j["terms_status"] = status_json(chosen, rate_steps);
  j["terms_slope"] = noise_terms_json(slope);
  j["terms_fit"] = noise_terms_json(fit);
  const auto range = an::supported_tau_range(pts);
  j["supported_tau_s"] =
      range ? ojson{{"min", range->min_s}, {"max", range->max_s}} : ojson(nullptr);
  j["lines"] = lines_json(chosen);
  return j;
}

ojson segment_json(const store::Segment& s, const Record& r, bool tag_run) {
  ojson j;
  if (tag_run) j["run_id"] = r.run;
  j["segment_index"] = s.segment_index;
  j["kind"] = s.kind;
  j["label"] = s.label;
  j["status"] = store::to_string(s.status);
  j["input_axis_rate_dps"] = opt(s.input_axis_rate_dps);
  j["first_sample_index"] = r.index[r.stretches.front().begin];
  j["last_sample_index"] = r.index[r.stretches.back().end - 1];
  if (s.dwell_start_index && s.dwell_end_index) {
    j["dwell_first_sample_index"] = *s.dwell_start_index;
    j["dwell_last_sample_index"] = *s.dwell_end_index - 1;
  }
  return j;
}

// A segment in which the table moves: a commanded non-zero rate about the input axis or any
// axis, or a move (position, sine).
bool commands_motion(const store::Segment& s) {
  if (s.kind == "position" || s.kind == "sine" || s.kind == "ladder") return true;
  const auto nonzero = [](const std::optional<double>& v) { return v && *v != 0.0; };
  return nonzero(s.input_axis_rate_dps) || nonzero(s.commanded_rate_dps);
}

std::string index_list(const std::vector<std::int64_t>& v) {
  std::string out;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (i > 0) out += ", ";
    if (i == 8 && v.size() > 10) {
      out += "... " + std::to_string(v.back());
      break;
    }
    out += std::to_string(v[i]);
  }
  return out;
}

std::vector<std::size_t> cluster_sizes(const AllanRunOptions& o, std::size_t n, double fs) {
  std::vector<std::size_t> m;
  try {
    m = an::parse_tau_set(o.taus, n, fs, an::AllanKind::overlapping);
  } catch (const std::invalid_argument& e) {
    detail::bad_request(std::string("taus: ") + e.what());
  }
  if (m.empty()) detail::bad_request("taus '" + o.taus + "' gives no usable averaging time");
  return m;
}

void copy_keys(ojson& to, const ojson& from, std::initializer_list<const char*> keys) {
  for (const char* k : keys) to[k] = from[k];
}

// The result's keys at the top level, in today's order (the contract of docs/analysis.md):
// run_id, signal, segment, first_sample_index, n, fs, unit, kind, confidence, the curve, method,
// terms, terms_slope, terms_fit, lines; then what was added.
ojson top_level(store::RunId run, const AllanRunOptions& o, double fs, ojson segment,
                const ojson& a) {
  ojson j;
  j["run_id"] = run;
  j["signal"] = o.filter.empty() ? "raw" : o.filter;
  j["segment"] = std::move(segment);
  j["first_sample_index"] = a["first_sample_index"];
  j["n"] = a["n"];
  j["fs"] = fs;
  j["unit"] = "deg/s";
  j["kind"] = "overlapping";
  j["confidence"] = o.confidence;
  j.update(a["curve"]);
  j["method"] = o.method;
  copy_keys(j, a, {"terms", "terms_slope", "terms_fit", "lines", "terms_sigma", "terms_status",
                   "supported_tau_s", "last_sample_index", "stretch_count", "stretches", "cuts"});
  return j;
}

std::string what_of(store::RunId run, const AllanRunOptions& o) {
  return detail::run_name(run) + (o.filter.empty() ? "" : " filter '" + o.filter + "'");
}

const char* kNoRestHint =
    "give --segment N (API: segment=N) for one segment's dwell (`fogrig show` lists them) or "
    "--whole-run (API: whole_run=1) for the whole run, rate steps included";

}  // namespace

nlohmann::ordered_json noise_terms_json(const an::NoiseTerms& t) {
  return {{"Q_urad", opt(t.q_urad)},
          {"N_deg_rt_h", opt(t.n_deg_rt_h)},
          {"B_deg_h", opt(t.b_deg_h)},
          {"K_deg_h15", opt(t.k_deg_h15)},
          {"R_deg_h2", opt(t.r_deg_h2)}};
}

nlohmann::ordered_json allan_curve_json(std::span<const an::AllanPoint> points, bool noise_forced) {
  // Arrays first: ordered_json keeps members in a vector, a reference into it would dangle.
  nlohmann::ordered_json tau = ojson::array(), adev = ojson::array(), lo = ojson::array(),
                         hi = ojson::array(), mm = ojson::array(), edf = ojson::array(),
                         noise = ojson::array(), identified = ojson::array();
  for (const auto& p : points) {
    tau.push_back(p.tau_s);
    adev.push_back(p.adev);
    lo.push_back(p.adev_lo);
    hi.push_back(p.adev_hi);
    mm.push_back(p.m);
    edf.push_back(p.edf);
    noise.push_back(an::noise_name(p.noise));
    identified.push_back(p.noise_from_acf || noise_forced);
  }
  nlohmann::ordered_json j;
  j["tau"] = std::move(tau);
  j["adev"] = std::move(adev);
  j["adev_lo"] = std::move(lo);
  j["adev_hi"] = std::move(hi);
  j["m"] = std::move(mm);
  j["edf"] = std::move(edf);
  j["noise"] = std::move(noise);
  j["noise_identified"] = std::move(identified);
  return j;
}

nlohmann::ordered_json allan_json(store::RunStore& store, store::RunId run,
                                  const AllanRunOptions& o) {
  const store::RunInfo info = detail::require_run(store, run);
  const double fs = detail::run_rate_hz(info);
  if (o.method != "fit" && o.method != "slope")
    detail::bad_request("method '" + o.method + "': use fit or slope");
  if (!(o.confidence > 0.0 && o.confidence < 1.0))
    detail::bad_request("confidence " + std::to_string(o.confidence) + " is not in (0, 1)");
  if (o.segment && o.whole_run)
    detail::bad_request("segment and whole_run exclude each other: give one of them");
  if (!o.filter.empty()) detail::require_filter(store, run, o.filter);
  const std::string what = what_of(run, o);

  // ---- one segment's dwell ----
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
    const Record r = load_record(store, run, fs,
                                 {*found->dwell_start_index, *found->dwell_end_index - 1}, o.filter);
    if (r.stretches.empty())
      detail::unusable(what + " segment " + std::to_string(*o.segment) +
                       ": no 3 evenly spaced samples in its dwell (the Allan deviation needs at "
                       "least 3)");
    // A sine's dwell is the table moving: no noise term from it.
    const bool moving = found->kind == "sine";
    const ojson a = analyse(r, fs, cluster_sizes(o, r.longest(), fs), o, moving);
    ojson j = top_level(run, o, fs, segment_json(*found, r, false), a);
    j["source"] = "segment";
    j["segments_used"] = ojson::array({{{"run_id", run}, {"segment_index", found->segment_index}}});
    j["rate_steps"] = moving;
    ojson warnings = ojson::array();
    if (moving)
      warnings.push_back(what + " segment " + std::to_string(found->segment_index) +
                         " is a sine: the table moves during its dwell, so no noise term is "
                         "identified from it");
    if (found->status != store::SegmentStatus::complete)
      warnings.push_back(what + " segment " + std::to_string(found->segment_index) + " is " +
                         store::to_string(found->status) + ": its dwell as far as it was recorded");
    j["warnings"] = std::move(warnings);
    return j;
  }

  const auto all_runs = store.list_runs();
  const store::LogicalRun lr = store::logical_run(all_runs, run);
  const bool tag = !lr.single();
  ojson logical = {{"root", lr.root}, {"runs", lr.runs}};

  // ---- the whole run (each member of its logical run), rate steps included ----
  if (o.whole_run) {
    Record r;
    r.run = run;
    std::vector<std::int64_t> moving;
    ojson used = ojson::array();
    for (const store::RunId member : lr.runs) {
      if (!o.filter.empty()) {
        bool has = false;
        for (const auto& f : store.filters(member)) has = has || f.filter == o.filter;
        if (!has) continue;  // a resumption recorded without that filter
      }
      for (const auto& s : store.segments(member)) {
        used.push_back({{"run_id", member}, {"segment_index", s.segment_index}});
        if (commands_motion(s)) moving.push_back(s.segment_index);
      }
      // Each member's record appended as its own stretches: a resumption is a new recording.
      Record m = load_record(store, member, fs, {}, o.filter);
      const std::size_t base = r.value.size();
      r.value.insert(r.value.end(), m.value.begin(), m.value.end());
      r.index.insert(r.index.end(), m.index.begin(), m.index.end());
      for (auto s : m.stretches) r.stretches.push_back({s.begin + base, s.end + base});
      r.gaps += m.gaps;
      r.device_time_jumps += m.device_time_jumps;
      r.missing_values += m.missing_values;
      r.missing_rows += m.missing_rows;
      r.short_samples += m.short_samples;
    }
    if (r.stretches.empty())
      detail::unusable(what + ": no 3 evenly spaced samples (the Allan deviation needs at least 3)");
    const bool steps = !moving.empty();
    const ojson a = analyse(r, fs, cluster_sizes(o, r.longest(), fs), o, steps);
    ojson j = top_level(run, o, fs, nullptr, a);
    j["source"] = "whole_run";
    j["segments_used"] = std::move(used);
    j["rate_steps"] = steps;
    j["logical_run"] = logical;
    ojson warnings = ojson::array();
    if (steps)
      warnings.push_back(
          what + " has rate steps (" + std::to_string(moving.size()) +
          " segment(s) command the table: " + index_list(moving) +
          "): the whole-run deviation is the steps', not the gyro's noise, so no noise term is "
          "identified from it; the rest dwells (the default) or --segment N give the noise");
    j["warnings"] = std::move(warnings);
    return j;
  }

  // ---- the rest dwells: the static data ----
  struct Rest {
    store::Segment seg;
    Record rec;
  };
  std::vector<Rest> rests;
  ojson skipped = ojson::array();
  std::size_t rest_segments = 0;
  for (const store::RunId member : lr.runs) {
    bool has_filter = o.filter.empty();
    for (const auto& f : store.filters(member)) has_filter = has_filter || f.filter == o.filter;
    for (const auto& s : store.segments(member)) {
      if (s.kind != "rest") continue;
      ++rest_segments;
      ojson where;
      if (tag) where["run_id"] = member;
      where["segment_index"] = s.segment_index;
      const auto skip = [&](const std::string& reason) {
        ojson w = where;
        w["reason"] = reason;
        skipped.push_back(std::move(w));
      };
      if (!has_filter) {
        skip("run " + std::to_string(member) + " has no filter '" + o.filter + "'");
        continue;
      }
      if (s.status != store::SegmentStatus::complete) {
        skip(std::string("dwell not complete (") + store::to_string(s.status) + ")");
        continue;
      }
      if (!s.dwell_start_index || !s.dwell_end_index ||
          *s.dwell_end_index <= *s.dwell_start_index) {
        skip("no recorded dwell");
        continue;
      }
      Record r = load_record(store, member, fs, {*s.dwell_start_index, *s.dwell_end_index - 1},
                             o.filter);
      if (r.stretches.empty()) {
        skip("no 3 evenly spaced samples in its dwell");
        continue;
      }
      rests.push_back({s, std::move(r)});
    }
  }
  if (rests.empty()) {
    if (rest_segments == 0)
      detail::unusable(what + " has no rest dwell (static data) for the Allan deviation: " +
                       kNoRestHint);
    std::string why;
    for (const auto& s : skipped)
      why += (why.empty() ? "" : "; ") + std::string("segment ") +
             std::to_string(s["segment_index"].get<std::int64_t>()) + ": " +
             s["reason"].get<std::string>();
    detail::unusable(what + " has no usable rest dwell (" + why + "): " + kNoRestHint);
  }
  // The result: the rest with the most samples analysed (the earliest of equals).
  std::size_t best = 0, longest_stretch = 0;
  for (std::size_t i = 0; i < rests.size(); ++i) {
    if (rests[i].rec.used() > rests[best].rec.used()) best = i;
    longest_stretch = std::max(longest_stretch, rests[i].rec.longest());
  }
  // One tau set for every rest (validated against the longest stretch); shorter rests have
  // fewer points.
  const auto m = cluster_sizes(o, longest_stretch, fs);
  ojson list = ojson::array();
  ojson used = ojson::array();
  ojson result;
  for (std::size_t i = 0; i < rests.size(); ++i) {
    const auto& rest = rests[i];
    ojson a = analyse(rest.rec, fs, m, o, false);
    ojson e = segment_json(rest.seg, rest.rec, true);
    e["longest"] = i == best;
    e["n"] = a["n"];
    e["dwell_s"] = static_cast<double>(*rest.seg.dwell_end_index - *rest.seg.dwell_start_index) / fs;
    copy_keys(e, a, {"stretch_count", "stretches", "cuts"});
    e.update(a["curve"]);
    copy_keys(e, a, {"terms", "terms_sigma", "terms_status", "terms_slope", "terms_fit",
                     "supported_tau_s", "lines"});
    list.push_back(std::move(e));
    used.push_back({{"run_id", rest.rec.run}, {"segment_index", rest.seg.segment_index}});
    if (i == best) result = std::move(a);
  }
  ojson j = top_level(run, o, fs, segment_json(rests[best].seg, rests[best].rec, true), result);
  j["source"] = "rests";
  j["segments_used"] = std::move(used);
  j["rate_steps"] = false;
  j["logical_run"] = logical;
  j["rests"] = std::move(list);
  j["skipped_segments"] = std::move(skipped);
  j["warnings"] = ojson::array();
  return j;
}

}  // namespace fogrig::rig::analysis
