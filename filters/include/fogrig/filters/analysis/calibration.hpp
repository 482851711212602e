#pragma once
/// Gyro rate-test calibration after IEEE Std 952-1997 (rate transfer test; docs/analysis.md,
/// "Calibration"): the dwell statistics every input shares, the rate-test model fitted by least
/// squares over the dwell means, nonlinearity as that model's residuals, bias with Earth's rate
/// removed (docs/protocols.md §3), bias stability and repeatability.
///
/// The model (IEEE Std 952's rate-test model with separate scale factors for positive and
/// negative input rates, `ieee952-two-slope`):
///
///   mean output = K+ * max(w, 0) + K- * min(w, 0) + B0 [+ Kt * (T - T_ref)] + residual
///
/// w the commanded rate about the input axis, B0 = bias + K * Earth's rate along the axis, T the
/// dwell's mean gyro temperature (the temperature term is part of the model only when the dwells'
/// temperatures vary and its coefficient is significant, `ieee952-two-slope-temperature`).
/// The scale factor is K = (K+ + K-) / 2, the asymmetry (K+ - K-) / K, the bias the intercept
/// B0 - K * Earth (at T_ref with the temperature term), the nonlinearity the residuals. The
/// plain straight line (`single-slope`: output = K w + B0) stays available beside it: its
/// intercept absorbs an asymmetry (intercept = bias + asym/2 * mean |w| on a symmetric ladder)
/// and its residuals carry it as "nonlinearity".
///
/// Pure functions, any thread. Units: deg/s for rates in, deg/h for biases out, ppm for
/// scale-factor errors, degC. Invalid input throws std::invalid_argument naming what is wrong.
#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "fogrig/filters/analysis/earth_rate.hpp"

