// CKF against an independent computation: the steady-state gain of the discrete Riccati equation
// for the model, solved here in long double with the textbook (non-Joseph) recursion and plain
// arrays, compared with the library's impulse response and with its output on data.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>
#include <vector>

#include "fogrig/filters/registry.hpp"

namespace fl = fogrig::filters;

namespace {

using M3 = std::array<std::array<long double, 3>, 3>;

// Companion Phi of ARIMA(2,1,0) (docs/algorithms.md §1.2), written out independently.
M3 phi_of(long double a1, long double a2) {
  return {{{1 + a1, a2 - a1, -a2}, {1, 0, 0}, {0, 1, 0}}};
}

M3 mul(const M3& a, const M3& b) {
  M3 c{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) c[i][j] += a[i][k] * b[k][j];
  return c;
}

M3 transpose(const M3& a) {
  M3 t{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) t[i][j] = a[j][i];
  return t;
}

// Steady-state gain of P = Phi (P - P H^T H P / (H P H^T + R)) Phi^T + Gamma Q Gamma^T, iterated
// to convergence from P = I.
std::array<long double, 3> dare_gain(long double a1, long double a2, long double q, long double r) {
  const M3 phi = phi_of(a1, a2), phit = transpose(phi);
  M3 p{};
  for (int i = 0; i < 3; ++i) p[i][i] = 1;
  for (int it = 0; it < 200000; ++it) {
    const long double s = p[0][0] + r;
    M3 f{};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) f[i][j] = p[i][j] - p[i][0] * p[0][j] / s;
    M3 n = mul(mul(phi, f), phit);
    n[0][0] += q;
    long double diff = 0;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) diff = std::max(diff, std::fabs(n[i][j] - p[i][j]));
    p = n;
    if (diff < 1e-18L) break;
  }
  const long double s = p[0][0] + r;
  return {p[0][0] / s, p[1][0] / s, p[2][0] / s};
}

}  // namespace

// Impulse response of the converged CKF: x = K at the impulse, then ((I - K H) Phi)^j K.
TEST(Ckf, SteadyStateImpulseResponseMatchesTheRiccatiGain) {
  const double a1 = -0.62, a2 = -0.29;
  const auto k = dare_gain(a1, a2, 1e-4L, 1e-2L);
  fl::FilterParams p;
  p.ar_a1 = a1;
  p.ar_a2 = a2;
  auto f = fl::make_filter("ckf", p);
  std::vector<double> z(20000, 0.0);
  z.push_back(1.0);
  z.resize(z.size() + 200, 0.0);
  const auto out = f->run(z, fl::Seconds(0.01));
  const std::size_t k0 = 20000;
  EXPECT_EQ(out[k0 - 1].value_dps, 0.0);
  // Propagate the reference response.
  const M3 phi = phi_of(a1, a2);
  std::array<long double, 3> x{k[0], k[1], k[2]};
  for (std::size_t j = 0; j < 200; ++j) {
    EXPECT_NEAR(out[k0 + j].value_dps, static_cast<double>(x[0]), 1e-12 + 1e-9 * std::fabs(x[0]))
        << "j=" << j;
    std::array<long double, 3> xp{};
    for (int i = 0; i < 3; ++i)
      for (int c = 0; c < 3; ++c) xp[i] += phi[i][c] * x[c];
    const long double v = -xp[0];
    for (int i = 0; i < 3; ++i) x[i] = xp[i] + k[i] * v;
  }
  // A gain of this size is what sets the CKF's ~1 s convergence (§11.4 item 4).
  EXPECT_GT(k[0], 0.05L);
  EXPECT_LT(k[0], 0.2L);
}

// Static model with a1 = a2 = 0: the first state is white, P_{k,k-1}(0,0) = Q exactly, so the
// steady gain is Q / (Q + R) (docs/algorithms.md §1.1: ~0.0099).
TEST(Ckf, StaticWhiteModelGainIsQOverQPlusR) {
  fl::FilterParams p;
  p.model = fl::ModelKind::static_ar2;
  p.ar_a1 = 0.0;
  p.ar_a2 = 0.0;
  auto f = fl::make_filter("ckf", p);
  std::vector<double> z(100, 0.0);
  z.push_back(1.0);
  const auto out = f->run(z, fl::Seconds(0.01));
  EXPECT_NEAR(out.back().value_dps, 1e-4 / (1e-4 + 1e-2), 1e-15);
}

// End to end with the model the filter fits itself: after its transient, the CKF's output equals
// a steady-state filter built in the test from the fitted coefficients and the Riccati gain.
TEST(Ckf, OutputOnDataMatchesTheSteadyStateFilterOfTheFittedModel) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> n(0.0, 0.038);
  std::vector<double> z(12000);
  for (std::size_t i = 0; i < z.size(); ++i) z[i] = (i < 8000 ? 30.0 : 35.0) + n(rng);
  fl::FilterParams p;
  auto f = fl::make_filter("ckf", p);
  const auto out = f->run(z, fl::Seconds(0.01));
  ASSERT_TRUE(f->model().has_value());
  const auto m = *f->model();
  EXPECT_EQ(m.fit_values, 6000u);
  const auto k = dare_gain(m.a1, m.a2, 1e-4L, 1e-2L);
  const M3 phi = phi_of(m.a1, m.a2);
  std::array<long double, 3> x{0, 0, 0};
  double max_diff_late = 0.0;
  for (std::size_t t = 0; t < z.size(); ++t) {
    std::array<long double, 3> xp{};
    for (int i = 0; i < 3; ++i)
      for (int c = 0; c < 3; ++c) xp[i] += phi[i][c] * x[c];
    const long double v = z[t] - xp[0];
    for (int i = 0; i < 3; ++i) x[i] = xp[i] + k[i] * v;
    if (t >= 3000)
      max_diff_late = std::max(max_diff_late, std::fabs(out[t].value_dps - double(x[0])));
  }
  EXPECT_LT(max_diff_late, 1e-9);
}
