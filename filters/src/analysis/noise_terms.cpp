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
  // The line of slope s through the region's point whose local slope is closest to s.
  const auto read = [&](double s, double tau_ref) -> std::optional<double> {
    const auto in = region(s, kSlopeMinRunSegments);
    std::optional<std::size_t> best;
    for (std::size_t i = 0; i < n; ++i) {
      if (in[i] && (!best || std::abs(local(i) - s) < std::abs(local(*best) - s))) best = i;
    }
    if (!best) return std::nullopt;
    return p[*best].adev * std::pow(tau_ref / p[*best].tau_s, s);
  };
  if (const auto v = read(-1.0, std::sqrt(3.0))) out.q_urad = cv.q(*v);
  if (const auto v = read(-0.5, 1.0)) out.n_deg_rt_h = cv.n(*v);
  if (const auto v = read(0.5, 3.0)) out.k_deg_h15 = cv.k(*v);
  if (const auto v = read(1.0, std::sqrt(2.0))) out.r_deg_h2 = cv.r(*v);
  const auto flat = region(0.0, kSlopeMinRunSegmentsFlat);
  std::optional<double> lowest;
  for (std::size_t i = 0; i < n; ++i) {
    if (flat[i] && (!lowest || p[i].adev < *lowest)) lowest = p[i].adev;
  }
  if (lowest) out.b_deg_h = cv.b(*lowest / kFlickerFactor);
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
  // A term's region is present where its contribution is the largest.
  std::array<bool, 5> dominates{};
  for (std::size_t i = 0; i < n; ++i) {
    Eigen::Index k = 0;
    basis.row(static_cast<Eigen::Index>(i)).cwiseProduct(coef.transpose()).maxCoeff(&k);
    if (coef(k) > 0.0) dominates[static_cast<std::size_t>(k)] = true;
  }
  if (dominates[0]) out.q_urad = cv.q(unscaled(std::sqrt(coef(0) / 3.0)));
  if (dominates[1]) out.n_deg_rt_h = cv.n(unscaled(std::sqrt(coef(1))));
  if (dominates[2]) out.b_deg_h = cv.b(unscaled(std::sqrt(coef(2)) / kFlickerFactor));
  if (dominates[3]) out.k_deg_h15 = cv.k(unscaled(std::sqrt(3.0 * coef(3))));
  if (dominates[4]) out.r_deg_h2 = cv.r(unscaled(std::sqrt(2.0 * coef(4))));
  return out;
}

}  // namespace fogrig::filters::analysis
