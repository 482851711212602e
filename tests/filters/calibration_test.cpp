// Rate-test calibration on synthetic dwells of a gyro with a known scale factor, asymmetry,
// nonlinearity, bias, temperature sensitivity and Earth's rate (the mock FOG's error model,
// docs/mock.md): every estimate of the IEEE 952 two-slope model within its stated uncertainty
// of the truth, with uncertainties that match the noise (not inflated by a wrong model), and the
// single-slope figures beside it showing what the issue 16 reproduction showed.
#include "fogrig/filters/analysis/calibration.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

namespace an = fogrig::filters::analysis;

namespace {

constexpr double kSf = 1.000250;
constexpr double kBiasDegH = 0.75;
constexpr double kFs = 100.0;
constexpr double kNoiseDps = 0.01;  // white, per sample
constexpr double kDwellS = 60.0;

const double kRates[] = {0, 1, -1, 2, -2, 5, -5, 10, -10, 20, -20, 50, -50, 100, -100, 200, -200};

// Averages kDwellS of samples of `truth_out` (output without noise) plus white noise.
an::RateSegment segment(double commanded, double truth_out, std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, kNoiseDps);
  const auto n = static_cast<std::size_t>(kDwellS * kFs);
  double s = 0, s2 = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double v = truth_out + g(rng);
    s += v;
    s2 += v * v;
  }
  const double mean = s / n;
  const double sd = std::sqrt((s2 - n * mean * mean) / (n - 1));
  return {commanded, mean, n, kDwellS, sd / std::sqrt(static_cast<double>(n)), std::nullopt};
}

// ---- the mock FOG's truth ------------------------------------------------------------------

// The mock's error model (docs/mock.md, "Error model"): SF(w) = 1 + 1e-6 (sf + nl |w| / FS
// +/- asym / 2), out = SF(w) w + bias + tc (T - T_ref); T(t) = 25 + rise (1 - exp(-t / tau)).
struct Truth {
  double sf_ppm = 500.0;
  double asym_ppm = 0.0;
  double nl_ppm = 0.0;
  double fs_dps = 100.0;
  double bias_deg_h = 10.0;
  double tc_deg_h_per_c = 0.0;
  double t_ref_c = 25.0;
  double rise_c = 0.0;
  double tau_s = 100.0;
  double out(double w, double temp) const {
    const double sf =
        1.0 + 1e-6 * (sf_ppm + nl_ppm * std::abs(w) / fs_dps + (w >= 0 ? 0.5 : -0.5) * asym_ppm);
    return sf * w + (bias_deg_h + tc_deg_h_per_c * (temp - t_ref_c)) / 3600.0;
  }
  double temperature(double t_s) const { return 25.0 + rise_c * (1.0 - std::exp(-t_s / tau_s)); }
};

// The plan: a 30 s rest, the alternating +-10/20/50/100 ladder, a 30 s rest; 30 s dwells
// at 100 Hz.
const double kLadder[] = {0, 10, -10, 20, -20, 50, -50, 100, -100, 0};
constexpr double kLadderDwellS = 30.0;
constexpr double kLadderNoiseDps = 0.005;

struct Record {
  std::vector<an::RateSegment> noisy;
  std::vector<an::RateSegment> exact;  // the same dwells without noise
};

// Dwells sample by sample: noise, the output at the sample's temperature, dwell_statistics().
Record ladder(const Truth& truth, unsigned seed, bool with_temperature = true) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, kLadderNoiseDps);
  const auto n = static_cast<std::size_t>(kLadderDwellS * kFs);
  Record rec;
  double t0 = 0.0;
  for (const double w : kLadder) {
    std::vector<double> t(n), rate(n), exact(n), temp(n);
    for (std::size_t i = 0; i < n; ++i) {
      t[i] = t0 + static_cast<double>(i) / kFs;
      temp[i] = truth.temperature(t[i]);
      exact[i] = truth.out(w, temp[i]);
      rate[i] = exact[i] + g(rng);
    }
    t0 += kLadderDwellS + 5.0;  // 5 s of ramp and settle between the dwells
    const std::span<const double> tt =
        with_temperature ? std::span<const double>(temp) : std::span<const double>();
    const auto d = an::dwell_statistics(t, rate, tt, t.front(), 0.0);
    const auto e = an::dwell_statistics(t, exact, tt, t.front(), 0.0);
    EXPECT_TRUE(d.rejected.empty()) << d.rejected;
    rec.noisy.push_back({w, d.mean_dps, d.n, d.dwell_s, d.mean_sigma_dps, d.temperature_c});
    rec.exact.push_back({w, e.mean_dps, e.n, e.dwell_s, std::nullopt, e.temperature_c});
  }
  return rec;
}

