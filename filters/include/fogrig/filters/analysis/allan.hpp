#pragma once
/// Allan deviation of rate samples (docs/algorithms.md §9; IEEE Std 952-1997 Annex C; NIST SP 1065
/// "Handbook of Frequency Stability Analysis", Riley 2008, §5.2 and §5.3).
///
/// A gyro's rate samples play the part of NIST's fractional-frequency data y, their integral (the
/// angle) the part of the phase x. Every estimator here works on the integrated angle, so each
/// cluster size costs O(n), whatever its length.
///
/// Numbers in, numbers out: the sample rate is explicit, no I/O, no global state; every function
/// is reentrant and may run on any thread. Invalid arguments give an empty result or throw
/// std::invalid_argument, as documented per function.
#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace fogrig::filters::analysis {

/// Which Allan-type variance (NIST SP 1065 §5.2.2, §5.2.4, §5.2.5).
enum class AllanKind {
  overlapping,      ///< overlapping Allan deviation (stride 1): the usual gyro ADEV
  non_overlapping,  ///< the original Allan deviation (stride m)
  modified,         ///< modified Allan deviation (phase averaged over m before differencing)
};

/// Power-law noise of the rate samples, S(f) ~ f^alpha; the value is alpha. Gyro names in
/// brackets (IEEE Std 952 Annex C): the rate samples are the "frequency".
enum class PowerLawNoise : int {
  white_pm = 2,         ///< white phase [angle white noise, quantization Q]; ADEV slope -1
  flicker_pm = 1,       ///< flicker phase; ADEV slope -1 (log-corrected)
  white_fm = 0,         ///< white frequency [angle random walk N]; ADEV slope -1/2
  flicker_fm = -1,      ///< flicker frequency [bias instability B]; ADEV flat
  random_walk_fm = -2,  ///< random-walk frequency [rate random walk K]; ADEV slope +1/2
};

/// Short name of a noise type: "WPM", "FPM", "WFM", "FFM", "RWFM".
[[nodiscard]] const char* noise_name(PowerLawNoise noise) noexcept;

/// One point of an Allan deviation curve.
struct AllanPoint {
  std::size_t m = 0;      ///< cluster size (tau = m / fs)
  double tau_s = 0.0;     ///< averaging time [s]
  double adev = 0.0;      ///< the deviation, in the units of the rate samples
  std::size_t terms = 0;  ///< number of (second-difference) terms averaged
  double edf = 0.0;       ///< equivalent chi-squared degrees of freedom of adev^2
  double adev_lo = 0.0;   ///< lower confidence bound of adev (AllanOptions::confidence)
  double adev_hi = 0.0;   ///< upper confidence bound of adev
  PowerLawNoise noise = PowerLawNoise::white_fm;  ///< noise type the edf was computed for
  bool noise_from_acf = false;  ///< noise found by lag-1 autocorrelation (else forced or the
                                ///< conservative choice, see allan_deviation())
};

/// Options of allan_deviation().
struct AllanOptions {
  AllanKind kind = AllanKind::overlapping;
  /// Two-sided confidence level of [adev_lo, adev_hi], in (0, 1). Default: 1 sigma (68.27 %).
  double confidence = 0.6826894921370859;
  /// Noise type for the edf of every point. Empty: identified per point, see allan_deviation().
  std::optional<PowerLawNoise> noise;
};

/// Allan deviation of `rate` (any unit, deg/s typically) sampled at `fs_hz` [Hz], at the given
/// cluster sizes, with a confidence interval per point.
///
/// Estimators (N = n + 1 angle points theta_j = tau0 * sum_{k<j} rate_k, tau = m tau0):
/// - overlapping: sum over j of (theta_{j+2m} - 2 theta_{j+m} + theta_j)^2, N - 2m terms,
///   m in [1, (n-1)/2];
/// - non_overlapping: the same at j = 0, m, 2m, ..., floor(n/m) - 1 terms, m in [1, n/2];
/// - modified: the second differences are first averaged over m consecutive j, N - 3m + 1 terms,
///   m in [1, (n+1)/3].
/// Cluster sizes outside the range are skipped. The mean rate is removed before integrating
/// (the deviations do not depend on it) so that long records keep full precision.
///
/// Confidence intervals: adev^2 * edf / sigma^2 is taken as chi-squared with `edf` degrees of
/// freedom (NIST SP 1065 §5.3.2), with edf from the simple formulas of SP 1065 Table 5 (see
/// edf_simple()). The noise type per point, unless forced: the lag-1 autocorrelation method of
/// SP 1065 §5.6 (Riley and Greenhall 2004) on the rate averaged over m (when at least 32 such
/// averages exist); with fewer, the noise type whose edf is smallest (a conservative interval).
///
/// Returns an empty vector when n < 3 or fs_hz <= 0. Throws std::invalid_argument when
/// options.confidence is not in (0, 1) or a sample is NaN or infinite (naming its index).
[[nodiscard]] std::vector<AllanPoint> allan_deviation(std::span<const double> rate, double fs_hz,
                                                      std::span<const std::size_t> cluster_sizes,
                                                      const AllanOptions& options = {});

