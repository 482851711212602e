// IEEE Std 952 noise terms recovered from synthetic gyro signals whose terms are known
// (generate_gyro_noise(); what each generated term truly is, is in synthetic.hpp and checked
// here against its exact Allan variance).
#include "fogrig/filters/analysis/noise_terms.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "fogrig/filters/analysis/allan.hpp"
#include "fogrig/filters/analysis/synthetic.hpp"

namespace an = fogrig::filters::analysis;

namespace {

// N, B and K with their regions well apart at 10 Hz: white rate noise dominates below
// tau ~ 2 s, the flicker floor from there to ~500 s, rate random walk beyond. 4.2e6 samples
// (4.9 days): the rate random walk is seen over about one decade with 30-250 edf per point.
an::GyroNoiseModel nbk_model() {
  an::GyroNoiseModel g;
  g.n_deg_rt_h = 0.0008;
  g.b_deg_h = 0.05;
  g.k_deg_h15 = 0.15;
  g.flicker_tau_min_s = 0.1;
  g.flicker_tau_max_s = 1000.0;
  g.flicker_per_decade = 1;
  return g;
}
constexpr double kFs = 10.0;

double rel(std::optional<double> v, double truth) {
  return v ? *v / truth - 1.0 : NAN;
}

}  // namespace

TEST(SyntheticGyro, FlickerPartIsFlatAtTheNominalB) {
  // What the generated B truly is: its exact ADEV against 0.664 B.
  an::GyroNoiseModel only_b;
  only_b.b_deg_h = 0.05;
  only_b.flicker_tau_min_s = 0.1;
  only_b.flicker_tau_max_s = 1000.0;
  only_b.flicker_per_decade = 1;
  const double level = std::sqrt(2.0 * std::log(2.0) / M_PI) * 0.05 / 3600.0;
  for (std::size_t m = 16; m <= 2048; m *= 2) {
    const double adev = std::sqrt(an::gyro_noise_avar(only_b, m, kFs));
    EXPECT_NEAR(adev / level, 1.0, 0.015) << "tau=" << m / kFs;
  }
  // Outside the band it is not flicker: it falls off at long tau.
  EXPECT_LT(std::sqrt(an::gyro_noise_avar(only_b, 262144, kFs)) / level, 0.5);
}

TEST(SyntheticGyro, SimulatedCurveLiesWithinItsConfidenceIntervals) {
  const auto g = nbk_model();
  const std::size_t n = 1 << 20;
  const auto y = an::generate_gyro_noise(g, n, kFs, 11);
  an::AllanOptions o;
  o.confidence = 0.997;
  const auto pts = an::allan_deviation(y, kFs, an::octave_cluster_sizes(n), o);
  ASSERT_EQ(pts.size(), 19u);
  int outside = 0;
  for (const auto& p : pts) {
    const double truth = std::sqrt(an::gyro_noise_avar(g, p.m, kFs));
    if (truth < p.adev_lo || truth > p.adev_hi) ++outside;
  }
  EXPECT_LE(outside, 1) << "of " << pts.size() << " 99.7 % intervals miss the exact ADEV";
}

TEST(NoiseTerms, RecoversKnownNBKFromASyntheticGyro) {
  const auto g = nbk_model();
  const std::size_t n = 1 << 22;
  const auto y = an::generate_gyro_noise(g, n, kFs, 2024);
  const auto pts = an::overlapping_adev(y, kFs, an::octave_cluster_sizes(n));

  const auto fit = an::noise_terms_fit(pts);
  EXPECT_NEAR(rel(fit.n_deg_rt_h, g.n_deg_rt_h), 0.0, 0.10);
  EXPECT_NEAR(rel(fit.b_deg_h, g.b_deg_h), 0.0, 0.10);
  EXPECT_NEAR(rel(fit.k_deg_h15, g.k_deg_h15), 0.0, 0.10);
  EXPECT_FALSE(fit.q_urad);
  EXPECT_FALSE(fit.r_deg_h2);

  const auto slope = an::noise_terms_slope(pts);
  EXPECT_NEAR(rel(slope.n_deg_rt_h, g.n_deg_rt_h), 0.0, 0.10);
  // The flat minimum also holds some N and K: the slope-line B reads 4-7 % high here.
  EXPECT_NEAR(rel(slope.b_deg_h, g.b_deg_h), 0.0, 0.10);
  // The slope-line K is read off one point of the rising branch (edf ~ 60-250): on 16 seeds
  // it scattered -16 % ... +14 % around the truth on this record, so it is held to 20 %; the
  // fit, which pools the branch, to 10 % above.
  EXPECT_NEAR(rel(slope.k_deg_h15, g.k_deg_h15), 0.0, 0.20);
  EXPECT_FALSE(slope.q_urad);
  EXPECT_FALSE(slope.r_deg_h2);
}