// The definition applied to the noiseless dwells, by an independent least squares: what the
// estimates should come out as (for a nonlinear gyro the K+/K-/bias of the model are the
// least-squares ones for this rate set; the residuals its nonlinearity).
struct Expected {
  Eigen::VectorXd beta;   // K+, K-, B0 [deg/s], (Kt [deg/s per degC])
  Eigen::VectorXd resid;  // [deg/s]
  Eigen::MatrixXd xtx_inv;
  double t_ref = 0.0;
};
Expected expected_fit(const std::vector<an::RateSegment>& exact, bool temperature_term) {
  const auto k = static_cast<Eigen::Index>(exact.size());
  Eigen::MatrixXd x(k, temperature_term ? 4 : 3);
  Eigen::VectorXd y(k);
  Expected e;
  if (temperature_term) {
    for (const auto& s : exact) e.t_ref += *s.temperature_c;
    e.t_ref /= static_cast<double>(k);
  }
  for (Eigen::Index i = 0; i < k; ++i) {
    const auto& s = exact[static_cast<std::size_t>(i)];
    x(i, 0) = s.commanded_dps > 0 ? s.commanded_dps : 0.0;
    x(i, 1) = s.commanded_dps < 0 ? s.commanded_dps : 0.0;
    x(i, 2) = 1.0;
    if (temperature_term) x(i, 3) = *s.temperature_c - e.t_ref;
    y(i) = s.mean_dps;
  }
  e.beta = x.colPivHouseholderQr().solve(y);
  e.resid = y - x * e.beta;
  e.xtx_inv = (x.transpose() * x).inverse();
  return e;
}

// Every estimate against the truth within 3 of its stated sigmas, and each sigma within a factor
// of what the model's residual variance should be: the dwells' white noise (kLadderNoiseDps /
// sqrt(n) per dwell) plus the truth's own residuals (the gyro's nonlinearity, which the model
// keeps in its residuals by definition), propagated through the model. A model that leaves a
// systematic part of the gyro in the residuals (an asymmetry, a temperature drift) inflates them
// beyond that.
void expect_truth_within_uncertainty(const an::CalibrationResult& c, const Record& rec,
                                     bool temperature_term) {
  const Expected e = expected_fit(rec.exact, temperature_term);
  const double se = kLadderNoiseDps / std::sqrt(kLadderDwellS * kFs);
  const auto dof = static_cast<double>(rec.exact.size()) - static_cast<double>(e.beta.size());
  const double s_model = std::sqrt(se * se + e.resid.squaredNorm() / dof);
  const auto noise_sigma = [&](const Eigen::VectorXd& a) {
    return s_model * std::sqrt(a.dot(e.xtx_inv * a));
  };
  const Eigen::Index p = e.beta.size();
  Eigen::VectorXd a_sf = Eigen::VectorXd::Zero(p), a_b = a_sf, a_asym = a_sf;
  a_sf(0) = a_sf(1) = 0.5;
  a_b(2) = 1.0;
  const double k_true = 0.5 * (e.beta(0) + e.beta(1));
  a_asym(0) = 1.0 / k_true;
  a_asym(1) = -1.0 / k_true;
  // A factor 2.5 either way: the residual variance of 6 or 7 degrees of freedom scatters by
  // ~30 % (1 sigma); a missing term of the size inflates the sigmas 5 to 50 fold.
  const auto expect_sigma = [](double stated, double noise, const char* what) {
    EXPECT_GT(stated, noise / 2.5) << what;
    EXPECT_LT(stated, noise * 2.5) << what;
  };
  EXPECT_NEAR(c.scale_factor, k_true, 3.0 * c.scale_factor_sigma);
  expect_sigma(c.scale_factor_sigma, noise_sigma(a_sf), "scale factor sigma");
  ASSERT_TRUE(c.scale_factor_positive && c.scale_factor_negative && c.asymmetry_ppm);
  EXPECT_NEAR(*c.scale_factor_positive, e.beta(0), 3.0 * *c.scale_factor_positive_sigma);
  EXPECT_NEAR(*c.scale_factor_negative, e.beta(1), 3.0 * *c.scale_factor_negative_sigma);
  const double asym_true = (e.beta(0) - e.beta(1)) / k_true * 1e6;
  EXPECT_NEAR(*c.asymmetry_ppm, asym_true, 3.0 * *c.asymmetry_sigma_ppm);
  expect_sigma(*c.asymmetry_sigma_ppm, noise_sigma(a_asym) * 1e6, "asymmetry sigma");
  EXPECT_NEAR(c.bias_deg_h, e.beta(2) * 3600.0, 3.0 * c.bias_sigma_deg_h);
  expect_sigma(c.bias_sigma_deg_h, noise_sigma(a_b) * 3600.0, "bias sigma");
  // Nonlinearity: the model's residuals, point by point within 3.5 standard errors of the
  // truth's, and the max (ppm of full scale) within 3 noise floors.
  ASSERT_EQ(c.residual_dps.size(), rec.exact.size());
  double true_max = 0.0;
  for (std::size_t i = 0; i < rec.exact.size(); ++i) {
    EXPECT_NEAR(c.residual_dps[i], e.resid(static_cast<Eigen::Index>(i)), 3.5 * se) << i;
    true_max = std::max(true_max, std::abs(e.resid(static_cast<Eigen::Index>(i))));
  }
  ASSERT_TRUE(c.nonlinearity_noise_ppm_fs);
  const double true_max_ppm = true_max / (k_true * 100.0) * 1e6;
  EXPECT_NEAR(c.nonlinearity_max_ppm_fs, true_max_ppm, 3.0 * *c.nonlinearity_noise_ppm_fs);
  if (temperature_term) {
    ASSERT_TRUE(c.temperature_coefficient_deg_h_per_c);
    EXPECT_NEAR(*c.temperature_coefficient_deg_h_per_c, e.beta(3) * 3600.0,
                3.0 * *c.temperature_coefficient_sigma_deg_h_per_c);
    ASSERT_TRUE(c.temperature_ref_c);
    EXPECT_NEAR(*c.temperature_ref_c, e.t_ref, 1e-9);
  }
}

}  // namespace

