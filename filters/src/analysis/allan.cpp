#include "fogrig/filters/analysis/allan.hpp"

#include <sys/mman.h>

#include <algorithm>
#include <boost/math/distributions/chi_squared.hpp>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <new>
#include <stdexcept>

namespace fogrig::filters::analysis {
namespace {

// A large array of doubles, uninitialized (no memset of 80 MB before it is written anyway), on
// transparent huge pages where the kernel offers them: a 10^7-sample record otherwise costs
// 20 000 page faults, which on a virtual machine took longer than the whole computation.
class Doubles {
 public:
  explicit Doubles(std::size_t n) : n_(n) {
    constexpr std::size_t kHuge = std::size_t{2} << 20;
    void* p = nullptr;
    if (n * sizeof(double) >= 4 * kHuge) {
      const std::size_t bytes = (n * sizeof(double) + kHuge - 1) / kHuge * kHuge;
      p = std::aligned_alloc(kHuge, bytes);
#ifdef __linux__
      if (p != nullptr) (void)::madvise(p, bytes, MADV_HUGEPAGE);  // advice: failure is harmless
#endif
    } else {
      p = std::malloc(std::max<std::size_t>(n, 1) *
                      sizeof(double));  // short records: no 2 MB pages
    }
    if (p == nullptr) throw std::bad_alloc();
    data_.reset(static_cast<double*>(p));
  }
  double* data() noexcept {
    return data_.get();
  }
  const double* data() const noexcept {
    return data_.get();
  }
  double operator[](std::size_t i) const noexcept {
    return data_[i];
  }
  [[nodiscard]] std::size_t size() const noexcept {
    return n_;
  }