TEST(NoiseTerms, WhiteNoiseHasOnlyN) {
  an::GyroNoiseModel g;
  g.n_deg_rt_h = 0.01;
  const std::size_t n = 200000;
  const auto y = an::generate_gyro_noise(g, n, 100.0, 3);
  const auto pts = an::overlapping_adev(y, 100.0, an::octave_cluster_sizes(n));
  for (const auto& t : {an::noise_terms_slope(pts), an::noise_terms_fit(pts)}) {
    EXPECT_NEAR(rel(t.n_deg_rt_h, 0.01), 0.0, 0.03);
    EXPECT_FALSE(t.q_urad);
    EXPECT_FALSE(t.b_deg_h);
    EXPECT_FALSE(t.k_deg_h15);
    EXPECT_FALSE(t.r_deg_h2);
  }
}

TEST(NoiseTerms, QuantizationAndRateRampRegions) {
  // Q dominates below ~0.2 s, N from there to ~50 s, R beyond (1e4 s record at 100 Hz).
  an::GyroNoiseModel g;
  g.q_urad = 0.5;
  g.n_deg_rt_h = 0.0067;
  g.r_deg_h2 = 5.75;
  const std::size_t n = 1000000;
  const auto y = an::generate_gyro_noise(g, n, 100.0, 5);
  const auto pts = an::overlapping_adev(y, 100.0, an::octave_cluster_sizes(n));
  for (const auto& t : {an::noise_terms_slope(pts), an::noise_terms_fit(pts)}) {
    EXPECT_NEAR(rel(t.q_urad, g.q_urad), 0.0, 0.10);
    EXPECT_NEAR(rel(t.n_deg_rt_h, g.n_deg_rt_h), 0.0, 0.10);
    EXPECT_NEAR(rel(t.r_deg_h2, g.r_deg_h2), 0.0, 0.10);
    EXPECT_FALSE(t.b_deg_h);
    EXPECT_FALSE(t.k_deg_h15);
  }
}

TEST(NoiseTerms, DegPerHourInputConvertsLikeDegPerSecond) {
  an::GyroNoiseModel g;
  g.n_deg_rt_h = 0.01;
  const std::size_t n = 100000;
  auto y = an::generate_gyro_noise(g, n, 100.0, 9);
  const auto dps = an::noise_terms_fit(an::overlapping_adev(y, 100.0, an::octave_cluster_sizes(n)));
  for (auto& v : y) v *= 3600.0;
  const auto dph = an::noise_terms_fit(an::overlapping_adev(y, 100.0, an::octave_cluster_sizes(n)),
                                       an::RateUnit::deg_per_h);
  ASSERT_TRUE(dps.n_deg_rt_h && dph.n_deg_rt_h);
  EXPECT_NEAR(*dph.n_deg_rt_h / *dps.n_deg_rt_h, 1.0, 1e-9);
}

// Issue 14: the fit squares the deviations; a curve near the ends of the double range is
// scaled first (exactly) instead of overflowing into nan: its terms are the terms of the
// unscaled curve times the scale.
TEST(NoiseTerms, FitOfACurveNearTheDoubleRangeScales) {
  an::GyroNoiseModel g;
  g.q_urad = 0.5;
  g.n_deg_rt_h = 0.0067;
  g.r_deg_h2 = 5.75;
  const std::size_t n = 200000;
  const auto y = an::generate_gyro_noise(g, n, 100.0, 5);
  const auto pts = an::overlapping_adev(y, 100.0, an::octave_cluster_sizes(n));
  const auto ref = an::noise_terms_fit(pts);
  ASSERT_TRUE(ref.n_deg_rt_h);
  for (const int k : {300, -300}) {
    auto scaled = pts;
    for (auto& p : scaled) {
      p.adev = std::ldexp(p.adev, k);
      p.adev_lo = std::ldexp(p.adev_lo, k);
      p.adev_hi = std::ldexp(p.adev_hi, k);
    }
    const auto t = an::noise_terms_fit(scaled);
    const auto same = [k](std::optional<double> a, std::optional<double> b, const char* what) {
      ASSERT_EQ(a.has_value(), b.has_value()) << what << " k " << k;
      if (a) {
        EXPECT_NEAR(*a / std::ldexp(*b, k), 1.0, 1e-9) << what << " k " << k;
      }
    };
    same(t.q_urad, ref.q_urad, "Q");
    same(t.n_deg_rt_h, ref.n_deg_rt_h, "N");
    same(t.b_deg_h, ref.b_deg_h, "B");
    same(t.k_deg_h15, ref.k_deg_h15, "K");
    same(t.r_deg_h2, ref.r_deg_h2, "R");
  }
}

TEST(NoiseTerms, TooShortCurveGivesNothing) {
  const std::vector<an::AllanPoint> one{{1, 0.01, 0.1, 100, 50.0, 0.09, 0.11}};
  const auto t = an::noise_terms_fit(one);
  EXPECT_FALSE(t.n_deg_rt_h || t.b_deg_h || t.q_urad || t.k_deg_h15 || t.r_deg_h2);
  const auto s = an::noise_terms_slope(one);
  EXPECT_FALSE(s.n_deg_rt_h || s.b_deg_h || s.q_urad || s.k_deg_h15 || s.r_deg_h2);
}