TEST(Calibration, EarthRateAlongTheInputAxis) {
  const double lat = 48.0;
  const double up = an::earth_rate_along_axis_deg_h({lat, an::InputAxis::up});
  EXPECT_NEAR(up, 15.041067 * std::sin(lat * M_PI / 180.0), 1e-12);
  EXPECT_NEAR(an::earth_rate_along_axis_deg_h({lat, an::InputAxis::down}), -up, 1e-12);
  EXPECT_NEAR(an::earth_rate_along_axis_deg_h({lat, an::InputAxis::north}),
              15.041067 * std::cos(lat * M_PI / 180.0), 1e-12);
  EXPECT_EQ(an::earth_rate_along_axis_deg_h({lat, an::InputAxis::east}), 0.0);
  EXPECT_NEAR(an::earth_rate_along_axis_deg_h({90.0, an::InputAxis::up}), 15.041067, 1e-12);
  // The one constant: 7.292115e-5 rad/s (WGS 84), as the mock simulates it.
  EXPECT_NEAR(an::kEarthRateDegH, 7.292115e-5 * 180.0 / M_PI * 3600.0, 1e-6);
}

TEST(Calibration, RecoversScaleFactorAndBiasWithEarthRateWithinUncertainty) {
  const an::EarthRateSetup site{48.0, an::InputAxis::up};
  const double earth_dps = an::earth_rate_along_axis_deg_h(site) / 3600.0;
  std::mt19937_64 rng(77);
  std::vector<an::RateSegment> segs;
  for (const double w : kRates)
    segs.push_back(segment(w, kSf * (w + earth_dps) + kBiasDegH / 3600.0, rng));
  an::CalibrationOptions o;
  o.earth = site;
  const auto c = an::calibrate(segs, o);
  EXPECT_EQ(c.model, an::CalibrationModel::ieee952_two_slope);
  // Noise only: sigma(K+-) = 1.3e-4 / sqrt(sum_+ w^2), sigma(SF) = that / sqrt 2 = 4e-7,
  // sigma(bias) ~ 1.3e-4 / sqrt(17) h.
  EXPECT_GT(c.scale_factor_sigma, 2e-7);
  EXPECT_LT(c.scale_factor_sigma, 8e-7);
  EXPECT_NEAR(c.scale_factor, kSf, 3.0 * c.scale_factor_sigma);
  EXPECT_GT(c.bias_sigma_deg_h, 0.05);
  EXPECT_LT(c.bias_sigma_deg_h, 0.3);
  EXPECT_NEAR(c.bias_deg_h, kBiasDegH, 3.0 * c.bias_sigma_deg_h);
  EXPECT_NEAR(c.earth_rate_deg_h, 11.178, 1e-3);
  EXPECT_EQ(c.residual_dps.size(), segs.size());
  // Without the Earth term the bias carries SF * Earth's rate.
  const auto raw = an::calibrate(segs);
  EXPECT_NEAR(raw.bias_deg_h - c.bias_deg_h, kSf * 11.178, 1e-2);
}

