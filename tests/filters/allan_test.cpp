#include "fogrig/filters/analysis/allan.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>

namespace an = fogrig::filters::analysis;
using an::AllanKind;
using an::PowerLawNoise;

namespace {

std::vector<double> read_column(const std::string& name) {
  const std::string path = std::string(FOGRIG_SOURCE_DIR) + "/tests/data/nist_sp1065/" + name;
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  std::vector<double> v;
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    v.push_back(std::stod(line));
  }
  return v;
}

// The portable generator of the NIST SP 1065 1000-point test suite.
std::vector<double> nbs_1000point() {
  std::vector<double> y;
  std::uint64_t n = 1234567890;
  for (int i = 0; i < 1000; ++i) {
    y.push_back(static_cast<double>(n) / 2147483647.0);
    n = (16807 * n) % 2147483647;
  }
  return y;
}

double dev_at(std::span<const double> y, std::size_t m, AllanKind kind) {
  an::AllanOptions o;
  o.kind = kind;
  const std::size_t ms[] = {m};
  const auto p = an::allan_deviation(y, 1.0, ms, o);
  EXPECT_EQ(p.size(), 1u);
  return p.empty() ? NAN : p[0].adev;
}

}  // namespace

TEST(OverlappingAdev, WhiteRateNoiseFallsAsOneOverRootTau) {
  // White rate noise of std sigma at fs: ADEV(tau) = sigma / sqrt(tau * fs).
  std::mt19937_64 rng(42);
  std::normal_distribution<double> n(0.0, 0.5);
  std::vector<double> x(200000);
  for (auto& v : x) v = n(rng);
  const double fs = 100.0;
  const auto m = an::octave_cluster_sizes(x.size());
  const auto pts = an::overlapping_adev(x, fs, m);
  ASSERT_EQ(pts.size(), m.size());
  for (const auto& p : pts) {
    if (p.m > 1000) break;  // few independent clusters beyond this: wide scatter
    const double expected = 0.5 / std::sqrt(p.tau_s * fs);
    EXPECT_NEAR(p.adev / expected, 1.0, 0.1) << "m=" << p.m;
  }
}

TEST(OverlappingAdev, ConstantRateHasZeroDeviation) {
  std::vector<double> x(1000, 3.25);
  const std::size_t m[] = {1, 10, 100};
  for (const auto& p : an::overlapping_adev(x, 10.0, m)) EXPECT_NEAR(p.adev, 0.0, 1e-12);
}

TEST(OverlappingAdev, SkipsImpossibleClusterSizes) {
  std::vector<double> x(11, 1.0);
  const std::size_t m[] = {0, 1, 5, 6};
  const auto pts = an::overlapping_adev(x, 1.0, m);
  ASSERT_EQ(pts.size(), 2u);
  EXPECT_EQ(pts[1].m, 5u);
  EXPECT_EQ(pts[1].terms, 2u);  // 12 phase points - 2*5
}

TEST(OverlappingAdev, LargeRateOffsetDoesNotCostPrecision) {
  // A 500 deg/s table rate under 1e-4 deg/s of noise for 2e6 samples: the angle reaches
  // 1e4 deg, yet the deviation must match that of the noise alone.
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g(0.0, 1e-4);
  std::vector<double> noise(2000000), shifted(noise.size());
  for (std::size_t i = 0; i < noise.size(); ++i) {
    noise[i] = g(rng);
    shifted[i] = 500.0 + noise[i];
  }
  const std::size_t m[] = {1, 100, 10000, 500000};
  const auto a = an::overlapping_adev(noise, 100.0, m);
  const auto b = an::overlapping_adev(shifted, 100.0, m);
  ASSERT_EQ(a.size(), 4u);
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(b[i].adev / a[i].adev, 1.0, 1e-7);
}

