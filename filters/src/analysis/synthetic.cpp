#include "fogrig/filters/analysis/synthetic.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

namespace fogrig::filters::analysis {
namespace {

struct Markov {
  double tau_s;
  double variance;
};

std::vector<Markov> flicker_bank(const GyroNoiseModel& m) {
  std::vector<Markov> bank;
  if (!(m.b_deg_h > 0.0) || m.flicker_per_decade < 1 || !(m.flicker_tau_min_s > 0.0) ||
      m.flicker_tau_max_s < m.flicker_tau_min_s)
    return bank;
  const double ratio = std::pow(10.0, 1.0 / m.flicker_per_decade);
  const double b_dps = m.b_deg_h / 3600.0;
  const double variance = std::log(ratio) * b_dps * b_dps / std::numbers::pi;
  for (double t = m.flicker_tau_min_s; t <= m.flicker_tau_max_s * (1.0 + 1e-9); t *= ratio)
    bank.push_back({t, variance});
  return bank;
}

// Exact AVAR of a sampled AR(1) sequence with autocovariance v phi^|j|, cluster size m:
// Var(block mean) - Cov(adjacent block means), in closed form with expm1 so that phi -> 1 keeps
// its digits.
double markov_avar(const Markov& p, std::size_t m_size, double tau0) {
  const double m = static_cast<double>(m_size);
  const double x = tau0 / p.tau_s;
  const double phi = std::exp(-x);
  const double q = -std::expm1(-x);                                              // 1 - phi
  const double s1 = (std::expm1(-(m + 1.0) * x) + (m + 1.0) * q) / (q * q) - m;  // sum (m-j) phi^j
  const double one_minus_phim = -std::expm1(-m * x);
  const double cov = phi * one_minus_phim * one_minus_phim / (q * q);
  return p.variance * (m + 2.0 * s1 - cov) / (m * m);
}

}  // namespace

std::vector<double> generate_gyro_noise(const GyroNoiseModel& model, std::size_t n, double fs_hz,
                                        std::uint64_t seed) {
  std::vector<double> out(n, 0.0);
  if (n == 0 || !(fs_hz > 0.0)) return out;
  const double tau0 = 1.0 / fs_hz;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  const double q_deg = model.q_urad * 1e-6 * 180.0 / std::numbers::pi;
  const double white = model.n_deg_rt_h / 60.0 * std::sqrt(fs_hz);
  const double k_step = model.k_deg_h15 / 216000.0 * std::sqrt(tau0);
  const double ramp = model.r_deg_h2 / (3600.0 * 3600.0);
  const auto bank = flicker_bank(model);
  std::vector<double> state(bank.size()), phi(bank.size()), drive(bank.size());
  for (std::size_t i = 0; i < bank.size(); ++i) {
    phi[i] = std::exp(-tau0 / bank[i].tau_s);
    drive[i] = std::sqrt(bank[i].variance * -std::expm1(-2.0 * tau0 / bank[i].tau_s));
    state[i] = std::sqrt(bank[i].variance) * g(rng);  // stationary start
  }
  double angle_prev = q_deg > 0.0 ? q_deg * g(rng) : 0.0;
  double walk = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    double v = 0.0;
    if (white > 0.0) v += white * g(rng);
    if (q_deg > 0.0) {
      const double a = q_deg * g(rng);
      v += (a - angle_prev) / tau0;
      angle_prev = a;
    }
    for (std::size_t i = 0; i < bank.size(); ++i) {
      v += state[i];
      state[i] = phi[i] * state[i] + drive[i] * g(rng);
    }
    if (k_step > 0.0) {
      v += walk;
      walk += k_step * g(rng);
    }
    v += ramp * static_cast<double>(k) * tau0;
    out[k] = v;
  }
  return out;
}