TEST(Calibration, RecoversAKnownAsymmetryWithinUncertainty) {
  constexpr double kAsymPpm = 120.0;  // (SF+ - SF-) / SF
  std::mt19937_64 rng(78);
  std::vector<an::RateSegment> segs;
  for (const double w : kRates) {
    const double sf = kSf * (1.0 + (w > 0 ? 0.5 : -0.5) * kAsymPpm * 1e-6);
    segs.push_back(segment(w, sf * w + kBiasDegH / 3600.0, rng));
  }
  const auto c = an::calibrate(segs);
  ASSERT_TRUE(c.asymmetry_ppm && c.asymmetry_sigma_ppm);
  EXPECT_LT(*c.asymmetry_sigma_ppm, 5.0);
  EXPECT_NEAR(*c.asymmetry_ppm, kAsymPpm, 3.0 * *c.asymmetry_sigma_ppm);
  EXPECT_NEAR(c.scale_factor, kSf, 3.0 * c.scale_factor_sigma);
  ASSERT_TRUE(c.scale_factor_positive && c.scale_factor_negative);
  EXPECT_GT(*c.scale_factor_positive, *c.scale_factor_negative);
  EXPECT_NEAR(c.bias_deg_h, kBiasDegH, 3.0 * c.bias_sigma_deg_h);
}

// The issue 16 reproduction: SF +500 ppm, asymmetry 300 ppm, no nonlinearity, bias 10 deg/h, no
// temperature terms, no Earth's rate, the +-10/20/50/100 ladder between two rests. The single
// slope's intercept absorbs the asymmetry (bias + asym/2 * mean |w|), its residuals show it as
// nonlinearity and widen its scale-factor sigma; the IEEE 952 model gives the truth.
TEST(Calibration, AsymmetryAloneTheTwoSlopeModelGivesTheTruthTheSingleSlopeDoesNot) {
  Truth truth;
  truth.asym_ppm = 300.0;
  const auto rec = ladder(truth, 16);
  const auto c = an::calibrate(rec.noisy);
  EXPECT_EQ(c.model, an::CalibrationModel::ieee952_two_slope);
  EXPECT_STREQ(an::to_string(c.model), "ieee952-two-slope");
  expect_truth_within_uncertainty(c, rec, false);
  EXPECT_NEAR(c.bias_deg_h, 10.0, 3.0 * c.bias_sigma_deg_h);
  EXPECT_NEAR(c.scale_factor, 1.0005, 3.0 * c.scale_factor_sigma);
  EXPECT_LT(c.scale_factor_sigma / c.scale_factor * 1e6, 5.0);  // "a few ppm"
  EXPECT_NEAR(*c.asymmetry_ppm, 300.0 / 1.0005, 3.0 * *c.asymmetry_sigma_ppm);
  EXPECT_LT(c.nonlinearity_max_ppm_fs, 3.0 * *c.nonlinearity_noise_ppm_fs);  // truth: 0
  EXPECT_FALSE(c.temperature_term_used);  // no temperature variation
  // The single slope, as the issue measured it.
  double mean_abs = 0.0;
  for (const double w : kLadder) mean_abs += std::abs(w);
  mean_abs /= std::size(kLadder);
  const auto& s = c.single_slope;
  EXPECT_NEAR(s.bias_deg_h, 10.0 + 0.5 * 300e-6 * mean_abs * 3600.0, 3.0 * s.bias_sigma_deg_h);
  EXPECT_GT(s.bias_deg_h - 10.0, 5.0 * c.bias_sigma_deg_h);
  EXPECT_GT(s.nonlinearity_max_ppm_fs, 10.0 * c.nonlinearity_max_ppm_fs);
  EXPECT_GT(s.scale_factor_sigma, 5.0 * c.scale_factor_sigma);
}

