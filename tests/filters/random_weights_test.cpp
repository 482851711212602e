// Dirichlet(1..1) weights (docs/algorithms.md §4). The inverse-CDF stream is recomputed here from
// its definition (mt19937_64, 53 high bits, -log1p(-U)), so a change of generator or transform
// fails; the ziggurat sampler is checked against the exponential distribution itself.
#include "fogrig/filters/random_weights.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace fl = fogrig::filters;

TEST(DirichletWeights, InverseCdfMatchesTheSpecifiedConstructionBitForBit) {
  fl::DirichletWeights w(12345, false, fl::WeightSampler::inverse_cdf);
  std::mt19937_64 ref(12345);
  std::vector<double> v(25);
  for (int draw = 0; draw < 10; ++draw) {
    w.draw(v);
    std::vector<double> e(25);
    double sum = 0.0;
    for (auto& x : e) {
      const double u = static_cast<double>(ref() >> 11) / 9007199254740992.0;  // 2^53
      x = -std::log1p(-u);
      sum += x;
    }
    for (std::size_t i = 0; i < 25; ++i) ASSERT_EQ(v[i], e[i] / sum) << draw << "," << i;
  }
}

TEST(DirichletWeights, SameSeedSameStreamAndResetRestarts) {
  fl::DirichletWeights a(7), b(7), c(8);
  std::vector<double> va(5), vb(5), vc(5), first(5);
  a.draw(first);
  b.draw(vb);
  c.draw(vc);
  EXPECT_EQ(first, vb);
  EXPECT_NE(first, vc);
  a.reset();
  a.draw(va);
  EXPECT_EQ(va, first);
}

class DirichletSamplers : public ::testing::TestWithParam<fl::WeightSampler> {};
INSTANTIATE_TEST_SUITE_P(BothSamplers, DirichletSamplers,
                         ::testing::Values(fl::WeightSampler::ziggurat, fl::WeightSampler::inverse_cdf));

TEST_P(DirichletSamplers, MomentsOfTheSimplex) {
  // E v_i = 1/n, Var v_i = (n-1)/(n^2 (n+1)); sum = 1; v >= 0.
  const std::size_t n = 25, draws = 20000;
  fl::DirichletWeights w(1, false, GetParam());
  std::vector<double> v(n);
  double m = 0.0, m2 = 0.0;
  for (std::size_t d = 0; d < draws; ++d) {
    w.draw(v);
    double s = 0.0;
    for (double x : v) {
      ASSERT_GE(x, 0.0);
      s += x;
    }
    ASSERT_NEAR(s, 1.0, 1e-14);
    m += v[3];
    m2 += v[3] * v[3];
  }
  m /= draws;
  const double var = m2 / draws - m * m;
  const double var_expected = (n - 1.0) / (n * n * (n + 1.0));
  EXPECT_NEAR(m, 1.0 / n, 4 * std::sqrt(var_expected / draws));
  EXPECT_NEAR(var / var_expected, 1.0, 0.05);
}

TEST(DirichletWeights, DeterministicOptionGivesEqualWeights) {
  fl::DirichletWeights w(99, true);
  std::vector<double> v(4);
  w.draw(v);
  for (double x : v) EXPECT_EQ(x, 0.25);
}

namespace {
// Regularised upper tail of the Kolmogorov distribution, Q_KS(lambda) = 2 sum (-1)^(k-1) e^(-2k^2 l^2).
double kolmogorov_p(double lambda) {
  double p = 0.0;
  for (int k = 1; k < 100; ++k) p += (k % 2 ? 2.0 : -2.0) * std::exp(-2.0 * k * k * lambda * lambda);
  return std::min(1.0, std::max(0.0, p));
}
}  // namespace

TEST_P(DirichletSamplers, ExponentialVariatesFollowExp1) {
  // Kolmogorov-Smirnov against F(x) = 1 - e^-x on 200 000 variates, plus the first moments and
  // the far tail (the ziggurat's rarely taken tail and wedge paths must be right too).
  fl::DirichletWeights w(2024, false, GetParam());
  const std::size_t n = 200000;
  std::vector<double> x(n);
  double m1 = 0.0, m2 = 0.0;
  std::size_t beyond_8 = 0;
  for (auto& v : x) {
    v = w.next_exponential();
    ASSERT_GE(v, 0.0);
    m1 += v;
    m2 += v * v;
    beyond_8 += v > 8.0;
  }
  m1 /= n;
  m2 /= n;
  EXPECT_NEAR(m1, 1.0, 5 * std::sqrt(1.0 / n));           // Var X = 1
  EXPECT_NEAR(m2, 2.0, 5 * std::sqrt(20.0 / n));          // E X^2 = 2, Var X^2 = 20
  // P(X > 8) = e^-8 = 3.35e-4: about 67 of 200 000 (tail beyond the ziggurat's r = 7.697).
  EXPECT_NEAR(static_cast<double>(beyond_8), n * std::exp(-8.0), 5 * std::sqrt(n * std::exp(-8.0)));
  std::sort(x.begin(), x.end());
  double d = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double f = 1.0 - std::exp(-x[i]);
    d = std::max({d, f - static_cast<double>(i) / n, static_cast<double>(i + 1) / n - f});
  }
  const double lambda = (std::sqrt(static_cast<double>(n)) + 0.12 + 0.11 / std::sqrt(static_cast<double>(n))) * d;
  EXPECT_GT(kolmogorov_p(lambda), 1e-3) << "KS D = " << d;
}

TEST(DirichletWeights, ZigguratStreamIsReproducibleAndDiffersFromInverseCdf) {
  fl::DirichletWeights a(5), b(5), c(5, false, fl::WeightSampler::inverse_cdf);
  std::vector<double> va(25), vb(25), vc(25);
  a.draw(va);
  b.draw(vb);
  c.draw(vc);
  EXPECT_EQ(va, vb);
  EXPECT_NE(va, vc);
}
