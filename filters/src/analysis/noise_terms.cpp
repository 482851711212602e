#include "fogrig/filters/analysis/noise_terms.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

namespace fogrig::filters::analysis {
namespace {

constexpr std::array<int, 5> kPowers = {-2, -1, 0, 1, 2};  // Q, N, B, K, R in AVAR
const double kFlickerFactor = std::sqrt(2.0 * std::numbers::ln2 / std::numbers::pi);  // 0.6643

// Converts coefficients in deg/s units (Q [deg], N [deg/s/sqrt(s)] = [deg/sqrt(s)], B [deg/s],
// K [deg/s/sqrt(s)] = [deg/s^1.5], R [deg/s^2]) into the report units.
struct Converter {
  double to_dps;  // factor from the data's rate unit to deg/s
  [[nodiscard]] double q(double v) const { return v * to_dps * std::numbers::pi / 180.0 * 1e6; }
  [[nodiscard]] double n(double v) const { return v * to_dps * 60.0; }
  [[nodiscard]] double b(double v) const { return v * to_dps * 3600.0; }
  [[nodiscard]] double k(double v) const { return v * to_dps * 216000.0; }
  [[nodiscard]] double r(double v) const { return v * to_dps * 3600.0 * 3600.0; }
};

Converter converter(RateUnit unit) {
  return {unit == RateUnit::deg_per_h ? 1.0 / 3600.0 : 1.0};
}

std::vector<AllanPoint> usable(std::span<const AllanPoint> curve, double min_edf) {
  std::vector<AllanPoint> v;
  for (const auto& p : curve) {
    if (p.adev > 0.0 && p.edf >= min_edf && p.edf > 0.0 && p.tau_s > 0.0) v.push_back(p);
  }
  return v;
}

}  // namespace

const char* to_string(TermStatus s) noexcept {
  switch (s) {
    case TermStatus::identified:
      return "identified";
    case TermStatus::absent:
      return "absent";
    case TermStatus::unsupported:
      return "unsupported";
  }
  return "?";
}

std::optional<TauRange> supported_tau_range(std::span<const AllanPoint> curve) {
  std::optional<TauRange> r;
  for (const auto& p : usable(curve, kSupportMinEdf)) {
    if (!r) r = TauRange{p.tau_s, p.tau_s};
    r->min_s = std::min(r->min_s, p.tau_s);
    r->max_s = std::max(r->max_s, p.tau_s);
  }
  return r;
}

NoiseTerms noise_terms_slope(std::span<const AllanPoint> curve, RateUnit unit) {
  const Converter cv = converter(unit);
  const std::vector<AllanPoint> p = usable(curve, kSlopeMethodMinEdf);
  NoiseTerms out;
  if (p.size() < 3) return out;
  const std::size_t n = p.size();
  // seg[i]: slope between points i and i+1; local slope at a point: the mean of its segments.
  std::vector<double> seg(n - 1);
  for (std::size_t i = 0; i + 1 < n; ++i)
    seg[i] = std::log(p[i + 1].adev / p[i].adev) / std::log(p[i + 1].tau_s / p[i].tau_s);
  const auto local = [&](std::size_t i) {
    if (i == 0) return seg[0];
    if (i + 1 == n) return seg[n - 2];
    return 0.5 * (seg[i - 1] + seg[i]);
  };
  // Points inside a region of slope s: runs of >= min_run consecutive segments within the
  // tolerance. A single segment is not a region: a curve turning from one term to the next
  // passes through every slope in between.
  const auto region = [&](double s, std::size_t min_run) {
    std::vector<bool> in(n, false);
    std::size_t i = 0;
    while (i < n - 1) {
      if (std::abs(seg[i] - s) > kSlopeTolerance) {
        ++i;
        continue;
      }
      std::size_t j = i;
      while (j < n - 1 && std::abs(seg[j] - s) <= kSlopeTolerance) ++j;
      if (j - i >= min_run) {
        for (std::size_t k = i; k <= j; ++k) in[k] = true;
      }
      i = j;
    }
    return in;
  };
  // The line of slope s through the region's point whose local slope is closest to s: the
  // value at tau_ref, and the point it was read from.
  struct Read {
    double value;
    std::size_t point;
  };
  const auto read = [&](double s, double tau_ref) -> std::optional<Read> {
    const auto in = region(s, kSlopeMinRunSegments);
    std::optional<std::size_t> best;
    for (std::size_t i = 0; i < n; ++i) {
      if (in[i] && (!best || std::abs(local(i) - s) < std::abs(local(*best) - s))) best = i;
    }
    if (!best) return std::nullopt;
    return Read{p[*best].adev * std::pow(tau_ref / p[*best].tau_s, s), *best};
  };
  // The term is proportional to the deviation read: its relative error, 1/sqrt(2 edf).
  const auto rel_sigma = [&](std::size_t i) { return 1.0 / std::sqrt(2.0 * p[i].edf); };
  const auto set = [&](std::size_t k, std::optional<double>& v, std::optional<double>& sigma,
                       double value, std::size_t point) {
    v = value;
    sigma = value * rel_sigma(point);
    out.status[k] = TermStatus::identified;
  };
  if (const auto r = read(-1.0, std::sqrt(3.0)))
    set(0, out.q_urad, out.q_urad_sigma, cv.q(r->value), r->point);
  if (const auto r = read(-0.5, 1.0))
    set(1, out.n_deg_rt_h, out.n_deg_rt_h_sigma, cv.n(r->value), r->point);
  if (const auto r = read(0.5, 3.0))
    set(3, out.k_deg_h15, out.k_deg_h15_sigma, cv.k(r->value), r->point);
  if (const auto r = read(1.0, std::sqrt(2.0)))
    set(4, out.r_deg_h2, out.r_deg_h2_sigma, cv.r(r->value), r->point);
  const auto flat = region(0.0, kSlopeMinRunSegmentsFlat);
  std::optional<std::size_t> lowest;
  for (std::size_t i = 0; i < n; ++i) {
    if (flat[i] && (!lowest || p[i].adev < p[*lowest].adev)) lowest = i;
  }
  if (lowest)
    set(2, out.b_deg_h, out.b_deg_h_sigma, cv.b(p[*lowest].adev / kFlickerFactor), *lowest);
  return out;
}

namespace {

struct FitResult {
  Eigen::VectorXd coef;  // the five c_k, zero outside the active set
  Eigen::VectorXd se;    // their standard errors (zero outside the active set)
  bool ok = false;
};

// IRLS + exact NNLS over the terms in `allowed` (bit k = kPowers[k]).
FitResult fit_avar(const Eigen::VectorXd& avar, const Eigen::VectorXd& edf,
                   const Eigen::MatrixXd& basis, unsigned allowed) {
  const Eigen::Index n = avar.size();
  FitResult r{Eigen::VectorXd::Zero(5), Eigen::VectorXd::Zero(5), false};
  // Rows are scaled by 1/sd(AVAR_i); columns by their norms so the basis (which spans many
  // decades in tau^k) stays well conditioned.
  Eigen::VectorXd sd = avar.cwiseProduct((2.0 / edf.array()).sqrt().matrix());
  for (int iter = 0; iter < 8; ++iter) {
    const Eigen::MatrixXd a = sd.cwiseInverse().asDiagonal() * basis;
    const Eigen::VectorXd b = avar.cwiseQuotient(sd);
    const Eigen::VectorXd scale = a.colwise().norm().transpose();
    double best_chi2 = std::numeric_limits<double>::infinity();
    // Exact NNLS for five unknowns: the optimum is the unconstrained optimum on one subset of
    // the coefficients, all positive; try every subset.
    for (unsigned mask = 1; mask < 32; ++mask) {
      if ((mask & ~allowed) != 0) continue;
      std::vector<int> cols;
      for (int k = 0; k < 5; ++k) {
        if ((mask >> k) & 1u) cols.push_back(k);
      }
      if (static_cast<Eigen::Index>(cols.size()) > n) continue;
      Eigen::MatrixXd as(n, static_cast<Eigen::Index>(cols.size()));
      for (std::size_t j = 0; j < cols.size(); ++j)
        as.col(static_cast<Eigen::Index>(j)) = a.col(cols[j]) / scale(cols[j]);
      const Eigen::VectorXd x = as.colPivHouseholderQr().solve(b);
      if (!x.allFinite() || (x.array() <= 0.0).any()) continue;
      const double chi2 = (as * x - b).squaredNorm();
      if (chi2 < best_chi2) {
        best_chi2 = chi2;
        r.coef.setZero();
        r.se.setZero();
        const Eigen::MatrixXd cov = (as.transpose() * as).inverse();
        for (std::size_t j = 0; j < cols.size(); ++j) {
          const auto jj = static_cast<Eigen::Index>(j);
          r.coef(cols[j]) = x(jj) / scale(cols[j]);
          r.se(cols[j]) = std::sqrt(std::max(cov(jj, jj), 0.0)) / scale(cols[j]);
        }
        r.ok = true;
      }
    }
    if (!r.ok) return r;
    const Eigen::VectorXd model = basis * r.coef;
    if ((model.array() <= 0.0).any()) break;
    sd = model.cwiseProduct((2.0 / edf.array()).sqrt().matrix());
  }
  return r;
}

// How fast the correlation between the AVAR estimates of one record at two cluster sizes falls
// with their ratio, per noise type of the points: rho(m1, m2) ~ (m1 / m2)^gamma for m1 < m2.
// Measured by simulation (1500 records of 8192 samples, octave cluster sizes; rho at ratios 2,
// 4, 8): white FM 0.53, 0.19, 0.07 (gamma 1); flicker FM 0.69, 0.30, 0.09 (0.6); random-walk
// FM 0.88, 0.66, 0.46 (0.25); white PM 0.39, 0.49, 0.51 (not decaying: 0.3). Each gamma is
// chosen so that the model's correlations are at least the measured ones at ratio 4 and 8:
// the standard errors err on the large side.
double correlation_decay(PowerLawNoise noise) {
  switch (noise) {
    case PowerLawNoise::white_pm:
    case PowerLawNoise::flicker_pm:
      return 0.3;
    case PowerLawNoise::white_fm:
      return 1.0;
    case PowerLawNoise::flicker_fm:
      return 0.6;
    case PowerLawNoise::random_walk_fm:
      return 0.25;
  }
  return 0.25;
}

// Covariance of the fitted coefficients (the five c_k, zero outside the active set) when the
// curve's points are not independent: every point of an Allan curve is computed from the same
// samples, and neighbouring cluster sizes share most of their information. Treating them as
// independent (the weighted least squares' own covariance) understated the error of N by a
// factor 1.4 on white noise (z-scores of 300 simulated records: standard deviation 1.41).
// The coefficients stay the weighted least squares'; their covariance is the sandwich
// B R B' with B the least-squares operator and R the points' correlations, modelled as
// exp(-|u_i - u_j|) along u = sum of gamma d(ln m) (correlation_decay()): (m1/m2)^gamma for one
// noise type, and positive semi-definite whatever the types.
Eigen::VectorXd sandwich_se(const std::vector<AllanPoint>& p, const Eigen::VectorXd& model,
                            const Eigen::VectorXd& edf, const Eigen::MatrixXd& basis,
                            const Eigen::VectorXd& coef) {
  const Eigen::Index n = model.size();
  Eigen::VectorXd se = Eigen::VectorXd::Zero(5);
  std::vector<Eigen::Index> cols;
  for (Eigen::Index k = 0; k < 5; ++k)
    if (coef(k) > 0.0) cols.push_back(k);
  if (cols.empty()) return se;
  const auto na = static_cast<Eigen::Index>(cols.size());
  Eigen::MatrixXd z(n, na);
  for (Eigen::Index i = 0; i < n; ++i) {
    const double sd = model(i) * std::sqrt(2.0 / edf(i));
    for (Eigen::Index j = 0; j < na; ++j) z(i, j) = basis(i, cols[static_cast<std::size_t>(j)]) / sd;
  }
  const Eigen::VectorXd scale = z.colwise().norm().transpose();
  for (Eigen::Index j = 0; j < na; ++j) z.col(j) /= scale(j);
  std::vector<double> u(static_cast<std::size_t>(n), 0.0);
  for (std::size_t i = 1; i < u.size(); ++i) {
    const double g = 0.5 * (correlation_decay(p[i - 1].noise) + correlation_decay(p[i].noise));
    u[i] = u[i - 1] + g * std::abs(std::log(static_cast<double>(p[i].m) /
                                            static_cast<double>(p[i - 1].m)));
  }
  Eigen::MatrixXd r(n, n);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j)
      r(i, j) = std::exp(-std::abs(u[static_cast<std::size_t>(i)] - u[static_cast<std::size_t>(j)]));
  const Eigen::MatrixXd inv = (z.transpose() * z).inverse();
  const Eigen::MatrixXd b = inv * z.transpose();
  const Eigen::MatrixXd cov = b * r * b.transpose();
  for (Eigen::Index j = 0; j < na; ++j)
    se(cols[static_cast<std::size_t>(j)]) = std::sqrt(std::max(cov(j, j), 0.0)) / scale(j);
  return se;
}

}  // namespace