// Dwells that happen to lie on the model (residuals ~0) do not make the estimates exact: the
// stated sigmas are at least what the dwells' own noise (their mean_sigma_dps) gives through the
// fit. The residual-scaled covariance alone stated ~1e-13 deg/h of bias uncertainty here.
TEST(Calibration, DwellsOnTheModelStillStateTheDwellsNoise) {
  const double se = 3e-4;  // deg/s: each dwell mean's standard error
  std::vector<an::RateSegment> segs;
  for (const double w : kLadder)
    segs.push_back({w, (w >= 0 ? 1.00065 : 1.00035) * w + 10.0 / 3600.0, 1000, 10.0, se, {}});
  const auto c = an::calibrate(segs);
  ASSERT_EQ(c.model, an::CalibrationModel::ieee952_two_slope);
  // What the noise gives through ordinary least squares (independent of the implementation).
  const auto k = static_cast<Eigen::Index>(segs.size());
  Eigen::MatrixXd x(k, 3);
  for (Eigen::Index i = 0; i < k; ++i) {
    const double w = segs[static_cast<std::size_t>(i)].commanded_dps;
    x.row(i) << std::max(w, 0.0), std::min(w, 0.0), 1.0;
  }
  const Eigen::MatrixXd a = (x.transpose() * x).inverse() * x.transpose();
  const Eigen::MatrixXd cov = a * a.transpose() * se * se;
  EXPECT_NEAR(c.bias_sigma_deg_h, std::sqrt(cov(2, 2)) * 3600.0, 1e-9);
  EXPECT_NEAR(c.scale_factor_sigma, 0.5 * std::sqrt(cov(0, 0) + cov(1, 1) + 2.0 * cov(0, 1)),
              1e-15);
  EXPECT_NEAR(*c.asymmetry_sigma_ppm,
              std::sqrt(cov(0, 0) + cov(1, 1) - 2.0 * cov(0, 1)) / c.scale_factor * 1e6, 1e-9);
  EXPECT_NEAR(*c.scale_factor_positive_sigma, std::sqrt(cov(0, 0)), 1e-15);
  // The single slope's residuals (the asymmetry) are far above the noise: its own sigma stays.
  EXPECT_GT(c.single_slope.bias_sigma_deg_h, 5.0 * c.bias_sigma_deg_h);
}

// Coverage: over many noise realisations of the ladder (10 dwells, 7 degrees of
// freedom), the truth lies outside 3 stated sigmas in well under 1 % of the runs. With the
// residual-scaled sigmas alone it did in ~2 % (Student's t with 7 dof), for each figure.
TEST(Calibration, ThreeStatedSigmasCoverTheTruthOnTheLaddersFewDwells) {
  std::mt19937_64 rng(952);
  std::normal_distribution<double> g(0.0, 1.0);
  const double se_rest = 3.0e-4, se_rate = 5.3e-4;  // deg/s, the mock e2e ladder's
  constexpr int kTrials = 2000;
  int out_sf = 0, out_asym = 0, out_bias = 0;
  for (int trial = 0; trial < kTrials; ++trial) {
    std::vector<an::RateSegment> segs;
    for (const double w : kLadder) {
      const double se = w == 0.0 ? se_rest : se_rate;
      const double exact = (w >= 0 ? 1.00065 : 1.00035) * w + 10.0 / 3600.0;
      segs.push_back({w, exact + se * g(rng), 1000, 10.0, se, {}});
    }
    const auto c = an::calibrate(segs);
    out_sf += std::abs(c.scale_factor - 1.0005) > 3.0 * c.scale_factor_sigma ? 1 : 0;
    out_asym += std::abs(*c.asymmetry_ppm - 300e-6 / 1.0005 * 1e6) > 3.0 * *c.asymmetry_sigma_ppm
                    ? 1
                    : 0;
    out_bias += std::abs(c.bias_deg_h - 10.0) > 3.0 * c.bias_sigma_deg_h ? 1 : 0;
  }
  EXPECT_LT(out_sf, kTrials / 100) << "scale factor";
  EXPECT_LT(out_asym, kTrials / 100) << "asymmetry";
  EXPECT_LT(out_bias, kTrials / 100) << "bias";
}

