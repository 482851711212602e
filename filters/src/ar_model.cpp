#include "fogrig/filters/ar_model.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

namespace fogrig::filters {

void fit_ar2(std::span<const double> y, ArMethod method, double& a1, double& a2) {
  a1 = 0.0;
  a2 = 0.0;
  const std::size_t n = y.size();
  if (n < 3) return;
  if (method == ArMethod::yule_walker) {
    double r0 = 0.0, r1 = 0.0, r2 = 0.0;
    for (std::size_t t = 0; t < n; ++t) r0 += y[t] * y[t];
    for (std::size_t t = 0; t + 1 < n; ++t) r1 += y[t] * y[t + 1];
    for (std::size_t t = 0; t + 2 < n; ++t) r2 += y[t] * y[t + 2];
    const double inv_n = 1.0 / static_cast<double>(n);
    r0 *= inv_n;
    r1 *= inv_n;
    r2 *= inv_n;
    const double det = r0 * r0 - r1 * r1;
    if (!(r0 > 0.0) || !(det > 0.0)) return;
    a1 = r1 * (r0 - r2) / det;
    a2 = (r0 * r2 - r1 * r1) / det;
    return;
  }
  // Least squares: normal equations of y_t = a1 y_{t-1} + a2 y_{t-2}, t = 3..n.
  double s11 = 0.0, s12 = 0.0, s22 = 0.0, b1 = 0.0, b2 = 0.0;
  for (std::size_t t = 2; t < n; ++t) {
    const double u1 = y[t - 1], u2 = y[t - 2];
    s11 += u1 * u1;
    s12 += u1 * u2;
    s22 += u2 * u2;
    b1 += u1 * y[t];
    b2 += u2 * y[t];
  }
  const double det = s11 * s22 - s12 * s12;
  if (!(det > 1e-300) || !std::isfinite(det)) return;
  a1 = (b1 * s22 - b2 * s12) / det;
  a2 = (s11 * b2 - s12 * b1) / det;
}

namespace {

Ar2Model fit_centred(std::vector<double> v, ArMethod method) {
  Ar2Model m;
  m.method = method;
  m.fit_values = v.size();
  if (v.empty()) return m;
  double sum = 0.0;
  for (double x : v) sum += x;
  m.mean_dps = sum / static_cast<double>(v.size());
  for (double& x : v) x -= m.mean_dps;
  fit_ar2(v, method, m.a1, m.a2);
  return m;
}

}  // namespace

Ar2Model fit_static(std::span<const double> z_dps, ArMethod method) {
  std::vector<double> v;
  v.reserve(z_dps.size());
  for (double z : z_dps)
    if (std::isfinite(z)) v.push_back(z);
  return fit_centred(std::move(v), method);
}

Ar2Model fit_dynamic(std::span<const double> z_dps, ArMethod method) {
  std::vector<double> d;
  d.reserve(z_dps.size());
  for (std::size_t k = 1; k < z_dps.size(); ++k)
    if (std::isfinite(z_dps[k]) && std::isfinite(z_dps[k - 1]))
      d.push_back(z_dps[k] - z_dps[k - 1]);
  return fit_centred(std::move(d), method);
}

double difference_variance(std::span<const double> z_dps) {
  double sum = 0.0, sum2 = 0.0;
  std::size_t n = 0;
  // Two passes would need the differences stored; the shifted sums are exact enough here
  // (differences of a constant-rate record are centred near 0).
  for (std::size_t k = 1; k < z_dps.size(); ++k)
    if (std::isfinite(z_dps[k]) && std::isfinite(z_dps[k - 1])) {
      const double d = z_dps[k] - z_dps[k - 1];
      sum += d;
      sum2 += d * d;
      ++n;
    }
  if (n < 2) return 0.0;
  const double mean = sum / static_cast<double>(n);
  return std::max(0.0, sum2 / static_cast<double>(n) - mean * mean);
}

Eigen::Matrix2d static_transition(const Ar2Model& m) {
  Eigen::Matrix2d phi;
  phi << m.a1, m.a2, 1.0, 0.0;
  return phi;
}

Eigen::Matrix3d dynamic_transition(const Ar2Model& m) {
  Eigen::Matrix3d phi;
  phi << 1.0 + m.a1, m.a2 - m.a1, -m.a2, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0;
  return phi;
}

}  // namespace fogrig::filters