NoiseTerms noise_terms_fit(std::span<const AllanPoint> curve, RateUnit unit) {
  const Converter cv = converter(unit);
  const std::vector<AllanPoint> p = usable(curve, 0.0);
  NoiseTerms out;
  const std::size_t n = p.size();
  if (n < 2) return out;
  // AVAR is the square of the deviations: deviations beyond 2^200 (or all below 2^-200) are
  // scaled by 2^shift first, exactly, so that the squares and the fit's products neither
  // overflow nor underflow; the terms are scaled back at the end. Shift 0 for any real gyro.
  double largest = 0.0;
  for (const auto& q : p) largest = std::max(largest, q.adev);
  const int shift = (largest > std::ldexp(1.0, 200) || largest < std::ldexp(1.0, -200))
                        ? -std::ilogb(largest)
                        : 0;
  const auto unscaled = [shift](double v) { return std::ldexp(v, -shift); };
  Eigen::VectorXd avar(n), edf(n);
  Eigen::MatrixXd basis(n, 5);
  for (std::size_t i = 0; i < n; ++i) {
    const double a = std::ldexp(p[i].adev, shift);
    avar(i) = a * a;
    // Weights: the point's edf, but at most the number of independent clusters N/m, so that
    // one misidentified noise type (flicker PM's edf grows with N) cannot dominate the fit.
    const double clusters =
        static_cast<double>(p[i].terms + 2 * p[i].m) / static_cast<double>(p[i].m);
    edf(i) = std::min(p[i].edf, std::max(clusters, 1.0));
    for (std::size_t k = 0; k < 5; ++k) basis(i, k) = std::pow(p[i].tau_s, kPowers[k]);
  }
  // Backward elimination: a term fitted at less than kFitMinSignificance standard errors is
  // noise the model soaked up (typically R or K in the last, few-degree-of-freedom points);
  // drop the least significant one and refit.
  unsigned allowed = 31;
  FitResult fit;
  for (;;) {
    fit = fit_avar(avar, edf, basis, allowed);
    if (!fit.ok) return out;
    int worst = -1;
    double worst_t = kFitMinSignificance;
    for (int k = 0; k < 5; ++k) {
      if (fit.coef(k) <= 0.0) continue;
      const double t = fit.se(k) > 0.0 ? fit.coef(k) / fit.se(k) : 1e300;
      if (t < worst_t) {
        worst_t = t;
        worst = k;
      }
    }
    if (worst < 0) break;
    allowed &= ~(1u << static_cast<unsigned>(worst));
    if (allowed == 0) return out;
  }
  const Eigen::VectorXd& coef = fit.coef;
  // A term's region is present where its contribution is the largest: identified when that is
  // at a supported point (the identification rule, kSupportMinEdf), unsupported when only at
  // points the record cannot support.
  std::array<bool, 5> dominates{}, dominates_supported{};
  for (std::size_t i = 0; i < n; ++i) {
    Eigen::Index k = 0;
    basis.row(static_cast<Eigen::Index>(i)).cwiseProduct(coef.transpose()).maxCoeff(&k);
    if (coef(k) > 0.0) {
      dominates[static_cast<std::size_t>(k)] = true;
      if (p[i].edf >= kSupportMinEdf) dominates_supported[static_cast<std::size_t>(k)] = true;
    }
  }
  // The standard errors assume the model and the error bars; where the curve scatters about the
  // model more than its error bars say (chi2/dof > 1: a term the model lacks, or edfs too large),
  // they are scaled up by sqrt(chi2/dof), never down.
  const Eigen::VectorXd model = basis * coef;
  double chi2 = 0.0;
  for (Eigen::Index i = 0; i < avar.size(); ++i) {
    const double sd = model(i) * std::sqrt(2.0 / edf(i));
    if (sd > 0.0) chi2 += std::pow((avar(i) - model(i)) / sd, 2);
  }
  const auto active = static_cast<Eigen::Index>((coef.array() > 0.0).count());
  const Eigen::Index dof = avar.size() - active;
  const double inflate = dof > 0 ? std::sqrt(std::max(1.0, chi2 / static_cast<double>(dof))) : 1.0;
  const Eigen::VectorXd se = sandwich_se(p, model, edf, basis, coef);
  // term = const * sqrt(c_k): sigma_term = term * se(c_k) / (2 c_k).
  const auto set = [&](std::size_t k, std::optional<double>& v, std::optional<double>& sigma,
                       double value) {
    if (dominates_supported[k]) {
      v = value;
      sigma = value * inflate * se(static_cast<Eigen::Index>(k)) /
              (2.0 * coef(static_cast<Eigen::Index>(k)));
      out.status[k] = TermStatus::identified;
    } else if (dominates[k]) {
      out.status[k] = TermStatus::unsupported;
    }
  };
  set(0, out.q_urad, out.q_urad_sigma, cv.q(unscaled(std::sqrt(coef(0) / 3.0))));
  set(1, out.n_deg_rt_h, out.n_deg_rt_h_sigma, cv.n(unscaled(std::sqrt(coef(1)))));
  set(2, out.b_deg_h, out.b_deg_h_sigma, cv.b(unscaled(std::sqrt(coef(2)) / kFlickerFactor)));
  set(3, out.k_deg_h15, out.k_deg_h15_sigma, cv.k(unscaled(std::sqrt(3.0 * coef(3)))));
  set(4, out.r_deg_h2, out.r_deg_h2_sigma, cv.r(unscaled(std::sqrt(2.0 * coef(4)))));
  return out;
}

}  // namespace fogrig::filters::analysis