// Issue 14: samples near the ends of the double range (and sample rates there) are computed
// exactly scaled, not overflowed into nan: the deviation of x * 2^k is the deviation of x times
// 2^k, bit for bit, for every kind, and an upper bound beyond a double is refused by name.
TEST(OverlappingAdev, SamplesNearTheDoubleRangeScaleExactly) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> g(3.0, 1.0);
  std::vector<double> x(4000);
  for (auto& v : x) v = g(rng);
  const std::size_t m[] = {1, 2, 10, 100, 1000};
  for (const auto kind : {AllanKind::overlapping, AllanKind::non_overlapping, AllanKind::modified}) {
    an::AllanOptions o;
    o.kind = kind;
    const auto ref = an::allan_deviation(x, 10.0, m, o);
    ASSERT_EQ(ref.size(), 5u);
    for (const int k : {1000, 600, -600, -1000, -1060}) {
      std::vector<double> y(x.size()), back(x.size());
      for (std::size_t i = 0; i < x.size(); ++i) {
        y[i] = std::ldexp(x[i], k);
        // Below 2^-1022 the samples are subnormal, i.e. already rounded: the reference is the
        // deviation of what they hold, scaled back up (exactly).
        back[i] = std::ldexp(y[i], -k);
      }
      const auto want = k >= -1000 ? ref : an::allan_deviation(back, 10.0, m, o);
      if (k >= -1000) {
        EXPECT_EQ(back, x);
      }
      const auto p = an::allan_deviation(y, 10.0, m, o);
      ASSERT_EQ(p.size(), want.size());
      for (std::size_t i = 0; i < p.size(); ++i) {
        EXPECT_EQ(p[i].adev, std::ldexp(want[i].adev, k)) << "k " << k << " m " << m[i];
        EXPECT_EQ(p[i].adev_lo, std::ldexp(want[i].adev_lo, k)) << "k " << k;
        EXPECT_EQ(p[i].adev_hi, std::ldexp(want[i].adev_hi, k)) << "k " << k;
        EXPECT_EQ(p[i].noise, want[i].noise);
        EXPECT_EQ(p[i].edf, want[i].edf);
      }
    }
    // Sample rates near the ends of the range: the same deviations, tau scaled.
    for (const double fs : {std::ldexp(10.0, 1000), std::ldexp(10.0, -1000)}) {
      const auto p = an::allan_deviation(x, fs, m, o);
      ASSERT_EQ(p.size(), ref.size());
      for (std::size_t i = 0; i < p.size(); ++i) {
        EXPECT_EQ(p[i].adev, ref[i].adev) << "fs " << fs;
        EXPECT_TRUE(std::isfinite(p[i].tau_s));
      }
    }
  }
  // +-1.7e308: no nan, a refusal (the confidence bound does not fit a double).
  std::vector<double> edge(x.size());
  for (std::size_t i = 0; i < x.size(); ++i) edge[i] = (i % 2 ? -1.7e308 : 1.7e308);
  try {
    (void)an::allan_deviation(edge, 10.0, m);
    ADD_FAILURE() << "no refusal";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("beyond the range of a double"), std::string::npos);
  }
}

TEST(TauSets, TausBeyondAnyIntegerAreRefusedWithoutOverflow) {
  for (const char* tau : {"1e300", "1e19", "1.7e308"}) {
    try {
      (void)an::parse_tau_set(tau, 8, 10.0);
      ADD_FAILURE() << tau;
    } catch (const std::invalid_argument& e) {
      const std::string w = e.what();
      EXPECT_EQ(w.find("-9223372036854775808"), std::string::npos) << w;
      EXPECT_NE(w.find(std::string("tau ") + tau + " s needs "), std::string::npos) << w;
    }
  }
}

// ---- Published reference values (tests/data/nist_sp1065/README.md) -------------------------

TEST(AllanReference, NinePointDataMatchesNistDigits) {
  const auto y = read_column("nbs14_9point.txt");
  ASSERT_EQ(y.size(), 9u);
  EXPECT_NEAR(dev_at(y, 1, AllanKind::non_overlapping), 91.22945, 5e-5);
  EXPECT_NEAR(dev_at(y, 1, AllanKind::overlapping), 91.22945, 5e-5);
  EXPECT_NEAR(dev_at(y, 1, AllanKind::modified), 91.22945, 5e-5);
  EXPECT_NEAR(dev_at(y, 2, AllanKind::non_overlapping), 115.8082, 5e-4);
  EXPECT_NEAR(dev_at(y, 2, AllanKind::overlapping), 85.95287, 5e-5);
  EXPECT_NEAR(dev_at(y, 2, AllanKind::modified), 74.78849, 5e-5);
}

