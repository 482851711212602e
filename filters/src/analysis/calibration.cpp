#include "fogrig/filters/analysis/calibration.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <set>
#include <stdexcept>

namespace fogrig::filters::analysis {

double earth_rate_along_axis_deg_h(const EarthRateSetup& setup) noexcept {
  const double lat = setup.latitude_deg * std::numbers::pi / 180.0;
  switch (setup.axis) {
    case InputAxis::up:
      return kEarthRateDegH * std::sin(lat);
    case InputAxis::down:
      return -kEarthRateDegH * std::sin(lat);
    case InputAxis::north:
      return kEarthRateDegH * std::cos(lat);
    case InputAxis::south:
      return -kEarthRateDegH * std::cos(lat);
    case InputAxis::east:
    case InputAxis::west:
      return 0.0;
  }
  return 0.0;
}

DwellStatistics dwell_statistics(std::span<const double> t_s, std::span<const double> rate_dps,
                                 std::span<const double> temperature_c, double t_start_s,
                                 double settle_s) {
  if (t_s.size() != rate_dps.size())
    throw std::invalid_argument("dwell_statistics: " + std::to_string(t_s.size()) + " times for " +
                                std::to_string(rate_dps.size()) + " rates");
  if (!temperature_c.empty() && temperature_c.size() != rate_dps.size())
    throw std::invalid_argument("dwell_statistics: " + std::to_string(temperature_c.size()) +
                                " temperatures for " + std::to_string(rate_dps.size()) + " rates");
  DwellStatistics d;
  d.end = rate_dps.size();
  while (d.first < d.end && t_s[d.first] < t_start_s + settle_s) ++d.first;
  double sum = 0.0, t_sum = 0.0;
  std::size_t t_n = 0;
  for (std::size_t k = d.first; k < d.end; ++k) {
    if (!std::isfinite(rate_dps[k])) {
      ++d.non_finite;
      continue;
    }
    sum += rate_dps[k];
    ++d.n;
    if (!temperature_c.empty() && std::isfinite(temperature_c[k])) {
      t_sum += temperature_c[k];
      ++t_n;
    }
  }
  if (d.n < 2) {
    d.rejected = d.end - d.first < 2 ? "fewer than 2 samples after the settle time"
                                     : "fewer than 2 finite samples after the settle time";
    return d;
  }
  d.mean_dps = sum / static_cast<double>(d.n);
  double ss = 0.0;
  for (std::size_t k = d.first; k < d.end; ++k)
    if (std::isfinite(rate_dps[k])) ss += (rate_dps[k] - d.mean_dps) * (rate_dps[k] - d.mean_dps);
  d.sd_dps = std::sqrt(ss / static_cast<double>(d.n - 1));
  d.mean_sigma_dps = d.sd_dps / std::sqrt(static_cast<double>(d.n));
  // Finite rates near the double range overflow the sums: refused by name, never a nan.
  if (!std::isfinite(d.mean_dps) || !std::isfinite(d.sd_dps))
    throw std::invalid_argument("the dwell starting at t = " + std::to_string(t_start_s) +
                                " s: the mean or spread of its rates is beyond the range of a "
                                "double");
  const auto m = static_cast<double>(d.end - d.first);
  d.dwell_s = (t_s[d.end - 1] - t_s[d.first]) * m / (m - 1.0);
  if (t_n > 0) d.temperature_c = t_sum / static_cast<double>(t_n);
  return d;
}

const char* to_string(CalibrationModel m) noexcept {
  switch (m) {
    case CalibrationModel::ieee952_two_slope:
      return "ieee952-two-slope";
    case CalibrationModel::ieee952_two_slope_temperature:
      return "ieee952-two-slope-temperature";
    case CalibrationModel::single_slope:
      return "single-slope";
  }
  return "?";
}

const char* describe(CalibrationModel m) noexcept {
  switch (m) {
    case CalibrationModel::ieee952_two_slope:
      return "IEEE Std 952 rate-test model: output = K+ max(w,0) + K- min(w,0) + B0 (separate "
             "positive and negative scale factors, one bias), least squares over the dwell "
             "means; scale factor (K+ + K-)/2, bias the intercept, nonlinearity its residuals";
    case CalibrationModel::ieee952_two_slope_temperature:
      return "IEEE Std 952 rate-test model with a temperature term: output = K+ max(w,0) + "
             "K- min(w,0) + B0 + Kt (T - T_ref), least squares over the dwell means; scale "
             "factor (K+ + K-)/2, bias the intercept at T_ref, nonlinearity its residuals";
    case CalibrationModel::single_slope:
      return "single straight line: output = K w + B0, least squares over the dwell means "
             "(an asymmetry goes into the intercept and the residuals)";
  }
  return "?";
}

namespace {

struct LeastSquares {
  Eigen::VectorXd beta;
  Eigen::MatrixXd cov;  // residual-variance-scaled (X'X)^-1
  Eigen::MatrixXd xtx_inv;
  Eigen::MatrixXd x;
  Eigen::VectorXd r;
  double s2 = 0.0;
  std::size_t dof = 0;
  // The covariance the dwells' own noise gives (their mean_sigma_dps propagated through the
  // estimator), when every segment has one.
  std::optional<Eigen::MatrixXd> cov_noise;

