// AR(2) fitting (docs/algorithms.md §1.2-1.3): exact Yule-Walker algebra on a hand-checked series,
// the -2/3, -1/3 sanity value of the dynamic model (§11.4 item 1) and the companion-form Phi.
#include "fogrig/filters/ar_model.hpp"

#include <gtest/gtest.h>

#include <Eigen/LU>

#include <random>
#include <vector>

namespace fl = fogrig::filters;

TEST(ArFit, YuleWalkerSolvesTheBiasedAutocovarianceSystem) {
  // y = 1, -1, 2, 0: r0 = 6/4, r1 = (-1 - 2 + 0)/4 = -3/4, r2 = (2 + 0)/4 = 1/2.
  const std::vector<double> y{1, -1, 2, 0};
  double a1 = 0, a2 = 0;
  fl::fit_ar2(y, fl::ArMethod::yule_walker, a1, a2);
  const double r0 = 1.5, r1 = -0.75, r2 = 0.5;
  EXPECT_NEAR(a1, r1 * (r0 - r2) / (r0 * r0 - r1 * r1), 1e-15);
  EXPECT_NEAR(a2, (r0 * r2 - r1 * r1) / (r0 * r0 - r1 * r1), 1e-15);
}

TEST(ArFit, LeastSquaresRecoversAnExactAr2Recursion) {
  // No noise: y_t = 0.5 y_{t-1} - 0.3 y_{t-2} exactly, so the regression is exact.
  std::vector<double> y{1.0, 0.2};
  for (int t = 2; t < 50; ++t) y.push_back(0.5 * y[t - 1] - 0.3 * y[t - 2]);
  double a1 = 0, a2 = 0;
  fl::fit_ar2(y, fl::ArMethod::least_squares, a1, a2);
  EXPECT_NEAR(a1, 0.5, 1e-9);
  EXPECT_NEAR(a2, -0.3, 1e-9);
}

TEST(ArFit, DegenerateInputGivesZeroCoefficients) {
  double a1 = 1, a2 = 1;
  fl::fit_ar2(std::vector<double>{1.0, 2.0}, fl::ArMethod::yule_walker, a1, a2);
  EXPECT_EQ(a1, 0.0);
  EXPECT_EQ(a2, 0.0);
  const auto m = fl::fit_static(std::vector<double>(100, 3.0), fl::ArMethod::yule_walker);
  EXPECT_EQ(m.a1, 0.0);
  EXPECT_EQ(m.a2, 0.0);
  EXPECT_DOUBLE_EQ(m.mean_dps, 3.0);
}

// §11.4 item 1: a constant rate plus white noise has differences with lag-1 correlation -1/2, for
// which Yule-Walker gives (-2/3, -1/3); ±0.05 fails for about 0.1 % of seeds (§1.2).
TEST(ArFit, DifferencesOfConstantRatePlusWhiteNoiseGiveMinusTwoThirdsMinusOneThird) {
  for (std::uint64_t seed : {1u, 2u, 3u, 4u, 5u}) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n(0.0, 0.038);
    std::vector<double> z(6001);
    for (auto& v : z) v = 50.0 + n(rng);
    const auto m = fl::fit_dynamic(z, fl::ArMethod::yule_walker);
    EXPECT_EQ(m.fit_values, 6000u);
    EXPECT_NEAR(m.a1, -2.0 / 3.0, 0.05) << "seed " << seed;
    EXPECT_NEAR(m.a2, -1.0 / 3.0, 0.05) << "seed " << seed;
    const auto ls = fl::fit_dynamic(z, fl::ArMethod::least_squares);
    EXPECT_NEAR(ls.a1, -2.0 / 3.0, 0.05);
    EXPECT_NEAR(ls.a2, -1.0 / 3.0, 0.05);
  }
}

TEST(ArFit, WhiteStaticNoiseGivesNearZeroCoefficientsAndItsMean) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n(0.0, 0.3);
  std::vector<double> z(6000);
  for (auto& v : z) v = 0.01 + n(rng);
  const auto m = fl::fit_static(z, fl::ArMethod::yule_walker);
  // sd of a white-noise autocorrelation estimate is 1/sqrt(n) = 0.013.
  EXPECT_NEAR(m.a1, 0.0, 0.05);
  EXPECT_NEAR(m.a2, 0.0, 0.05);
  EXPECT_NEAR(m.mean_dps, 0.01, 4 * 0.3 / std::sqrt(6000.0));
}

TEST(ArFit, NonFiniteSamplesAreSkipped) {
  std::vector<double> z{1, 2, std::numeric_limits<double>::quiet_NaN(), 4, 5};
  EXPECT_EQ(fl::fit_static(z, fl::ArMethod::yule_walker).fit_values, 4u);
  EXPECT_EQ(fl::fit_dynamic(z, fl::ArMethod::yule_walker).fit_values, 2u);  // 2-1 and 5-4
}

TEST(ArModel, CompanionFormsHaveTheDerivedPoles) {
  fl::Ar2Model m;
  m.a1 = -2.0 / 3.0;
  m.a2 = -1.0 / 3.0;
  const Eigen::Matrix3d phi = fl::dynamic_transition(m);
  // First row [1/3, 1/3, 1/3]: the predictor is a 3-tap moving average (§1.2).
  EXPECT_NEAR(phi(0, 0), 1.0 / 3.0, 1e-15);
  EXPECT_NEAR(phi(0, 1), 1.0 / 3.0, 1e-15);
  EXPECT_NEAR(phi(0, 2), 1.0 / 3.0, 1e-15);
  // det(lambda I - Phi) = (lambda - 1)(lambda^2 - a1 lambda - a2): Phi has the unit root.
  EXPECT_NEAR((Eigen::Matrix3d::Identity() - phi).determinant(), 0.0, 1e-15);
  const Eigen::Matrix2d s = fl::static_transition(m);
  EXPECT_EQ(s(0, 0), m.a1);
  EXPECT_EQ(s(0, 1), m.a2);
  EXPECT_EQ(s(1, 0), 1.0);
  EXPECT_EQ(s(1, 1), 0.0);
}