TEST(AllanReference, ThousandPointFileIsTheNistGenerator) {
  const auto file = read_column("nbs_1000point.txt");
  const auto gen = nbs_1000point();
  ASSERT_EQ(file.size(), 1000u);
  for (std::size_t i = 0; i < gen.size(); ++i) ASSERT_NEAR(file[i], gen[i], 6e-11) << i;
  // n_1..n_3 as published.
  EXPECT_DOUBLE_EQ(gen[1] * 2147483647.0, 395529916.0);
  EXPECT_DOUBLE_EQ(gen[2] * 2147483647.0, 1209410747.0);
  EXPECT_DOUBLE_EQ(gen[3] * 2147483647.0, 633705974.0);
}

TEST(AllanReference, ThousandPointDataMatchesNistDigits) {
  const auto y = read_column("nbs_1000point.txt");
  struct Row {
    AllanKind kind;
    double at1, at10, at100;
  };
  const Row rows[] = {
      {AllanKind::non_overlapping, 2.922319e-01, 9.965736e-02, 3.897804e-02},
      {AllanKind::overlapping, 2.922319e-01, 9.159953e-02, 3.241343e-02},
      {AllanKind::modified, 2.922319e-01, 6.172376e-02, 2.170921e-02},
  };
  for (const auto& r : rows) {
    // Seven significant digits published: half a unit in the last place.
    EXPECT_NEAR(dev_at(y, 1, r.kind) / r.at1, 1.0, 2e-6);
    EXPECT_NEAR(dev_at(y, 10, r.kind) / r.at10, 1.0, 2e-6);
    EXPECT_NEAR(dev_at(y, 100, r.kind) / r.at100, 1.0, 2e-6);
  }
}

TEST(AllanReference, Stable32ConfidenceIntervalsOnPhaseDat) {
  // Stable32 1.60, PHASE.DAT (the phase of the 1000-point suite), overlapping ADEV, octave,
  // alpha = 0, 68.3 %: tau, min sigma, sigma, max sigma.
  struct Row {
    std::size_t m;
    double lo, dev, hi;
  };
  const Row s32[] = {
      {1, 2.8515e-01, 2.9223e-01, 2.9987e-01},  {2, 1.9520e-01, 2.0102e-01, 2.0738e-01},
      {4, 1.3931e-01, 1.4479e-01, 1.5098e-01},  {8, 1.0038e-01, 1.0570e-01, 1.1198e-01},
      {16, 5.7696e-02, 6.1915e-02, 6.7217e-02}, {32, 4.3654e-02, 4.8082e-02, 5.4202e-02},
      {64, 3.1755e-02, 3.6237e-02, 4.3377e-02}, {128, 2.3045e-02, 2.7674e-02, 3.7027e-02},
  };
  const auto y = read_column("nbs_1000point.txt");
  an::AllanOptions o;
  o.noise = PowerLawNoise::white_fm;
  o.confidence = 0.683;  // Stable32's "Confidence Factor = 0.683"
  std::vector<std::size_t> ms;
  for (const auto& r : s32) ms.push_back(r.m);
  const auto pts = an::allan_deviation(y, 1.0, ms, o);
  ASSERT_EQ(pts.size(), ms.size());
  for (std::size_t i = 0; i < pts.size(); ++i) {
    SCOPED_TRACE("m=" + std::to_string(ms[i]));
    EXPECT_NEAR(pts[i].adev / s32[i].dev, 1.0, 2e-4);  // 5 digits printed
    // Stable32 computes the edf with Greenhall's algorithm, we with SP 1065's simple formula
    // for white FM; the bounds (which move as 1/sqrt(edf)) agree to within 0.5 % of sigma.
    EXPECT_NEAR((pts[i].adev_lo - s32[i].lo) / s32[i].dev, 0.0, 5e-3);
    EXPECT_NEAR((pts[i].adev_hi - s32[i].hi) / s32[i].dev, 0.0, 5e-3);
  }
}

// ---- chi-squared quantiles -----------------------------------------------------------------

TEST(Chi2Quantile, MatchesPublishedTableValues) {
  // Standard chi-squared table (e.g. NIST/SEMATECH e-Handbook, Table 1.3.6.7.4), 3-5 decimals.
  struct Row {
    double p, dof, x;
  };
  const Row table[] = {
      {0.95, 1, 3.841},   {0.05, 1, 0.004},  {0.975, 2, 7.378},    {0.025, 2, 0.051},
      {0.95, 10, 18.307}, {0.05, 10, 3.940}, {0.99, 100, 135.807}, {0.01, 100, 70.065},
      {0.90, 5, 9.236},   {0.10, 5, 1.610},  {0.995, 30, 53.672},  {0.005, 30, 13.787},
  };
  for (const auto& r : table) {
    EXPECT_NEAR(an::chi2_quantile(r.p, r.dof), r.x, 6e-4) << "p=" << r.p << " dof=" << r.dof;
  }
}