TEST(Calibration, NonlinearityAloneIsTheModelsResidualsAndLeavesTheBiasAlone) {
  Truth truth;
  truth.nl_ppm = 400.0;  // the mock's form: SF error linear in |w|, 400 ppm at 100 deg/s
  const auto rec = ladder(truth, 17);
  const auto c = an::calibrate(rec.noisy);
  EXPECT_EQ(c.model, an::CalibrationModel::ieee952_two_slope);
  expect_truth_within_uncertainty(c, rec, false);
  // An odd nonlinearity on a symmetric ladder: no asymmetry, no bias error.
  EXPECT_NEAR(*c.asymmetry_ppm, 0.0, 3.0 * *c.asymmetry_sigma_ppm);
  EXPECT_NEAR(c.bias_deg_h, 10.0, 3.0 * c.bias_sigma_deg_h);
  EXPECT_GT(c.nonlinearity_max_ppm_fs, 10.0 * *c.nonlinearity_noise_ppm_fs);  // well above noise
}

TEST(Calibration, TemperatureAloneTheModelTakesItsTermAndTheUncertaintyStaysTheNoises) {
  Truth truth;
  truth.tc_deg_h_per_c = 2.0;  // 20 deg/h over the 10 degC warm-up
  truth.rise_c = 10.0;
  truth.tau_s = 150.0;
  const auto rec = ladder(truth, 18);
  const auto c = an::calibrate(rec.noisy);
  EXPECT_EQ(c.model, an::CalibrationModel::ieee952_two_slope_temperature);
  EXPECT_TRUE(c.temperature_term_used);
  expect_truth_within_uncertainty(c, rec, true);
  ASSERT_TRUE(c.temperature_ref_c);
  EXPECT_NEAR(c.bias_deg_h, 10.0 + 2.0 * (*c.temperature_ref_c - 25.0), 3.0 * c.bias_sigma_deg_h);
  EXPECT_NEAR(*c.temperature_coefficient_deg_h_per_c, 2.0,
              3.0 * *c.temperature_coefficient_sigma_deg_h_per_c);
  // The same dwells without their temperatures: the bias drift goes into the residuals, which
  // inflates every sigma; that is what the temperature term avoids.
  const auto blind = an::calibrate(ladder(truth, 18, false).noisy);
  EXPECT_EQ(blind.model, an::CalibrationModel::ieee952_two_slope);
  EXPECT_GT(blind.bias_sigma_deg_h, 5.0 * c.bias_sigma_deg_h);
  EXPECT_GT(blind.nonlinearity_max_ppm_fs, 5.0 * c.nonlinearity_max_ppm_fs);
}

TEST(Calibration, AnInsignificantTemperatureTermIsLeftOut) {
  Truth truth;
  truth.rise_c = 5.0;  // the temperature moves, the bias does not depend on it
  const auto rec = ladder(truth, 19);
  const auto c = an::calibrate(rec.noisy);
  EXPECT_EQ(c.model, an::CalibrationModel::ieee952_two_slope);
  EXPECT_FALSE(c.temperature_term_used);
  ASSERT_TRUE(c.temperature_coefficient_deg_h_per_c);  // fitted, and reported, but not used
  EXPECT_LT(std::abs(*c.temperature_coefficient_deg_h_per_c),
            3.0 * *c.temperature_coefficient_sigma_deg_h_per_c);
  expect_truth_within_uncertainty(c, rec, false);
}

TEST(Calibration, AsymmetryNonlinearityAndTemperatureTogether) {
  Truth truth;
  truth.asym_ppm = 300.0;
  truth.nl_ppm = 400.0;
  truth.tc_deg_h_per_c = 2.0;
  truth.rise_c = 10.0;
  truth.tau_s = 150.0;
  const auto rec = ladder(truth, 20);
  const auto c = an::calibrate(rec.noisy);
  EXPECT_EQ(c.model, an::CalibrationModel::ieee952_two_slope_temperature);
  expect_truth_within_uncertainty(c, rec, true);
  EXPECT_NEAR(*c.asymmetry_ppm, 300.0 / 1.0005, 3.0 * *c.asymmetry_sigma_ppm);
  EXPECT_NEAR(c.bias_deg_h, 10.0 + 2.0 * (*c.temperature_ref_c - 25.0), 3.0 * c.bias_sigma_deg_h);
}