namespace fogrig::filters::analysis {

// ---- dwell statistics ---------------------------------------------------------------------

/// What dwell_statistics() makes of the samples of one constant-rate dwell.
struct DwellStatistics {
  std::size_t first = 0;       ///< index of the first sample after the settle time
  std::size_t end = 0;         ///< one past the last sample (the span's size)
  std::size_t n = 0;           ///< finite rate samples averaged (from first to end)
  std::size_t non_finite = 0;  ///< NaN/inf rate samples left out (from first to end)
  double mean_dps = 0.0;
  double sd_dps = 0.0;          ///< sample standard deviation of the finite samples
  double mean_sigma_dps = 0.0;  ///< sd / sqrt(n): the white-noise standard error of the mean
  double dwell_s = 0.0;         ///< averaging time: (t_last - t_first) * m / (m - 1), m samples
  std::optional<double> temperature_c;  ///< mean of the finite temperatures, if any
  /// Why the dwell cannot be used ("" when it can): fewer than 2 (finite) samples after the
  /// settle time.
  std::string rejected;
};

/// The one rule for the dwell means of every calibration input (CSV records and stored runs):
/// the samples whose time is less than `settle_s` after `t_start_s` are left out, and so are
/// non-finite rates (counted); the rest give the mean, the sample standard deviation and the
/// standard error sd / sqrt(n). `t_s` are the samples' times (a CSV's `t`, a stored run's device
/// time), rising; `temperature_c` is empty or as long as the rates (NaN = unknown).
/// Throws std::invalid_argument when the spans' lengths differ.
[[nodiscard]] DwellStatistics dwell_statistics(std::span<const double> t_s,
                                               std::span<const double> rate_dps,
                                               std::span<const double> temperature_c,
                                               double t_start_s, double settle_s);

// ---- the rate-test fit --------------------------------------------------------------------

/// One constant-rate segment of a rate test.
struct RateSegment {
  double commanded_dps = 0.0;  ///< table rate about the input axis
  double mean_dps = 0.0;       ///< mean gyro output over the dwell (settling excluded)
  std::size_t n = 0;           ///< samples averaged
  double dwell_s = 0.0;        ///< averaging time
  /// Standard error of mean_dps [deg/s], if known (sample std / sqrt(n)): the noise floor of
  /// the nonlinearity and of the uncertainties (RateFit), not a weight of the fit.
  std::optional<double> mean_sigma_dps;
  /// Mean gyro temperature over the dwell [degC], if known: the temperature term of the model.
  std::optional<double> temperature_c;
};

/// Options of calibrate().
struct CalibrationOptions {
  std::optional<EarthRateSetup> earth;  ///< empty: Earth's rate not removed from the bias
  double full_scale_dps = 0.0;          ///< 0: the largest |commanded| of the segments
  /// The temperature term is kept when |Kt| >= this many standard errors (and the dwells'
  /// temperatures span at least min_temperature_span_c). The standard error of this test is the
  /// one the dwells' own noise gives (their mean_sigma_dps propagated through the fit; the
  /// residual-scaled one if a segment has none): a nonlinearity in the residuals must not hide
  /// a temperature drift, which only the zero-rate dwells tell from an asymmetry.
  double temperature_significance = 3.0;
  double min_temperature_span_c = 0.1;
};

/// Which model gave a result's headline numbers.
enum class CalibrationModel {
  ieee952_two_slope,              ///< K+, K-, bias
  ieee952_two_slope_temperature,  ///< K+, K-, bias at T_ref, temperature coefficient
  single_slope,  ///< K, bias: only when the two-slope model cannot be fitted (no + or - rate,
                 ///< fewer than 3 distinct rates or 4 segments)
};
/// "ieee952-two-slope", "ieee952-two-slope-temperature", "single-slope".
[[nodiscard]] const char* to_string(CalibrationModel m) noexcept;
/// One sentence saying what the model is (for the outputs' `model_description`).
[[nodiscard]] const char* describe(CalibrationModel m) noexcept;

/// The figures of one least-squares fit (either model). Uncertainties are 1 sigma: the larger of
/// the least-squares covariance scaled by the residual variance (so what the model leaves in the
/// residuals, nonlinearity included, widens them) and the covariance the dwells' own standard
/// errors (mean_sigma_dps, when every segment has one) give through the estimator. A rate test
/// has few dwells (7 degrees of freedom on a +-4-rate ladder between two rests): the residual
/// variance alone scatters by ~50 % and would often state less than the noise the dwells carry.
struct RateFit {
  double scale_factor = 0.0;  ///< output per input (dimensionless, e.g. 1.000250)
  double scale_factor_sigma = 0.0;
  double bias_deg_h = 0.0;  ///< bias with Earth's rate removed (if asked) [deg/h]
  double bias_sigma_deg_h = 0.0;
  double residual_sigma_dps = 0.0;  ///< sqrt(sum r^2 / (k - parameters))
  std::size_t dof = 0;              ///< k - parameters
  /// Nonlinearity: the residuals in ppm of full-scale output (|K| * FS) and of each point's own
  /// output K * commanded (zero-rate points excluded): the largest |residual| and the 1-sigma
  /// residual (residual_sigma_dps for full scale, the rms over the nonzero points for "of
  /// input").
  double nonlinearity_max_ppm_fs = 0.0;
  double nonlinearity_1sigma_ppm_fs = 0.0;
  std::optional<double> nonlinearity_max_ppm_input;
  std::optional<double> nonlinearity_1sigma_ppm_input;
  std::vector<double> residual_dps;  ///< per segment, in input order
};

/// Result of calibrate(): the headline numbers come from `model` (the IEEE 952 two-slope model
/// whenever it can be fitted); `single_slope` is the straight line through the same points.
struct CalibrationResult {
  CalibrationModel model = CalibrationModel::single_slope;
  double scale_factor = 0.0;  ///< (K+ + K-) / 2 (the single slope's K if that is the model)
  double scale_factor_sigma = 0.0;
  double bias_deg_h = 0.0;  ///< the model's intercept with Earth's rate removed [deg/h]
  double bias_sigma_deg_h = 0.0;
  double earth_rate_deg_h = 0.0;  ///< Earth's rate along the input axis that was removed
  double full_scale_dps = 0.0;
  double residual_sigma_dps = 0.0;  ///< of the model
  std::size_t dof = 0;
  /// Nonlinearity: the model's residuals, as in RateFit.
  double nonlinearity_max_ppm_fs = 0.0;
  double nonlinearity_1sigma_ppm_fs = 0.0;
  std::optional<double> nonlinearity_max_ppm_input;
  std::optional<double> nonlinearity_1sigma_ppm_input;
  /// Noise floor of the nonlinearity figures: rms of the segments' mean_sigma_dps in ppm of
  /// full scale (empty unless every segment has one). The max of k residuals of pure noise is
  /// ~2 to 3 times it.
  std::optional<double> nonlinearity_noise_ppm_fs;
  std::vector<double> residual_dps;  ///< the model's, per segment, in input order
  /// Asymmetry (K+ - K-) / K in ppm and the two scale factors, with 1-sigma uncertainties;
  /// empty when the model is single-slope.
  std::optional<double> asymmetry_ppm;
  std::optional<double> asymmetry_sigma_ppm;
  std::optional<double> scale_factor_positive;
  std::optional<double> scale_factor_positive_sigma;
  std::optional<double> scale_factor_negative;
  std::optional<double> scale_factor_negative_sigma;
  /// The temperature term: the reference temperature of the bias (the mean of the dwells'
  /// temperatures) whenever every dwell has one, and the coefficient Kt [deg/h per degC] with
  /// its sigma whenever it was fitted; `temperature_term_used` says whether the model kept it.
  std::optional<double> temperature_ref_c;
  std::optional<double> temperature_span_c;  ///< max - min of the dwells' temperatures
  std::optional<double> temperature_coefficient_deg_h_per_c;
  std::optional<double> temperature_coefficient_sigma_deg_h_per_c;
  bool temperature_term_used = false;
  RateFit single_slope;  ///< the straight line output = K w + B0 through the same segments
};

/// Least-squares calibration over the segments (at least three, with at least two distinct
/// commanded rates). Throws std::invalid_argument otherwise.
[[nodiscard]] CalibrationResult calibrate(std::span<const RateSegment> segments,
                                          const CalibrationOptions& options = {});

/// Bias stability: the sample standard deviation [deg/h] of consecutive non-overlapping
/// tau_s-averages of static rate samples [deg/s] at fs_hz. Empty when fewer than two averages
/// fit. Several stretches (e.g. the zero-rate segments of a run) are averaged within each
/// stretch; windows never span two stretches.
[[nodiscard]] std::optional<double> bias_stability_deg_h(
    std::span<const std::span<const double>> stretches_dps, double fs_hz, double tau_s);

/// Run-to-run repeatability: 1-sigma (sample) spread of scale factor [ppm of the mean] and of
/// bias [deg/h] over several calibrations of the same gyro. Empty for fewer than two runs.
struct Repeatability {
  std::size_t runs = 0;
  double scale_factor_mean = 0.0;
  double scale_factor_sigma_ppm = 0.0;
  double bias_mean_deg_h = 0.0;
  double bias_sigma_deg_h = 0.0;
};
[[nodiscard]] std::optional<Repeatability> repeatability(std::span<const CalibrationResult> runs);

}  // namespace fogrig::filters::analysis