TEST(Chi2Quantile, AgreesWithClosedFormsForSmallDof) {
  // dof = 2: exponential, x = -2 ln(1 - p). dof = 1: x = z^2 with erf(z / sqrt 2) = p.
  for (const double p : {1e-6, 0.01, 0.1587, 0.5, 0.8413, 0.999}) {
    EXPECT_NEAR(an::chi2_quantile(p, 2.0) / (-2.0 * std::log1p(-p)), 1.0, 1e-12) << p;
    const double x = an::chi2_quantile(p, 1.0);
    EXPECT_NEAR(std::erf(std::sqrt(x / 2.0)), p, 1e-12) << p;
  }
  // Non-integer dof: the median of chi2(k) lies in (k - 2/3 - ..., k) and grows with k.
  EXPECT_LT(an::chi2_quantile(0.5, 0.7), an::chi2_quantile(0.5, 1.0));
  EXPECT_THROW((void)an::chi2_quantile(0.0, 3.0), std::invalid_argument);
  EXPECT_THROW((void)an::chi2_quantile(0.5, 0.0), std::invalid_argument);
}

// ---- edf and confidence intervals, checked by simulation -----------------------------------

namespace {

// Empirical edf of the AVAR estimate (2 mean^2 / var over trials) and the coverage of the
// intervals, for `trials` series made by `make`.
template <class Make>
void check_edf_and_coverage(Make make, PowerLawNoise noise, std::size_t m, double true_adev,
                            const char* what) {
  constexpr int kTrials = 2000;
  std::mt19937_64 rng(1234);
  an::AllanOptions o;
  o.noise = noise;
  const std::size_t ms[] = {m};
  double s = 0, s2 = 0, edf = 0;
  int covered = 0;
  for (int t = 0; t < kTrials; ++t) {
    const auto y = make(rng);
    const auto p = an::allan_deviation(y, 1.0, ms, o);
    ASSERT_EQ(p.size(), 1u);
    const double v = p[0].adev * p[0].adev;
    s += v;
    s2 += v * v;
    edf = p[0].edf;
    if (p[0].adev_lo <= true_adev && true_adev <= p[0].adev_hi) ++covered;
  }
  const double mean = s / kTrials;
  const double var = s2 / kTrials - mean * mean;
  const double edf_empirical = 2.0 * mean * mean / var;
  // 2000 trials: the empirical variance is good to about 3 % (1 sigma).
  EXPECT_NEAR(edf_empirical / edf, 1.0, 0.12) << what << " edf formula " << edf;
  EXPECT_NEAR(std::sqrt(mean) / true_adev, 1.0, 0.02) << what;
  // Coverage of the 68.3 % interval: binomial sigma 1 %.
  EXPECT_NEAR(covered / double(kTrials), 0.6827, 0.04) << what;
}

}  // namespace

TEST(AllanConfidence, WhiteFmEdfAndCoverage) {
  const auto make = [](std::mt19937_64& rng) {
    std::normal_distribution<double> g(0.0, 1.0);
    std::vector<double> y(1000);
    for (auto& v : y) v = g(rng);
    return y;
  };
  check_edf_and_coverage(make, PowerLawNoise::white_fm, 10, 1.0 / std::sqrt(10.0), "WFM m=10");
  check_edf_and_coverage(make, PowerLawNoise::white_fm, 100, 0.1, "WFM m=100");
}

TEST(AllanConfidence, RandomWalkFmEdfAndCoverage) {
  // Rate random walk with unit steps: AVAR(tau) = tau / 3 + 1 / (6 tau) in samples (discrete).
  const auto make = [](std::mt19937_64& rng) {
    std::normal_distribution<double> g(0.0, 1.0);
    std::vector<double> y(1000);
    double w = 0;
    for (auto& v : y) v = (w += g(rng));
    return y;
  };
  const double m = 20;
  check_edf_and_coverage(make, PowerLawNoise::random_walk_fm, 20,
                         std::sqrt((2.0 * m * m + 1.0) / (6.0 * m)), "RWFM m=20");
}