double gyro_noise_avar(const GyroNoiseModel& model, std::size_t m_size, double fs_hz) {
  const double tau0 = 1.0 / fs_hz;
  const double m = static_cast<double>(m_size);
  const double tau = m * tau0;
  const double q_deg = model.q_urad * 1e-6 * 180.0 / std::numbers::pi;
  const double n_dps = model.n_deg_rt_h / 60.0;
  const double k_dps = model.k_deg_h15 / 216000.0;
  const double r_dps = model.r_deg_h2 / (3600.0 * 3600.0);
  double avar = 3.0 * q_deg * q_deg / (tau * tau) + n_dps * n_dps / tau +
                k_dps * k_dps * tau0 * (2.0 * m * m + 1.0) / (6.0 * m) +
                r_dps * r_dps * tau * tau / 2.0;
  for (const auto& p : flicker_bank(model)) avar += markov_avar(p, m_size, tau0);
  return avar;
}

RateProfile ramped_profile(std::span<const ProfileStep> steps, double fs_hz, double accel_dps2) {
  RateProfile p;
  p.fs_hz = fs_hz;
  if (!(fs_hz > 0.0) || !(accel_dps2 > 0.0)) return p;
  const double dv = accel_dps2 / fs_hz;
  double rate = steps.empty() ? 0.0 : steps.front().rate_dps;  // the table starts at speed
  for (const auto& s : steps) {
    p.onsets.push_back(p.truth_dps.size());
    const auto count = static_cast<std::size_t>(std::llround(s.duration_s * fs_hz));
    for (std::size_t k = 0; k < count; ++k) {
      // Sample k holds the rate reached at the end of that sample period.
      if (rate < s.rate_dps) rate = std::min(s.rate_dps, rate + dv);
      if (rate > s.rate_dps) rate = std::max(s.rate_dps, rate - dv);
      p.truth_dps.push_back(rate);
      p.commanded_dps.push_back(s.rate_dps);
    }
  }
  return p;
}

std::vector<ProfileStep> paper_table2_steps(double segment_s, double first_segment_s) {
  const double rates[] = {50, 20, 10, 8, 6, 4, 2, 0, 0, -2, -4, -6, -8, -10, -20, -50};
  std::vector<ProfileStep> v;
  for (const double r : rates) v.push_back({r, v.empty() ? first_segment_s : segment_s});
  return v;
}

std::vector<ProfileStep> paper_table3_steps(double segment_s, double first_segment_s) {
  const double mags[] = {2, 4, 6, 8, 10, 20, 50, 80, 100, 150, 180, 200};
  std::vector<ProfileStep> v{{0.0, first_segment_s}};
  for (const double a : mags) {
    v.push_back({-a, segment_s});
    v.push_back({a, segment_s});
  }
  v.push_back({0.0, segment_s});
  return v;
}

std::vector<double> paper_measurement(std::span<const double> truth_dps, double fs_hz,
                                      const PaperNoise& noise, std::uint64_t seed) {
  std::vector<double> out(truth_dps.begin(), truth_dps.end());
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  const double tau0 = 1.0 / fs_hz;
  const double phi = noise.drift_tau_s > 0.0 ? std::exp(-tau0 / noise.drift_tau_s) : 0.0;
  const double drive = noise.drift_sigma_dps * std::sqrt(1.0 - phi * phi);
  double drift = noise.drift_sigma_dps * g(rng);
  for (double& v : out) {
    v += noise.white_sigma_dps * g(rng) + drift;
    drift = phi * drift + drive * g(rng);
  }
  return out;
}

std::vector<CommandHint> profile_hints(const RateProfile& profile, double accel_dps2,
                                       double timing_error_s, std::uint64_t seed) {
  std::vector<CommandHint> hints;
  // A stream of its own: the same seed's noise (paper_measurement) starts with the plain seed.
  std::mt19937_64 rng(seed ^ 0x9e3779b97f4a7c15ULL);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double e_samples = std::max(0.0, timing_error_s) * profile.fs_hz;
  for (std::size_t k = 1; k < profile.onsets.size(); ++k) {
    const std::size_t at = profile.onsets[k];
    if (at == 0 || at >= profile.commanded_dps.size()) continue;
    const double dw = profile.commanded_dps[at] - profile.commanded_dps[at - 1];
    const double err = e_samples * u(rng);  // drawn for every onset: a row's error is fixed
    if (dw == 0.0) continue;
    CommandHint h;
    h.sample = static_cast<double>(at) - 1.0 + err;
    h.delta_dps = dw;
    h.accel_dps2 = accel_dps2;
    hints.push_back(h);
  }
  return hints;
}

}  // namespace fogrig::filters::analysis