/// Allan deviation of a record in stretches: contiguous pieces of one signal separated by gaps
/// (frames lost, missing values), whose samples are not evenly spaced across the gap. Nothing is
/// interpolated and no difference spans two stretches: per cluster size m, each stretch long
/// enough for it gives its own sum of squared differences (allan_deviation() on the stretch, its
/// own mean removed), and the variance is the sum of those sums over the total number of terms
/// (AVAR = sum_i AVAR_i terms_i / sum_i terms_i): the same estimator as one stretch, only without
/// the terms that would straddle a gap. Concatenating the stretches instead would put a
/// false step (the rate change over the gap) into every cluster that straddles it.
/// Per point: `terms` the total; `edf` the sum of the stretches' edfs (disjoint stretches give
/// independent estimates; chi-squared degrees of freedom add); `noise` (and noise_from_acf)
/// those of the stretch with the most terms at that m. Cluster sizes no stretch supports are
/// skipped. One stretch: exactly allan_deviation(). Throws as allan_deviation().
[[nodiscard]] std::vector<AllanPoint> allan_deviation_pooled(
    std::span<const std::span<const double>> stretches, double fs_hz,
    std::span<const std::size_t> cluster_sizes, const AllanOptions& options = {});

/// Overlapping Allan deviation at the given cluster sizes (allan_deviation() with the default
/// options). Cluster sizes outside [1, (n-1)/2] are skipped.
[[nodiscard]] std::vector<AllanPoint> overlapping_adev(std::span<const double> rate, double fs_hz,
                                                       std::span<const std::size_t> cluster_sizes);

/// Largest usable cluster size of `kind` for n rate samples (0 when none).
[[nodiscard]] std::size_t max_cluster_size(std::size_t n, AllanKind kind) noexcept;

/// Cluster sizes 1, 2, 4, ... up to (n-1)/2 (the "octave" tau set).
[[nodiscard]] std::vector<std::size_t> octave_cluster_sizes(std::size_t n);

/// Cluster sizes 1, 2, 4, 10, 20, 40, 100, ... up to (n-1)/2 (the "decade" tau set of Stable32).
[[nodiscard]] std::vector<std::size_t> decade_cluster_sizes(std::size_t n);

/// K log-spaced cluster sizes from 1 to (n-1)/2, rounded and made unique (so possibly fewer
/// than K when the range is short). K >= 2, or empty.
[[nodiscard]] std::vector<std::size_t> log_cluster_sizes(std::size_t n, std::size_t k);

/// Parses a tau-set spec for n samples at fs_hz: "octave", "decade", "log:K", or a
/// comma-separated list of averaging times in seconds (each rounded to a whole number of
/// samples). Throws std::invalid_argument naming the offending item for a malformed spec, a
/// tau that rounds to less than one sample or more than max_cluster_size(n, kind) samples.
[[nodiscard]] std::vector<std::size_t> parse_tau_set(std::string_view spec, std::size_t n,
                                                     double fs_hz,
                                                     AllanKind kind = AllanKind::overlapping);

/// Equivalent degrees of freedom of the overlapping Allan variance at cluster size m from
/// n_phase phase (angle) points, simple approximate formulas of NIST SP 1065 Table 5 (Howe,
/// Allan, Barnes 1981). At least 1. The non-overlapping variance is the m = 1 case of the
/// decimated series: edf_simple(n_phase / m ..., 1, noise), done by allan_deviation().
[[nodiscard]] double edf_simple(std::size_t n_phase, std::size_t m, PowerLawNoise noise) noexcept;

/// Lag-1 autocorrelation noise identification (NIST SP 1065 §5.6; Riley and Greenhall, "Power
/// law noise identification using the lag 1 autocorrelation", 2004) of frequency-type samples
/// `y` (already averaged to the tau of interest), differencing at most twice (the Allan
/// variance's order). Returns the rounded alpha, clamped to [-2, 2], or nullopt for fewer
/// than 32 samples or a constant series.
[[nodiscard]] std::optional<PowerLawNoise> noise_from_lag1_acf(std::span<const double> y);

/// Two-sided confidence interval of a deviation `dev` with `edf` degrees of freedom.
struct DeviationInterval {
  double lo = 0.0;
  double hi = 0.0;
};
/// dev * sqrt(edf / chi2_quantile((1 +- confidence) / 2, edf)) (NIST SP 1065 §5.3.2). Throws
/// std::invalid_argument when confidence is not in (0, 1) or edf <= 0.
[[nodiscard]] DeviationInterval chi2_interval(double dev, double edf, double confidence);

/// Quantile of the chi-squared distribution: x with P(X <= x) = p for X ~ chi2(dof), dof > 0
/// real, p in (0, 1) (Boost.Math, inverse regularized incomplete gamma). Throws
/// std::invalid_argument outside the domain.
[[nodiscard]] double chi2_quantile(double p, double dof);

}  // namespace fogrig::filters::analysis