TEST(AllanConfidence, WhitePmEdfAndCoverage) {
  // White angle noise (rate = difference of white angle): AVAR(m) = 3 / m^2 for unit angle
  // variance (three independent angle terms in each second difference, m >= 1).
  const auto make = [](std::mt19937_64& rng) {
    std::normal_distribution<double> g(0.0, 1.0);
    std::vector<double> y(1000);
    double prev = g(rng);
    for (auto& v : y) {
      const double x = g(rng);
      v = x - prev;
      prev = x;
    }
    return y;
  };
  check_edf_and_coverage(make, PowerLawNoise::white_pm, 8, std::sqrt(3.0) / 8.0, "WPM m=8");
}

// ---- noise identification ------------------------------------------------------------------

TEST(NoiseId, Lag1AutocorrelationNamesTheBasicNoises) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<double> white(4096), walk(4096), wpm(4096);
  double w = 0, prev = g(rng);
  for (std::size_t i = 0; i < white.size(); ++i) {
    white[i] = g(rng);
    walk[i] = (w += g(rng));
    const double x = g(rng);
    wpm[i] = x - prev;
    prev = x;
  }
  EXPECT_EQ(an::noise_from_lag1_acf(white), PowerLawNoise::white_fm);
  EXPECT_EQ(an::noise_from_lag1_acf(walk), PowerLawNoise::random_walk_fm);
  EXPECT_EQ(an::noise_from_lag1_acf(wpm), PowerLawNoise::white_pm);
  EXPECT_EQ(an::noise_from_lag1_acf(std::span(white).first(31)), std::nullopt);

  const auto pts = an::overlapping_adev(walk, 1.0, an::octave_cluster_sizes(walk.size()));
  ASSERT_GT(pts.size(), 3u);
  EXPECT_EQ(pts[0].noise, PowerLawNoise::random_walk_fm);
  EXPECT_TRUE(pts[0].noise_from_acf);
  // 4096 / 2048 = 2 averages: unidentified, so the smallest edf of the five models.
  EXPECT_FALSE(pts.back().noise_from_acf);
  for (const auto noise :
       {PowerLawNoise::white_pm, PowerLawNoise::flicker_pm, PowerLawNoise::white_fm,
        PowerLawNoise::flicker_fm, PowerLawNoise::random_walk_fm})
    EXPECT_LE(pts.back().edf, an::edf_simple(walk.size() + 1, pts.back().m, noise));
}

// ---- tau sets ------------------------------------------------------------------------------

TEST(TauSets, OctaveDecadeLogAndLists) {
  EXPECT_EQ(an::octave_cluster_sizes(20), (std::vector<std::size_t>{1, 2, 4, 8}));
  EXPECT_EQ(an::decade_cluster_sizes(1000),
            (std::vector<std::size_t>{1, 2, 4, 10, 20, 40, 100, 200, 400}));
  const auto lg = an::log_cluster_sizes(100000, 50);
  ASSERT_FALSE(lg.empty());
  EXPECT_EQ(lg.front(), 1u);
  EXPECT_EQ(lg.back(), 49999u);
  EXPECT_LE(lg.size(), 50u);
  EXPECT_GT(lg.size(), 35u);
  for (std::size_t i = 1; i < lg.size(); ++i) EXPECT_GT(lg[i], lg[i - 1]);

  EXPECT_EQ(an::parse_tau_set("octave", 20, 1.0), an::octave_cluster_sizes(20));
  EXPECT_EQ(an::parse_tau_set("log:50", 100000, 1.0), lg);
  EXPECT_EQ(an::parse_tau_set("0.01, 1,0.5,1", 10000, 100.0),
            (std::vector<std::size_t>{1, 50, 100}));
  EXPECT_THROW((void)an::parse_tau_set("log:1", 100, 1.0), std::invalid_argument);
  EXPECT_THROW((void)an::parse_tau_set("fast", 100, 1.0), std::invalid_argument);
  EXPECT_THROW((void)an::parse_tau_set("0.001", 100, 100.0), std::invalid_argument);
  try {
    (void)an::parse_tau_set("1,60", 1000, 10.0);
    ADD_FAILURE() << "60 s does not fit in 100 s";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("tau 60 s"), std::string::npos) << e.what();
  }
}
