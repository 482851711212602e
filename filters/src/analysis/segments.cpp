#include "fogrig/filters/analysis/segments.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace fogrig::filters::analysis {
namespace {

std::size_t samples(double seconds, double fs_hz) {
  return seconds <= 0.0 ? 0 : static_cast<std::size_t>(std::llround(seconds * fs_hz));
}

// A missing value (NaN in the estimate or the truth) is left out of every statistic; it neither
// counts nor poisons the samples around it.
struct Rms {
  double value = std::numeric_limits<double>::quiet_NaN();
  std::size_t n = 0;
};

Rms rms(std::span<const double> a, std::span<const double> b, std::size_t from, std::size_t to) {
  Rms r;
  double s = 0.0;
  for (std::size_t k = from; k < to; ++k) {
    const double e = a[k] - b[k];
    if (!std::isfinite(e)) continue;
    s += e * e;
    ++r.n;
  }
  if (r.n > 0) r.value = std::sqrt(s / static_cast<double>(r.n));
  return r;
}

double error_std(std::span<const double> a, std::span<const double> b, std::size_t from,
                 std::size_t to) {
  double mean = 0.0;
  std::size_t n = 0;
  for (std::size_t k = from; k < to; ++k) {
    const double e = a[k] - b[k];
    if (std::isfinite(e)) mean += e, ++n;
  }
  if (n < 2) return 0.0;
  mean /= static_cast<double>(n);
  double s = 0.0;
  for (std::size_t k = from; k < to; ++k) {
    const double e = a[k] - b[k] - mean;
    if (std::isfinite(e)) s += e * e;
  }
  return std::sqrt(s / static_cast<double>(n - 1));
}

}  // namespace

std::vector<SegmentBounds> find_constant_segments(std::span<const double> commanded_dps,
                                                  double tolerance_dps) {
  std::vector<SegmentBounds> out;
  for (std::size_t k = 0; k < commanded_dps.size(); ++k) {
    if (out.empty() || std::abs(commanded_dps[k] - out.back().commanded_dps) > tolerance_dps) {
      if (!out.empty()) out.back().end = k;
      out.push_back({k, k + 1, commanded_dps[k]});
    }
  }
  if (!out.empty()) out.back().end = commanded_dps.size();
  return out;
}

SegmentMetricsResult segment_metrics(std::span<const double> truth,
                                     std::span<const NamedSeries> filters,
                                     std::span<const SegmentBounds> segments, double fs_hz,
                                     const SegmentMetricOptions& o) {
  if (!(fs_hz > 0.0)) throw std::invalid_argument("segment_metrics: fs must be positive");
  for (const auto& f : filters) {
    if (f.values_dps.size() != truth.size())
      throw std::invalid_argument("segment_metrics: series '" + f.name + "' has " +
                                  std::to_string(f.values_dps.size()) + " samples, the truth " +
                                  std::to_string(truth.size()));
  }
  for (const auto& s : segments) {
    if (s.begin >= s.end || s.end > truth.size())
      throw std::invalid_argument("segment_metrics: segment [" + std::to_string(s.begin) + ", " +
                                  std::to_string(s.end) + ") outside the data");
  }
  SegmentMetricsResult r;
  r.per_filter.resize(filters.size());
  if (segments.empty()) return r;
  const std::size_t guard = samples(o.guard_s, fs_hz);
  const std::size_t pre = samples(o.pre_s, fs_hz);
  const std::size_t hold = std::max<std::size_t>(1, samples(o.hold_s, fs_hz));
  const std::size_t half = samples(o.smooth_s / 2.0, fs_hz);

  // eps_abs from the first segment, over all filters.
  {
    const auto& s0 = segments.front();
    const std::size_t end = s0.end > s0.begin + pre ? s0.end - pre : s0.begin;
    std::size_t from = s0.begin + samples(o.startup_s, fs_hz);
    if (from + 2 > end) from = s0.begin;
    double worst = 0.0;
    for (const auto& f : filters)
      worst = std::max(worst, error_std(f.values_dps, truth, from, end));
    r.eps_abs_dps = o.eps_abs_factor * worst;
  }

  for (std::size_t fi = 0; fi < filters.size(); ++fi) {
    const auto est = filters[fi].values_dps;
    // Smoothed absolute error, centered window of 2 half + 1 samples, truncated at the ends,
    // over the finite errors in the window (none: NaN, outside any band); prefix sums of the
    // finite errors and of their count make it O(n) without one NaN spoiling every later sum.
    std::vector<double> prefix(truth.size() + 1, 0.0);
    std::vector<std::size_t> count(truth.size() + 1, 0);
    for (std::size_t k = 0; k < truth.size(); ++k) {
      const double e = est[k] - truth[k];
      const bool ok = std::isfinite(e);
      prefix[k + 1] = prefix[k] + (ok ? e : 0.0);
      count[k + 1] = count[k] + (ok ? 1 : 0);
    }
    const auto smoothed = [&](std::size_t k) {
      const std::size_t a = k >= half ? k - half : 0;
      const std::size_t b = std::min(truth.size(), k + half + 1);
      const std::size_t c = count[b] - count[a];
      if (c == 0) return std::numeric_limits<double>::quiet_NaN();
      return std::abs((prefix[b] - prefix[a]) / static_cast<double>(c));
    };
    for (std::size_t si = 0; si < segments.size(); ++si) {
      const auto& s = segments[si];
      SegmentMetrics m;
      m.commanded_dps = s.commanded_dps;
      m.step_dps = si == 0 ? 0.0 : s.commanded_dps - segments[si - 1].commanded_dps;
      const Rms full = rms(est, truth, s.begin, s.end);
      m.n_full = full.n;
      m.rmse_full = full.value;
      const std::size_t st_from = s.begin + guard;
      const std::size_t st_to = s.end > s.begin + pre ? s.end - pre : s.begin;
      const Rms steady = rms(est, truth, st_from, st_to);
      m.n_steady = steady.n;
      m.rmse_steady = steady.value;
      if (si > 0) {
        m.band_dps = std::max(o.band_fraction * std::abs(m.step_dps), r.eps_abs_dps);
        // The hold must end by the next onset - pre (the end of the data for the last one).
        const std::size_t limit =
            si + 1 < segments.size()
                ? (segments[si + 1].begin > pre ? segments[si + 1].begin - pre : 0)
                : truth.size();
        std::size_t run = 0;
        for (std::size_t k = s.begin; k < limit; ++k) {
          run = smoothed(k) <= m.band_dps ? run + 1 : 0;
          if (run >= hold) {
            m.t_conv_s = static_cast<double>(k + 1 - hold - s.begin) / fs_hz;
            break;
          }
        }
        m.conv_beyond_segment = !m.t_conv_s.has_value();
      }
      r.per_filter[fi].push_back(m);
    }
  }
  return r;
}

}  // namespace fogrig::filters::analysis
