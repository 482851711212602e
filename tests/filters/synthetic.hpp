#pragma once
// Test helpers (not library code): synthetic FOG records "of similar character" to the paper's
// (docs/algorithms.md §11.5) and the small metrics the tests need (RMSE per segment, the §10
// convergence time). The official segment metrics live in filters/analysis (another module).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include "fogrig/filters/filter.hpp"

namespace fogrig::filters::test {

struct Profile {
  double fs_hz = 100.0;
  std::vector<double> rates_dps;  ///< commanded rate of each segment
  double first_segment_s = 61.0;  ///< > 60 s: the AR fit on 6000 differences sees a constant rate
  double segment_s = 20.0;
  double accel_dps2 = 100.0;  ///< ramp between segments
  double sigma_dps = 0.038;   ///< white rate noise
  double gm_fraction = 0.01;  ///< Gauss-Markov drift std as a fraction of sigma
  double gm_tau_s = 100.0;
  std::uint64_t seed = 1;
};

struct Record {
  double fs_hz = 0.0;
  std::vector<double> truth, z;
  std::vector<std::size_t> seg_begin, seg_end;  ///< segment i: [begin, end); begin = step onset
  std::vector<double> rate;                     ///< commanded rate of segment i
};

inline Record make_record(const Profile& p) {
  Record r;
  r.fs_hz = p.fs_hz;
  std::size_t t = 0;
  for (std::size_t i = 0; i < p.rates_dps.size(); ++i) {
    const double len_s = i == 0 ? p.first_segment_s : p.segment_s;
    const auto n = static_cast<std::size_t>(std::llround(len_s * p.fs_hz));
    r.seg_begin.push_back(t);
    r.seg_end.push_back(t + n);
    r.rate.push_back(p.rates_dps[i]);
    const double from = i == 0 ? p.rates_dps[0] : p.rates_dps[i - 1];
    const double to = p.rates_dps[i];
    for (std::size_t k = 0; k < n; ++k) {
      const double ramp = p.accel_dps2 * static_cast<double>(k) / p.fs_hz;
      const double v = to > from ? std::min(to, from + ramp) : std::max(to, from - ramp);
      r.truth.push_back(v);
    }
    t += n;
  }
  std::mt19937_64 rng(p.seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  const double a = std::exp(-1.0 / (p.gm_tau_s * p.fs_hz));
  const double gm_sigma = p.gm_fraction * p.sigma_dps;
  double b = 0.0;
  r.z.resize(r.truth.size());
  for (std::size_t k = 0; k < r.truth.size(); ++k) {
    b = a * b + std::sqrt(1.0 - a * a) * gm_sigma * n01(rng);
    r.z[k] = r.truth[k] + b + p.sigma_dps * n01(rng);
  }
  return r;
}

/// Table 2 (100 Hz): 50, 20, 10, 8, 6, 4, 2, 0, 0, -2, ..., -50.
inline std::vector<double> table2_rates() {
  return {50, 20, 10, 8, 6, 4, 2, 0, 0, -2, -4, -6, -8, -10, -20, -50};
}

/// Table 3 (200 Hz): 0, -2, 2, -4, 4, ..., -200, 200, 0.
inline std::vector<double> table3_rates() {
  std::vector<double> r{0};
  for (double s : {2, 4, 6, 8, 10, 20, 50, 80, 100, 150, 180, 200}) {
    r.push_back(-s);
    r.push_back(s);
  }
  r.push_back(0);
  return r;
}

inline double rmse(const std::vector<double>& est, const std::vector<double>& truth, std::size_t a,
                   std::size_t b) {
  double s = 0.0;
  for (std::size_t k = a; k < b; ++k) s += (est[k] - truth[k]) * (est[k] - truth[k]);
  return std::sqrt(s / static_cast<double>(b - a));
}

/// RMSE over the whole segment (eq. 47 per table row).
inline double rmse_full(const Record& r, const std::vector<double>& est, std::size_t i) {
  return rmse(est, r.truth, r.seg_begin[i], r.seg_end[i]);
}

/// RMSE over [begin + 2 s, end - 0.5 s] (docs/algorithms.md §10).
inline double rmse_steady(const Record& r, const std::vector<double>& est, std::size_t i) {
  const auto guard = static_cast<std::size_t>(2.0 * r.fs_hz);
  const auto pre = static_cast<std::size_t>(0.5 * r.fs_hz);
  return rmse(est, r.truth, r.seg_begin[i] + guard, r.seg_end[i] - pre);
}

/// Standard deviation of the error over [a, b).
inline double error_std(const Record& r, const std::vector<double>& est, std::size_t a,
                        std::size_t b) {
  double m = 0.0;
  for (std::size_t k = a; k < b; ++k) m += est[k] - r.truth[k];
  m /= static_cast<double>(b - a);
  double s = 0.0;
  for (std::size_t k = a; k < b; ++k) s += (est[k] - r.truth[k] - m) * (est[k] - r.truth[k] - m);
  return std::sqrt(s / static_cast<double>(b - a - 1));
}

/// docs/algorithms.md §10 convergence time of segment i >= 1 [s]: the first time after the onset
/// from which the error, smoothed by a 0.05 s centred moving average, stays within eps = max(0.02
/// |dOmega|, eps_abs) for >= 2 s, searching up to 0.5 s before the next onset. +inf if no such hold
/// fits ("> segment length").
inline double t_conv(const Record& r, const std::vector<double>& est, std::size_t i,
                     double eps_abs) {
  const double fs = r.fs_hz;
  const double eps = std::max(0.02 * std::abs(r.rate[i] - r.rate[i - 1]), eps_abs);
  const std::size_t a = r.seg_begin[i];
  const std::size_t stop = r.seg_end[i] - static_cast<std::size_t>(0.5 * fs);
  const auto hold = static_cast<std::size_t>(2.0 * fs);
  const auto w = static_cast<std::size_t>(std::lround(0.05 * fs));  // window length
  const std::size_t h = w / 2;
  std::vector<double> e(est.size());
  for (std::size_t k = 0; k < est.size(); ++k) e[k] = est[k] - r.truth[k];
  std::size_t run = 0;
  for (std::size_t k = a; k < stop; ++k) {
    const std::size_t lo = k >= h ? k - h : 0, hi = std::min(e.size() - 1, k + h);
    double s = 0.0;
    for (std::size_t j = lo; j <= hi; ++j) s += e[j];
    const double sm = s / static_cast<double>(hi - lo + 1);
    run = std::abs(sm) <= eps ? run + 1 : 0;
    if (run >= hold) return static_cast<double>(k + 1 - run - a) / fs;
  }
  return std::numeric_limits<double>::infinity();
}

inline std::vector<double> values(const std::vector<FilterOutput>& out) {
  std::vector<double> v(out.size());
  for (std::size_t i = 0; i < out.size(); ++i) v[i] = out[i].value_dps;
  return v;
}

inline std::vector<std::uint8_t> flags(const std::vector<FilterOutput>& out) {
  std::vector<std::uint8_t> v(out.size());
  for (std::size_t i = 0; i < out.size(); ++i) v[i] = out[i].flag ? 1 : 0;
  return v;
}

}  // namespace fogrig::filters::test