 private:
  struct Free {
    void operator()(double* p) const noexcept { std::free(p); }
  };
  std::unique_ptr<double[], Free> data_;
  std::size_t n_;
};

// Rate samples near the ends of the double range (|rate| > 2^500, or all below 2^-500) are
// scaled by 2^shift before anything is summed or squared: the sums, the second differences and
// their squares then stay far from overflow and underflow. Scaling by a power of two is exact,
// so a record that needs no scaling (shift 0, every real one) gives bit-identical results.
constexpr int kSafeExponent = 500;

// theta_j = tau0 * sum_{k<j} (rate_k 2^shift - mean), j = 0..n, with *shift chosen as above and
// tau0 the mantissa of the sample period (its power of two cancels in the deviation).
// Removing the mean keeps theta a random
// walk around zero instead of a ramp: with a 10 deg/s offset over 10^7 samples the ramp would
// reach 10^6 deg and its rounding (1e-10 deg) would swamp the second differences of a quiet gyro.
// The mean by four-way pairwise partial sums; the running sum compensated (Kahan).
template <class Scaled>
Doubles integrate_scaled(std::span<const double> rate, double mean, double tau0, Scaled value) {
  const std::size_t n = rate.size();
  Doubles theta(n + 1);
  double* th = theta.data();
  th[0] = 0.0;
  // Two-level running sum: a plain sum within blocks of kBlock samples (short, small partial
  // sums, one dependent add per sample), the block bases carried compensated (Kahan). Same
  // accuracy as compensating every sample (each stored theta is rounded once either way),
  // at a quarter of the dependency chain.
  constexpr std::size_t kBlock = 1024;
  double base = 0.0, c = 0.0;
  for (std::size_t b = 0; b < n; b += kBlock) {
    const std::size_t e = std::min(n, b + kBlock);
    double local = 0.0;
    for (std::size_t k = b; k < e; ++k) {
      local += (value(rate[k]) - mean) * tau0;
      th[k + 1] = base + local;
    }
    const double y = local - c;
    const double t = base + y;
    c = (t - base) - y;
    base = t;
  }
  return theta;
}

Doubles integrate(std::span<const double> rate, double tau0, int* shift) {
  const std::size_t n = rate.size();
  // The mean, the largest magnitude, and a check for NaN/infinity (all exponent bits set)
  // folded into the same pass: an OR of flags and a max vectorize, a loop of isfinite() with an
  // early exit does not.
  constexpr std::uint64_t kExp = 0x7ff0000000000000ULL;
  std::uint64_t bad = 0;
  double m0 = 0.0, m1 = 0.0, m2 = 0.0, m3 = 0.0;
  double a0 = 0.0, a1 = 0.0, a2 = 0.0, a3 = 0.0;
  std::size_t k = 0;
  const auto flag = [](double v) {
    std::uint64_t bits = 0;
    std::memcpy(&bits, &v, sizeof bits);
    return static_cast<std::uint64_t>((bits & kExp) == kExp);
  };
  for (; k + 4 <= n; k += 4) {
    m0 += rate[k];
    m1 += rate[k + 1];
    m2 += rate[k + 2];
    m3 += rate[k + 3];
    a0 = std::max(a0, std::fabs(rate[k]));
    a1 = std::max(a1, std::fabs(rate[k + 1]));
    a2 = std::max(a2, std::fabs(rate[k + 2]));
    a3 = std::max(a3, std::fabs(rate[k + 3]));
    bad |= flag(rate[k]) | flag(rate[k + 1]) | flag(rate[k + 2]) | flag(rate[k + 3]);
  }
  for (; k < n; ++k) {
    m0 += rate[k];
    a0 = std::max(a0, std::fabs(rate[k]));
    bad |= flag(rate[k]);
  }
  if (bad != 0) {
    for (k = 0; k < n; ++k) {
      if (!std::isfinite(rate[k]))
        throw std::invalid_argument("rate sample " + std::to_string(k) + " is not a finite number");
    }
  }
  const double largest = std::max(std::max(a0, a1), std::max(a2, a3));
  *shift = 0;
  if (largest > std::ldexp(1.0, kSafeExponent) ||
      (largest > 0.0 && largest < std::ldexp(1.0, -kSafeExponent)))
    *shift = -std::ilogb(largest);  // largest * 2^shift in [1, 2)
  if (*shift == 0) {
    const double mean = ((m0 + m1) + (m2 + m3)) / static_cast<double>(n);
    return integrate_scaled(rate, mean, tau0, [](double v) { return v; });
  }
  const auto run = [&](auto scaled) {
    // The same four partial sums, in the same order, as above: the mean of the scaled samples
    // is then the scaled mean exactly.
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    std::size_t j = 0;
    for (; j + 4 <= n; j += 4) {
      s0 += scaled(rate[j]);
      s1 += scaled(rate[j + 1]);
      s2 += scaled(rate[j + 2]);
      s3 += scaled(rate[j + 3]);
    }
    for (; j < n; ++j) s0 += scaled(rate[j]);
    return integrate_scaled(rate, ((s0 + s1) + (s2 + s3)) / static_cast<double>(n), tau0, scaled);
  };
  const int s = *shift;
  // A product with 2^s is as exact as ldexp (one correctly rounded operation) and much faster;
  // 2^s is a double for s up to 1023, beyond (subnormal samples) ldexp does it.
  if (s >= -1022 && s <= 1023) {
    const double factor = std::ldexp(1.0, s);
    return run([factor](double v) { return v * factor; });
  }
  return run([s](double v) { return std::ldexp(v, s); });
}

// Overlapping sums of all cluster sizes in one cache-blocked sweep over j: the angle points a
// block reads at j + m and j + 2m are read again, as j, m and 2m samples later, while still in
// cache (for the small m, within the block; for octave sets, theta_{j+2m} of one m is
// theta_{j+m'} of the next), so the record streams through memory about once.
constexpr std::size_t kFusedBlock = 4096;

// Sum of squared second differences at stride 1 for j in [from, to).
// Built twice where the compiler can (x86-64-v3: AVX2 + FMA, and baseline), picked at load
// time: the same source, 2-4x the lanes on machines that have them.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && \
    !defined(__SANITIZE_ADDRESS__)
#define FOGRIG_MULTIVERSION __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define FOGRIG_MULTIVERSION
#endif

// Four doubles (GCC/Clang vector extension): AVX in the x86-64-v3 clone, two SSE2 halves in the
// baseline. Lane l accumulates j = l mod 4, so no sum is reassociated across the run.
using Double4 = double __attribute__((vector_size(32)));

// Internal and inlined: no call passes a Double4 across an ABI boundary.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"
inline Double4 load4(const double* p) noexcept {
  Double4 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

FOGRIG_MULTIVERSION
double overlapping_sum(const double* theta, std::size_t m, std::size_t from, std::size_t to) {
  const double* a = theta;
  const double* b = theta + m;
  const double* c = theta + 2 * m;
  Double4 s0 = {0.0, 0.0, 0.0, 0.0};
  Double4 s1 = s0;
  std::size_t j = from;
  for (; j + 8 <= to; j += 8) {
    const Double4 d0 = load4(c + j) - 2.0 * load4(b + j) + load4(a + j);
    const Double4 d1 = load4(c + j + 4) - 2.0 * load4(b + j + 4) + load4(a + j + 4);
    s0 += d0 * d0;
    s1 += d1 * d1;
  }
  const Double4 s = s0 + s1;
  double tail = 0.0;
  for (; j < to; ++j) {
    const double d = c[j] - 2.0 * b[j] + a[j];
    tail += d * d;
  }
  return ((s[0] + s[1]) + (s[2] + s[3])) + tail;
}
#pragma GCC diagnostic pop

// The sums for every m in `ms`, terms(m) = n + 1 - 2m, in one sweep.
std::vector<double> fused_overlapping_sums(const double* theta, std::size_t n,
                                           const std::vector<std::size_t>& ms) {
  std::vector<double> sums(ms.size(), 0.0);
  for (std::size_t j0 = 0; j0 < n; j0 += kFusedBlock) {
    for (std::size_t i = 0; i < ms.size(); ++i) {
      const std::size_t terms = n + 1 - 2 * ms[i];
      if (j0 >= terms) continue;
      sums[i] += overlapping_sum(theta, ms[i], j0, std::min(terms, j0 + kFusedBlock));
    }
  }
  return sums;
}

double non_overlapping_sum(const double* theta, std::size_t m, std::size_t terms) {
  double s = 0.0;
  for (std::size_t k = 0; k < terms; ++k) {
    const std::size_t j = k * m;
    const double d = theta[j + 2 * m] - 2.0 * theta[j + m] + theta[j];
    s += d * d;
  }
  return s;
}

// Modified: S_j = sum_{i=j}^{j+m-1} d_i with d_i the second difference at i; S slides by one
// term in and one out per step (compensated, so the error does not grow with n).
double modified_sum(const double* theta, std::size_t m, std::size_t terms) {
  const auto d = [theta, m](std::size_t i) {
    return theta[i + 2 * m] - 2.0 * theta[i + m] + theta[i];
  };
  double s = 0.0, c = 0.0;
  for (std::size_t i = 0; i < m; ++i) s += d(i);
  double acc = s * s;
  for (std::size_t j = 1; j < terms; ++j) {
    const double y = (d(j + m - 1) - d(j - 1)) - c;
    const double t = s + y;
    c = (t - s) - y;
    s = t;
    acc += s * s;
  }
  return acc;
}

// Lag-1 autocorrelation noise id (SP 1065 §5.6) on values v(k), k < count, differenced up to
// twice. `v` is any accessor, so the averaged rate streams from theta without a copy.
template <class Values>
std::optional<PowerLawNoise> lag1_noise(std::size_t count, Values v) {
  constexpr std::size_t kMinCount = 32;
  if (count < kMinCount) return std::nullopt;
  for (int d = 0;; ++d) {
    const std::size_t len = count - static_cast<std::size_t>(d);
    const auto value = [&](std::size_t k) {
      if (d == 0) return v(k);
      if (d == 1) return v(k + 1) - v(k);
      return v(k + 2) - 2.0 * v(k + 1) + v(k);
    };
    // One pass: sums about the first value (a shift that keeps the cancellation small).
    const double shift = value(0);
    double s = 0.0, ss = 0.0, lag = 0.0, prev = 0.0;
    for (std::size_t k = 0; k < len; ++k) {
      const double cur = value(k) - shift;
      s += cur;
      ss += cur * cur;
      if (k > 0) lag += prev * cur;
      prev = cur;
    }
    // Riley's r1: sum_{k<len-1} (z_k - mean)(z_{k+1} - mean) / sum_k (z_k - mean)^2.
    const double nl = static_cast<double>(len);
    const double mean = s / nl;
    const double first = value(0) - shift, last = prev;
    const double den = ss - nl * mean * mean;
    const double num = lag - mean * (2.0 * s - first - last) + (nl - 1.0) * mean * mean;
    if (!(den > 0.0)) return std::nullopt;
    const double r1 = num / den;
    const double delta = r1 / (1.0 + r1);
    if (delta < 0.25 || d >= 2) {
      const double p = -2.0 * (delta + d);  // frequency data: alpha = p
      const double alpha = std::clamp(std::round(p), -2.0, 2.0);
      return static_cast<PowerLawNoise>(static_cast<int>(alpha));
    }
  }
}

}  // namespace

const char* noise_name(PowerLawNoise noise) noexcept {
  switch (noise) {
    case PowerLawNoise::white_pm:
      return "WPM";
    case PowerLawNoise::flicker_pm:
      return "FPM";
    case PowerLawNoise::white_fm:
      return "WFM";
    case PowerLawNoise::flicker_fm:
      return "FFM";
    case PowerLawNoise::random_walk_fm:
      return "RWFM";
  }
  return "?";
}

std::size_t max_cluster_size(std::size_t n, AllanKind kind) noexcept {
  if (n < 3) return 0;
  switch (kind) {
    case AllanKind::overlapping:
      return (n - 1) / 2;
    case AllanKind::non_overlapping:
      return n / 2;
    case AllanKind::modified:
      return (n + 1) / 3;
  }
  return 0;
}

std::vector<std::size_t> octave_cluster_sizes(std::size_t n) {
  std::vector<std::size_t> m;
  const std::size_t top = max_cluster_size(n, AllanKind::overlapping);
  for (std::size_t k = 1; k <= top; k *= 2) m.push_back(k);
  return m;
}

std::vector<std::size_t> decade_cluster_sizes(std::size_t n) {
  std::vector<std::size_t> m;
  const std::size_t top = max_cluster_size(n, AllanKind::overlapping);
  for (std::size_t decade = 1; decade <= top; decade *= 10) {
    for (const std::size_t f : {1, 2, 4}) {
      if (decade * f <= top) m.push_back(decade * f);
    }
  }
  return m;
}

std::vector<std::size_t> log_cluster_sizes(std::size_t n, std::size_t k) {
  std::vector<std::size_t> m;
  const std::size_t top = max_cluster_size(n, AllanKind::overlapping);
  if (k < 2 || top < 1) return m;
  const double span = std::log(static_cast<double>(top));
  for (std::size_t i = 0; i < k; ++i) {
    const double v = std::exp(span * static_cast<double>(i) / static_cast<double>(k - 1));
    const auto c = std::clamp<std::size_t>(static_cast<std::size_t>(std::llround(v)), 1, top);
    if (m.empty() || c > m.back()) m.push_back(c);
  }
  return m;
}

std::vector<std::size_t> parse_tau_set(std::string_view spec, std::size_t n, double fs_hz,
                                       AllanKind kind) {
  const auto fail = [&](const std::string& why) {
    throw std::invalid_argument("tau set '" + std::string(spec) + "': " + why);
  };
  const std::size_t top = max_cluster_size(n, kind);
  const auto clip = [top](std::vector<std::size_t> v) {
    std::erase_if(v, [top](std::size_t m) { return m > top; });
    return v;
  };
  if (spec == "octave") return clip(octave_cluster_sizes(n));
  if (spec == "decade") return clip(decade_cluster_sizes(n));
  if (spec.starts_with("log:")) {
    const std::string_view k_text = spec.substr(4);
    std::size_t k = 0;
    const auto [p, ec] = std::from_chars(k_text.data(), k_text.data() + k_text.size(), k);
    if (ec != std::errc() || p != k_text.data() + k_text.size() || k < 2)
      fail("log:K needs a whole number K >= 2");
    return clip(log_cluster_sizes(n, k));
  }
  if (!(fs_hz > 0.0)) fail("the sample rate must be positive");
  std::vector<std::size_t> m;
  std::size_t pos = 0;
  while (pos <= spec.size()) {
    const std::size_t comma = std::min(spec.find(',', pos), spec.size());
    std::string item(spec.substr(pos, comma - pos));
    std::erase_if(item, [](char ch) { return ch == ' '; });
    // strtod, not from_chars: GCC 12's from_chars for double is fine, but accepts no leading '+'.
    char* end = nullptr;
    const double tau = std::strtod(item.c_str(), &end);
    if (item.empty() || end != item.c_str() + item.size() || !std::isfinite(tau))
      fail("'" + item + "' is not octave, decade, log:K or a number of seconds");
    const double samples = std::round(tau * fs_hz);
    if (samples < 1.0) fail("tau " + item + " s is shorter than one sample");
    if (samples > static_cast<double>(top)) {
      // Printed as a double: a tau of 1e300 s is more samples than any integer type holds.
      char need[32];
      std::snprintf(need, sizeof need, samples < 1e15 ? "%.0f" : "%.3g", samples);
      fail("tau " + item + " s needs " + need + " samples per cluster; at most " +
           std::to_string(top) + " fit in " + std::to_string(n) + " samples");
    }
    m.push_back(static_cast<std::size_t>(samples));
    pos = comma + 1;
  }
  std::sort(m.begin(), m.end());
  m.erase(std::unique(m.begin(), m.end()), m.end());
  return m;
}

double edf_simple(std::size_t n_phase, std::size_t m_size, PowerLawNoise noise) noexcept {
  const double N = static_cast<double>(n_phase);
  const double m = static_cast<double>(m_size);
  double edf = N - 1.0;
  switch (noise) {
    case PowerLawNoise::white_pm:
      edf = (N + 1.0) * (N - 2.0 * m) / (2.0 * (N - m));
      break;
    case PowerLawNoise::flicker_pm: {
      const double a = std::log((N - 1.0) / (2.0 * m));
      const double b = std::log((2.0 * m + 1.0) * (N - 1.0) / 4.0);
      edf = (a > 0.0 && b > 0.0) ? std::exp(std::sqrt(a * b)) : 1.0;
      break;
    }
    case PowerLawNoise::white_fm:
      edf =
          (3.0 * (N - 1.0) / (2.0 * m) - 2.0 * (N - 2.0) / N) * (4.0 * m * m / (4.0 * m * m + 5.0));
      break;
    case PowerLawNoise::flicker_fm:
      edf = m_size == 1 ? 2.0 * (N - 2.0) * (N - 2.0) / (2.3 * N - 4.9)
                        : 5.0 * N * N / (4.0 * m * (N + 3.0 * m));
      break;
    case PowerLawNoise::random_walk_fm:
      edf = (N - 2.0) / m * ((N - 1.0) * (N - 1.0) - 3.0 * m * (N - 1.0) + 4.0 * m * m) /
            ((N - 3.0) * (N - 3.0));
      break;
  }
  return std::isfinite(edf) ? std::max(edf, 1.0) : 1.0;
}

std::optional<PowerLawNoise> noise_from_lag1_acf(std::span<const double> y) {
  return lag1_noise(y.size(), [y](std::size_t k) { return y[k]; });
}

double chi2_quantile(double p, double dof) {
  if (!(p > 0.0 && p < 1.0) || !(dof > 0.0) || !std::isfinite(dof))
    throw std::invalid_argument("chi2_quantile: need 0 < p < 1 and dof > 0");
  return boost::math::quantile(boost::math::chi_squared_distribution<double>(dof), p);
}

DeviationInterval chi2_interval(double dev, double edf, double confidence) {
  if (!(confidence > 0.0 && confidence < 1.0))
    throw std::invalid_argument("confidence must be in (0, 1)");
  if (!(edf > 0.0)) throw std::invalid_argument("edf must be positive");
  const double lo_q = chi2_quantile(0.5 * (1.0 - confidence), edf);
  const double hi_q = chi2_quantile(0.5 * (1.0 + confidence), edf);
  return {dev * std::sqrt(edf / hi_q), dev * std::sqrt(edf / lo_q)};
}

std::vector<AllanPoint> allan_deviation(std::span<const double> rate, double fs_hz,
                                        std::span<const std::size_t> cluster_sizes,
                                        const AllanOptions& options) {
  if (!(options.confidence > 0.0 && options.confidence < 1.0))
    throw std::invalid_argument("confidence must be in (0, 1)");
  const std::size_t n = rate.size();
  std::vector<AllanPoint> out;
  if (n < 3 || !(fs_hz > 0.0)) return out;
  const double tau0 = 1.0 / fs_hz;
  // The deviations are computed with the mantissa of the sample period (fs = f 2^e, tau0 =
  // (1/f) 2^-e): the power of two cancels between the angles and tau, and an fs near the ends
  // of the double range cannot overflow the angles. Exact, as the rate scaling is.
  int fs_exp = 0;
  const double tau0_m = 1.0 / std::frexp(fs_hz, &fs_exp);
  int shift = 0;
  const Doubles theta = integrate(rate, tau0_m, &shift);
  const std::size_t top = max_cluster_size(n, options.kind);
  std::vector<std::size_t> fused_m;
  if (options.kind == AllanKind::overlapping) {
    for (const std::size_t m : cluster_sizes) {
      if (m >= 1 && m <= top) fused_m.push_back(m);
    }
  }
  const std::vector<double> fused = fused_overlapping_sums(theta.data(), n, fused_m);

  for (const std::size_t m : cluster_sizes) {
    if (m < 1 || m > top) continue;
    AllanPoint p;
    p.m = m;
    p.tau_s = static_cast<double>(m) * tau0;
    double sum = 0.0;
    double norm = 0.0;
    std::size_t n_phase_edf = n + 1, m_edf = m;
    switch (options.kind) {
      case AllanKind::overlapping:
        p.terms = n + 1 - 2 * m;
        sum = fused[static_cast<std::size_t>(std::find(fused_m.begin(), fused_m.end(), m) -
                                             fused_m.begin())];
        norm = 1.0;
        break;
      case AllanKind::non_overlapping:
        p.terms = n / m - 1;
        sum = non_overlapping_sum(theta.data(), m, p.terms);
        norm = 1.0;
        n_phase_edf = n / m + 1;  // the m = 1 estimator of the decimated angle series
        m_edf = 1;
        break;
      case AllanKind::modified:
        p.terms = n + 2 - 3 * m;
        sum = modified_sum(theta.data(), m, p.terms);
        norm = static_cast<double>(m) * static_cast<double>(m);
        break;
    }
    const double tau_m = static_cast<double>(m) * tau0_m;
    const double adev_scaled =
        std::sqrt(sum / (2.0 * norm * tau_m * tau_m * static_cast<double>(p.terms)));
    p.adev = std::ldexp(adev_scaled, -shift);
    if (options.noise) {
      p.noise = *options.noise;
    } else {
      const double scale = 1.0 / tau_m;
      const auto found = lag1_noise(n / m, [&theta, m, scale](std::size_t k) {
        return (theta[(k + 1) * m] - theta[k * m]) * scale;
      });
      if (found) {
        p.noise = *found;
        p.noise_from_acf = true;
      } else {
        // Too few averages to tell the noise: the most conservative (smallest) edf of the five
        // models. A slope rule here would read the scatter of the last points as white noise
        // and give them the edf of white noise, i.e. thousands.
        double smallest = std::numeric_limits<double>::infinity();
        for (const auto cand :
             {PowerLawNoise::white_pm, PowerLawNoise::flicker_pm, PowerLawNoise::white_fm,
              PowerLawNoise::flicker_fm, PowerLawNoise::random_walk_fm}) {
          const double e = edf_simple(n_phase_edf, m_edf, cand);
          if (e < smallest) {
            smallest = e;
            p.noise = cand;
          }
        }
      }
    }
    p.edf = edf_simple(n_phase_edf, m_edf, p.noise);
    const auto ci = chi2_interval(adev_scaled, p.edf, options.confidence);
    p.adev_lo = std::ldexp(ci.lo, -shift);
    p.adev_hi = std::ldexp(ci.hi, -shift);
    if (!std::isfinite(p.tau_s) || !std::isfinite(p.adev_hi)) {
      char what[96];
      std::snprintf(what, sizeof what, "%.6g", static_cast<double>(m) / fs_hz);
      throw std::invalid_argument(
          std::string("the Allan deviation at tau ") + what +
          " s (or its upper confidence bound) is beyond the range of a double (1.8e308): the "
          "samples are too large; rescale them");
    }
    out.push_back(p);
  }
  return out;
}

std::vector<AllanPoint> overlapping_adev(std::span<const double> rate, double fs_hz,
                                         std::span<const std::size_t> cluster_sizes) {
  return allan_deviation(rate, fs_hz, cluster_sizes, {});
}

}  // namespace fogrig::filters::analysis