  // Variance of a' beta: the larger of the residual-scaled and the dwell-noise one. A rate test
  // has few dwells (7 degrees of freedom for the ladder), so the residual variance alone
  // scatters by ~50 % and can state half the noise the dwells certainly carry; the dwell means'
  // standard errors come from thousands of samples. What the model leaves in the residuals
  // (a nonlinearity, a missing term) still widens it through the residual-scaled one.
  [[nodiscard]] double variance(const Eigen::VectorXd& a) const {
    const double res = a.dot(cov * a);
    return cov_noise ? std::max(res, a.dot(*cov_noise * a)) : res;
  }
  [[nodiscard]] double variance(Eigen::Index i) const {
    Eigen::VectorXd a = Eigen::VectorXd::Zero(beta.size());
    a(i) = 1.0;
    return variance(a);
  }
};

// Ordinary least squares; empty when the design is rank deficient or leaves no degree of
// freedom for the residual variance.
std::optional<LeastSquares> least_squares(const Eigen::MatrixXd& x, const Eigen::VectorXd& y,
                                         std::span<const RateSegment> segs) {
  const Eigen::Index k = x.rows(), p = x.cols();
  if (k <= p) return std::nullopt;
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(x);
  if (qr.rank() < p) return std::nullopt;
  LeastSquares ls;
  ls.beta = qr.solve(y);
  ls.r = y - x * ls.beta;
  ls.dof = static_cast<std::size_t>(k - p);
  ls.s2 = ls.r.squaredNorm() / static_cast<double>(ls.dof);
  // Finite rates near the double range (1e154 and up) overflow the sums of squares: refused
  // with a message saying so, never reported as nan.
  if (!ls.beta.allFinite() || !std::isfinite(ls.s2) || !ls.r.allFinite())
    throw std::invalid_argument(
        "calibration: the rates are too large for the least-squares fit (its sums of squares "
        "are beyond the range of a double)");
  ls.xtx_inv = (x.transpose() * x).inverse();
  ls.cov = ls.xtx_inv * ls.s2;
  ls.x = x;
  if (std::all_of(segs.begin(), segs.end(), [](const RateSegment& s) {
        return s.mean_sigma_dps && std::isfinite(*s.mean_sigma_dps);
      })) {
    Eigen::VectorXd v(k);
    for (Eigen::Index i = 0; i < k; ++i) {
      const double se = *segs[static_cast<std::size_t>(i)].mean_sigma_dps;
      v(i) = se * se;
    }
    const Eigen::MatrixXd a = ls.xtx_inv * x.transpose();  // d beta / d y
    ls.cov_noise = a * v.asDiagonal() * a.transpose();
  }
  return ls;
}

// Nonlinearity figures of residuals `r` for scale factor `sf` over full scale `fs`.
void nonlinearity(RateFit& f, std::span<const RateSegment> segs, double fs) {
  const double fs_out = std::abs(f.scale_factor) * fs;
  double max_fs = 0.0, max_in = 0.0, sum_in = 0.0;
  std::size_t n_in = 0;
  for (std::size_t i = 0; i < segs.size(); ++i) {
    const double ri = f.residual_dps[i];
    max_fs = std::max(max_fs, std::abs(ri));
    const double in = std::abs(f.scale_factor * segs[i].commanded_dps);
    if (in > 0.0) {
      max_in = std::max(max_in, std::abs(ri) / in);
      sum_in += (ri / in) * (ri / in);
      ++n_in;
    }
  }
  f.nonlinearity_max_ppm_fs = max_fs / fs_out * 1e6;
  f.nonlinearity_1sigma_ppm_fs = f.residual_sigma_dps / fs_out * 1e6;
  if (n_in > 0) {
    f.nonlinearity_max_ppm_input = max_in * 1e6;
    f.nonlinearity_1sigma_ppm_input = std::sqrt(sum_in / static_cast<double>(n_in)) * 1e6;
  }
}

RateFit rate_fit(const LeastSquares& ls, double sf, double sf_var, double intercept,
                 double intercept_var, double earth_deg_h, std::span<const RateSegment> segs,
                 double fs) {
  RateFit f;
  f.scale_factor = sf;
  f.scale_factor_sigma = std::sqrt(std::max(sf_var, 0.0));
  // intercept = bias + SF * earth (the gyro senses Earth's rate through its scale factor).
  f.bias_deg_h = intercept * 3600.0 - sf * earth_deg_h;
  f.bias_sigma_deg_h = std::sqrt(std::max(intercept_var, 0.0)) * 3600.0;
  f.residual_sigma_dps = std::sqrt(ls.s2);
  f.dof = ls.dof;
  f.residual_dps.assign(ls.r.data(), ls.r.data() + ls.r.size());
  nonlinearity(f, segs, fs);
  return f;
}

}  // namespace

CalibrationResult calibrate(std::span<const RateSegment> segments,
                            const CalibrationOptions& options) {
  const auto k = static_cast<Eigen::Index>(segments.size());
  if (k < 3)
    throw std::invalid_argument("calibration needs at least 3 segments, got " +
                                std::to_string(segments.size()));
  double lo = segments[0].commanded_dps, hi = lo, fs = 0.0;
  std::set<double> distinct;
  std::size_t pos = 0, neg = 0;
  bool all_temperatures = true;
  for (const auto& s : segments) {
    if (!std::isfinite(s.commanded_dps) || !std::isfinite(s.mean_dps))
      throw std::invalid_argument("calibration: a segment has a non-finite rate");
    lo = std::min(lo, s.commanded_dps);
    hi = std::max(hi, s.commanded_dps);
    fs = std::max(fs, std::abs(s.commanded_dps));
    distinct.insert(s.commanded_dps);
    pos += s.commanded_dps > 0.0 ? 1 : 0;
    neg += s.commanded_dps < 0.0 ? 1 : 0;
    all_temperatures = all_temperatures && s.temperature_c && std::isfinite(*s.temperature_c);
  }
  if (!(hi > lo)) throw std::invalid_argument("calibration needs two distinct commanded rates");
  if (options.full_scale_dps > 0.0) fs = options.full_scale_dps;

  CalibrationResult out;
  out.earth_rate_deg_h = options.earth ? earth_rate_along_axis_deg_h(*options.earth) : 0.0;
  out.full_scale_dps = fs;
  Eigen::VectorXd y(k);
  for (Eigen::Index i = 0; i < k; ++i) y(i) = segments[static_cast<std::size_t>(i)].mean_dps;

  // The single straight line (always; the headline only when the two-slope model cannot be
  // fitted).
  {
    Eigen::MatrixXd x(k, 2);
    for (Eigen::Index i = 0; i < k; ++i) {
      x(i, 0) = segments[static_cast<std::size_t>(i)].commanded_dps;
      x(i, 1) = 1.0;
    }
    const auto ls = least_squares(x, y, segments);
    if (!ls) throw std::invalid_argument("calibration: the segments do not determine a line");
    out.single_slope = rate_fit(*ls, ls->beta(0), ls->variance(0), ls->beta(1), ls->variance(1),
                                out.earth_rate_deg_h, segments, fs);
  }

  double t_ref = 0.0;
  if (all_temperatures) {
    double t_lo = *segments[0].temperature_c, t_hi = t_lo;
    for (const auto& s : segments) {
      t_ref += *s.temperature_c;
      t_lo = std::min(t_lo, *s.temperature_c);
      t_hi = std::max(t_hi, *s.temperature_c);
    }
    t_ref /= static_cast<double>(k);
    out.temperature_ref_c = t_ref;
    out.temperature_span_c = t_hi - t_lo;
  }

  // The IEEE 952 model: K+, K-, B0 and, when the dwells' temperatures vary, Kt.
  const auto fit_two_slope = [&](bool with_temperature) {
    Eigen::MatrixXd x(k, with_temperature ? 4 : 3);
    for (Eigen::Index i = 0; i < k; ++i) {
      const auto& s = segments[static_cast<std::size_t>(i)];
      x(i, 0) = std::max(s.commanded_dps, 0.0);
      x(i, 1) = std::min(s.commanded_dps, 0.0);
      x(i, 2) = 1.0;
      if (with_temperature) x(i, 3) = *s.temperature_c - t_ref;
    }
    return least_squares(x, y, segments);
  };
  std::optional<LeastSquares> model;
  if (pos > 0 && neg > 0 && distinct.size() >= 3) model = fit_two_slope(false);
  if (model && all_temperatures && *out.temperature_span_c >= options.min_temperature_span_c) {
    if (const auto mt = fit_two_slope(true)) {
      const double kt = mt->beta(3) * 3600.0;
      const double kt_sigma = std::sqrt(std::max(mt->variance(3), 0.0)) * 3600.0;
      out.temperature_coefficient_deg_h_per_c = kt;
      out.temperature_coefficient_sigma_deg_h_per_c = kt_sigma;
      // Kept when it explains more than the dwells' noise: tested against the standard error
      // the dwells' own noise gives (a nonlinearity in the residuals would otherwise hide a real
      // temperature drift, which the rests alone tell from an asymmetry); the residual-scaled
      // one when a dwell has no standard error.
      const double test_sigma =
          mt->cov_noise ? std::sqrt(std::max((*mt->cov_noise)(3, 3), 0.0)) * 3600.0 : kt_sigma;
      if (std::abs(kt) >= options.temperature_significance * test_sigma) {
        model = mt;
        out.temperature_term_used = true;
      }
    }
  }
  RateFit headline = out.single_slope;
  out.model = CalibrationModel::single_slope;
  if (model) {
    const LeastSquares& m = *model;
    out.model = out.temperature_term_used ? CalibrationModel::ieee952_two_slope_temperature
                                          : CalibrationModel::ieee952_two_slope;
    const double sf = 0.5 * (m.beta(0) + m.beta(1));
    Eigen::VectorXd a_sf = Eigen::VectorXd::Zero(m.beta.size()), a_asym = a_sf;
    a_sf(0) = a_sf(1) = 0.5;
    a_asym(0) = 1.0;
    a_asym(1) = -1.0;
    headline = rate_fit(m, sf, m.variance(a_sf), m.beta(2), m.variance(2), out.earth_rate_deg_h,
                        segments, fs);
    out.scale_factor_positive = m.beta(0);
    out.scale_factor_negative = m.beta(1);
    out.scale_factor_positive_sigma = std::sqrt(std::max(m.variance(0), 0.0));
    out.scale_factor_negative_sigma = std::sqrt(std::max(m.variance(1), 0.0));
    out.asymmetry_ppm = (m.beta(0) - m.beta(1)) / sf * 1e6;
    const double var = m.variance(a_asym);
    out.asymmetry_sigma_ppm = std::sqrt(std::max(var, 0.0)) / std::abs(sf) * 1e6;
  }
  out.scale_factor = headline.scale_factor;
  out.scale_factor_sigma = headline.scale_factor_sigma;
  out.bias_deg_h = headline.bias_deg_h;
  out.bias_sigma_deg_h = headline.bias_sigma_deg_h;
  out.residual_sigma_dps = headline.residual_sigma_dps;
  out.dof = headline.dof;
  out.nonlinearity_max_ppm_fs = headline.nonlinearity_max_ppm_fs;
  out.nonlinearity_1sigma_ppm_fs = headline.nonlinearity_1sigma_ppm_fs;
  out.nonlinearity_max_ppm_input = headline.nonlinearity_max_ppm_input;
  out.nonlinearity_1sigma_ppm_input = headline.nonlinearity_1sigma_ppm_input;
  out.residual_dps = std::move(headline.residual_dps);

  double sum_noise = 0.0;
  bool all_sigma = true;
  for (const auto& s : segments) {
    if (s.mean_sigma_dps) {
      sum_noise += *s.mean_sigma_dps * *s.mean_sigma_dps;
    } else {
      all_sigma = false;
    }
  }
  if (all_sigma)
    out.nonlinearity_noise_ppm_fs = std::sqrt(sum_noise / static_cast<double>(segments.size())) /
                                    (std::abs(out.scale_factor) * fs) * 1e6;
  return out;
}

std::optional<double> bias_stability_deg_h(std::span<const std::span<const double>> stretches,
                                           double fs_hz, double tau_s) {
  const auto w = static_cast<std::size_t>(std::llround(tau_s * fs_hz));
  if (w < 1) return std::nullopt;
  std::vector<double> means;
  for (const auto s : stretches) {
    for (std::size_t a = 0; a + w <= s.size(); a += w) {
      double sum = 0.0;
      for (std::size_t j = a; j < a + w; ++j) sum += s[j];
      means.push_back(sum / static_cast<double>(w));
    }
  }
  if (means.size() < 2) return std::nullopt;
  double mean = 0.0;
  for (const double v : means) mean += v;
  mean /= static_cast<double>(means.size());
  double ss = 0.0;
  for (const double v : means) ss += (v - mean) * (v - mean);
  return std::sqrt(ss / static_cast<double>(means.size() - 1)) * 3600.0;
}

std::optional<Repeatability> repeatability(std::span<const CalibrationResult> runs) {
  if (runs.size() < 2) return std::nullopt;
  Repeatability r;
  r.runs = runs.size();
  for (const auto& c : runs) {
    r.scale_factor_mean += c.scale_factor;
    r.bias_mean_deg_h += c.bias_deg_h;
  }
  const double n = static_cast<double>(runs.size());
  r.scale_factor_mean /= n;
  r.bias_mean_deg_h /= n;
  double sf = 0.0, b = 0.0;
  for (const auto& c : runs) {
    sf += (c.scale_factor - r.scale_factor_mean) * (c.scale_factor - r.scale_factor_mean);
    b += (c.bias_deg_h - r.bias_mean_deg_h) * (c.bias_deg_h - r.bias_mean_deg_h);
  }
  r.scale_factor_sigma_ppm = std::sqrt(sf / (n - 1.0)) / std::abs(r.scale_factor_mean) * 1e6;
  r.bias_sigma_deg_h = std::sqrt(b / (n - 1.0));
  return r;
}

}  // namespace fogrig::filters::analysis