TEST(Calibration, RecoversAKnownCubicNonlinearity) {
  // Output = SF w + b + c w^3. With a symmetric rate set the least-squares slopes absorb
  // c sum(w^4)/sum(w^2) and the residuals are c (w^3 - w sum(w^4)/sum(w^2)), exactly.
  constexpr double kCubic = 2e-8;  // deg/s per (deg/s)^3
  double s2 = 0, s4 = 0;
  for (const double w : kRates) {
    s2 += w * w;
    s4 += w * w * w * w;
  }
  double true_max = 0;
  for (const double w : kRates)
    true_max = std::max(true_max, std::abs(kCubic * (w * w * w - w * s4 / s2)));
  const double fs_out = (kSf + kCubic * s4 / s2) * 200.0;
  const double true_max_ppm = true_max / fs_out * 1e6;
  ASSERT_GT(true_max_ppm, 100.0);  // well above the noise floor (~1 ppm)

  std::mt19937_64 rng(5);
  std::vector<an::RateSegment> segs;
  for (const double w : kRates) segs.push_back(segment(w, kSf * w + kCubic * w * w * w, rng));
  const auto c = an::calibrate(segs);
  ASSERT_TRUE(c.nonlinearity_noise_ppm_fs);
  EXPECT_LT(*c.nonlinearity_noise_ppm_fs, 2.0);
  EXPECT_NEAR(c.nonlinearity_max_ppm_fs, true_max_ppm, 3.0 * *c.nonlinearity_noise_ppm_fs);
  EXPECT_NEAR(c.scale_factor, kSf + kCubic * s4 / s2, 3.0 * c.scale_factor_sigma);
  ASSERT_TRUE(c.nonlinearity_max_ppm_input);
  EXPECT_GT(*c.nonlinearity_max_ppm_input, c.nonlinearity_max_ppm_fs);  // small rates, big share
  // Odd: the single slope sees the same residuals.
  EXPECT_NEAR(c.single_slope.nonlinearity_max_ppm_fs, c.nonlinearity_max_ppm_fs, 0.1);
}

TEST(Calibration, LinearGyroShowsOnlyNoiseLevelNonlinearity) {
  std::mt19937_64 rng(9);
  std::vector<an::RateSegment> segs;
  for (const double w : kRates) segs.push_back(segment(w, kSf * w, rng));
  const auto c = an::calibrate(segs);
  ASSERT_TRUE(c.nonlinearity_noise_ppm_fs);
  EXPECT_LT(c.nonlinearity_max_ppm_fs, 4.0 * *c.nonlinearity_noise_ppm_fs);
  ASSERT_TRUE(c.asymmetry_ppm);
  EXPECT_NEAR(*c.asymmetry_ppm, 0.0, 3.0 * *c.asymmetry_sigma_ppm);
}

TEST(Calibration, OneSignOfRateFallsBackToTheSingleSlopeAndSaysSo) {
  std::mt19937_64 rng(10);
  std::vector<an::RateSegment> segs;
  for (const double w : {0.0, 10.0, 20.0, 50.0, 100.0})
    segs.push_back(segment(w, kSf * w + kBiasDegH / 3600.0, rng));
  const auto c = an::calibrate(segs);
  EXPECT_EQ(c.model, an::CalibrationModel::single_slope);
  EXPECT_FALSE(c.asymmetry_ppm);
  EXPECT_FALSE(c.scale_factor_positive);
  EXPECT_EQ(c.scale_factor, c.single_slope.scale_factor);
  EXPECT_EQ(c.bias_deg_h, c.single_slope.bias_deg_h);
  EXPECT_NEAR(c.scale_factor, kSf, 3.0 * c.scale_factor_sigma);
  // + and - but only two distinct rates: the two slopes and the bias are not determined.
  const std::vector<an::RateSegment> two{{10, 10, 1, 1, {}, {}},
                                         {-10, -10, 1, 1, {}, {}},
                                         {10, 10.001, 1, 1, {}, {}},
                                         {-10, -10.001, 1, 1, {}, {}}};
  EXPECT_EQ(an::calibrate(two).model, an::CalibrationModel::single_slope);
}

TEST(Calibration, RejectsTooFewOrDegenerateSegments) {
  const std::vector<an::RateSegment> two{{1, 1, 1, 1, {}, {}}, {2, 2, 1, 1, {}, {}}};
  EXPECT_THROW((void)an::calibrate(two), std::invalid_argument);
  const std::vector<an::RateSegment> same{
      {1, 1, 1, 1, {}, {}}, {1, 1.1, 1, 1, {}, {}}, {1, 1, 1, 1, {}, {}}};
  EXPECT_THROW((void)an::calibrate(same), std::invalid_argument);
}

// The one rule for the dwell means of CSV records and stored runs.
TEST(DwellStatistics, SettleByTimeNonFiniteLeftOutAndCounted) {
  std::vector<double> t, r, temp;
  for (int i = 0; i < 500; ++i) {
    t.push_back(10.0 + i * 0.01);
    r.push_back(i < 100 ? 5.0 : 1.0 + (i % 2 ? 0.1 : -0.1));  // the first 1 s: settling
    temp.push_back(i == 300 ? std::nan("") : 30.0);
  }
  r[250] = std::nan("");
  r[251] = INFINITY;
  const auto d = an::dwell_statistics(t, r, temp, 10.0, 1.0);
  ASSERT_TRUE(d.rejected.empty());
  EXPECT_EQ(d.first, 100u);  // t = 11.00 is the first sample at least 1 s after the start
  EXPECT_EQ(d.end, 500u);
  EXPECT_EQ(d.n, 398u);
  EXPECT_EQ(d.non_finite, 2u);
  EXPECT_NEAR(d.mean_dps, 1.0, 1e-12);  // 398 samples, alternating +-0.1
  EXPECT_NEAR(d.sd_dps, 0.1 * std::sqrt(398.0 / 397.0), 1e-12);
  EXPECT_NEAR(d.mean_sigma_dps, d.sd_dps / std::sqrt(398.0), 1e-15);
  EXPECT_NEAR(d.dwell_s, 4.0, 1e-9);  // 400 samples at 100 Hz
  ASSERT_TRUE(d.temperature_c);
  EXPECT_DOUBLE_EQ(*d.temperature_c, 30.0);
  // Too few samples after the settle, or none finite: rejected with the reason.
  EXPECT_FALSE(an::dwell_statistics(t, r, {}, 10.0, 4.995).rejected.empty());
  const std::vector<double> nan2{std::nan(""), std::nan(""), 1.0}, t3{0.0, 0.1, 0.2};
  EXPECT_EQ(an::dwell_statistics(t3, nan2, {}, 0.0, 0.0).rejected,
            "fewer than 2 finite samples after the settle time");
  EXPECT_THROW((void)an::dwell_statistics(t3, r, {}, 0.0, 0.0), std::invalid_argument);
}

TEST(BiasStability, SigmaOfTauAveragesOfWhiteNoise) {
  // White noise of sigma per sample: tau-averages have sigma / sqrt(tau fs).
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g(0.0, 0.01);
  std::vector<double> a(200000), b(100000);
  for (auto& v : a) v = g(rng);
  for (auto& v : b) v = 1e-3 + g(rng);  // the same bias; a second stretch
  const std::span<const double> parts[] = {a, b};
  const auto s = an::bias_stability_deg_h(parts, 100.0, 10.0);
  ASSERT_TRUE(s);
  // 300 averages: the sample sigma is good to ~4 %; the 1e-3 offset between stretches adds
  // sqrt(2/9) * 1e-3 ~ 4.7e-4 deg/s in quadrature.
  const double expected = std::hypot(0.01 / std::sqrt(1000.0), 1e-3 * std::sqrt(2.0) / 3.0) * 3600;
  EXPECT_NEAR(*s / expected, 1.0, 0.12);
  const std::span<const double> short_part[] = {std::span<const double>(a).first(1500)};
  EXPECT_FALSE(an::bias_stability_deg_h(short_part, 100.0, 10.0));
}

TEST(Repeatability, SpreadOfRuns) {
  std::vector<an::CalibrationResult> runs(3);
  runs[0].scale_factor = 1.0001;
  runs[1].scale_factor = 1.0002;
  runs[2].scale_factor = 1.0003;
  runs[0].bias_deg_h = 0.1;
  runs[1].bias_deg_h = 0.2;
  runs[2].bias_deg_h = 0.6;
  const auto r = an::repeatability(runs);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->runs, 3u);
  EXPECT_NEAR(r->scale_factor_sigma_ppm, 1e-4 / 1.0002 * 1e6, 1e-6);
  EXPECT_NEAR(r->bias_sigma_deg_h, std::sqrt(((0.1 - 0.3) * (0.1 - 0.3) + 0.01 + 0.09) / 2), 1e-12);
  EXPECT_FALSE(an::repeatability(std::span(runs).first(1)));
}
