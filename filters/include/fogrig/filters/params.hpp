#pragma once
/// Parameters of the seed paper's filters (Yang et al., Sensors 15(10) 26940, 2015) and their
/// detectors, as reconstructed in docs/algorithms.md. One struct for every filter, units in the
/// names: `_dps` deg/s, `_dps2` (deg/s)^2, `_hz` Hz, `_samples` a count of samples. Noise
/// variances are in the data's own units (the paper's Q = 1e-4, R = 0.01 are tuning constants,
/// not measured noise).
///
/// The same parameters can be given as a string key/value map (the experiment plans' TOML tables),
/// see params_from_map(); every key and its default is listed by params_to_map(FilterParams{}).
#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "fogrig/filters/random_weights.hpp"

namespace fogrig::filters {

/// The five filters of the paper and the rig's own (registry names in brackets).
enum class FilterKind {
  ckf,       ///< [ckf] conventional KF, eqs. 22-26 (Joseph form)
  rwe_akfg,  ///< [rwe-akfg] RWE innovation-covariance gain, eqs. 27-32, §5
  dmkf,      ///< [dmkf] AMA-DMKF: Q/R switched by the detector flag, §7
  dmakf,     ///< [dmakf] AMA-RWE-DMAKF: RWE gain when stable, CKF gain in transitions, §7
  dfakf,     ///< [dfakf] AMA-RWE-DFAKF: RWE gain always, RWE P_{k,k-1} in transitions, §8
  cskf,      ///< [cskf] command-scheduled KF: the rig's commands open transition windows, §13
};

/// State-space model (docs/algorithms.md §1).
enum class ModelKind {
  static_ar2,     ///< "static": AR(2) on the mean-removed rate, 2 states
  dynamic_arima,  ///< "dynamic": ARIMA(2,1,0), AR(2) on the differences, 3 states (companion form)
};

/// AR(2) estimator (§1.3).
enum class ArMethod { yule_walker, least_squares };

/// "offline": the paper's frame-based detector (flags of a 4096-sample frame are computed before
/// the frame is filtered; latency up to a frame). "live": a causal detector (§8.4).
enum class Mode { offline, live };

/// The causal detector used in Mode::live (§8.4).
enum class LiveDetector {
  ama_fixed_lag,  ///< "ama-fixed-lag": the AMA with a look-ahead of exactly 5q samples
  chi2,           ///< "chi2": innovation chi-square test, zero output latency
};

/// DFAKF update at flagged samples (§8.2).
enum class DfakfTransitionMode {
  literal,            ///< "literal": eqs. 32 + 46 as printed (stalls after steps; kept for studies)
  eq46_eq31_gain,     ///< "eq46-eq31-gain": literal eq. 46 with the frozen-R-hat eq. 31 gain
  innovation_lifted,  ///< "innovation-lifted" (default): H^T V in eq. 46, frozen-R-hat gain
};

/// How InnovationLifted maps V into state space (§8.2, change 1).
enum class LiftKind {
  plain,              ///< "plain": H^T V
  correlation_aware,  ///< "correlation-aware": P H^T (H P H^T)^-1 V
};

/// Eq. 30 window content (§5).
enum class InnovationWindow {
  including_current,  ///< "including-current": V_k ... V_{k-N+1}
  past_only,          ///< "past-only": V_{k-1} ... V_{k-N}
};

/// Eq. 44-45 centring (§6).
enum class RweCentring {
  window_mean,    ///< "window-mean": the plain window means
  weighted_mean,  ///< "weighted-mean": sum v_i (.) with the same weights
};

/// Eqs. 5-6 (§3).
enum class AmaEdgeRule {
  edge_preserving,  ///< "edge-preserving" (default): shrink the half-window facing the edge
  literal,          ///< "literal": the printed sign rule
};

/// Threshold source of the fixed-lag AMA (§8.4 a.3).
enum class AmaLiveThreshold {
  unflagged_mean,  ///< "unflagged-mean": max(ln20 * mean of unflagged s^2, floor), previous block
  median_floor,    ///< "median-floor": c_floor * median s^2 of the previous block
};

/// What the fixed-lag AMA does before its first complete block (§8.4 a.3).
enum class AmaFirstBlock {
  samples_so_far,  ///< "so-far": threshold from the s^2 computed so far (every 64 samples)
  none,            ///< "none": flag nothing in the first block
};

/// Scale of eq. 30 (§5, `innovation_weight_scale` in {1, N}).
enum class InnovationWeightScale { one, window };

/// AMA discontinuity detector (eqs. 1-9, §3).
struct AmaParams {
  std::size_t half_window_samples = 0;  ///< q of eq. 1 [samples], >= 2; 0 = round(0.1 s * fs)
  std::size_t frame_samples = 4096;     ///< frame length N' (offline) / live block [samples]
  std::size_t iterations = 3;           ///< passes of steps 1-3 (n)
  AmaEdgeRule edge_rule = AmaEdgeRule::edge_preserving;
  double c_floor = 100.0;     ///< false-alarm floor c_floor * median(s^2); 0 = floor off
  bool frame_margin = false;  ///< offline: process frames with 5q+6 samples of overlap
  AmaLiveThreshold live_threshold = AmaLiveThreshold::unflagged_mean;
  AmaFirstBlock first_block = AmaFirstBlock::samples_so_far;
  /// Study/test option: a fixed threshold lambda [(deg/s)^2] instead of the frame statistics
  /// (0 = off).
  double threshold_override_dps2 = 0.0;
  /// Study/test option: a fixed eq. 7 normaliser max D [deg/s] (0 = off: frame max offline,
  /// causal-buffer max live).
  double normaliser_override_dps = 0.0;
};

/// Innovation chi-square detector (§8.4 b).
struct Chi2Params {
  double alpha = 1e-3;             ///< false-alarm probability per test
  std::size_t window_samples = 1;  ///< M: sum of the last M normalised squared innovations
  std::size_t hold_samples = 0;    ///< flag held after the last exceedance; 0 = the RWE window N
};

/// The command-scheduled KF (docs/algorithms.md §13, docs/replication.md "cskf"). Its model is the
/// dynamic one; N is rwe_window_samples (25), P_0 is p0_dps2, R-hat starts at
/// var(diff(z) over the AR fit stretch) / 2 (measurement_noise_dps2 with supplied coefficients).
struct CskfParams {
  double timing_s = 0.05;  ///< d: timing uncertainty of a hint [s]; the window opens d early
  double margin_s = 0.1;   ///< m: margin after the ramp's planned end [s]
  /// a for hints that carry no acceleration (`fogrig filter`'s commanded column) [deg/s^2]
  double accel_dps2 = 100.0;
  /// k_s at 100 Hz: steady P- = Phi P Phi^T + k_s R-hat Gamma Gamma^T, k_s = this (100 Hz / fs)^2
  double ks_100hz = 1e-5;
  double hint_inflation = 19.0;          ///< hinted: P~_11 += this R-hat (first gain >= 0.95)
  std::size_t r_adapt_samples = 4096;    ///< R-hat's update divisor
  std::size_t startup_samples = 50;      ///< transition updates for the first samples
  std::size_t alarm_hold_samples = 25;   ///< transition updates after a fallback alarm
  bool fallback = true;                  ///< the chi-square fallback detector (study: false)
  double alarm_alpha = 1e-6;             ///< its false-alarm probability per test
  std::size_t alarm_short_samples = 10;  ///< its two windows of normalised squared innovations
  std::size_t alarm_long_samples = 100;
};

/// Every parameter of every filter; each filter reads the ones it uses (see params_to_map for the
/// key names). Defaults are the paper's values or docs/algorithms.md's reconstruction defaults.
struct FilterParams {
  ModelKind model = ModelKind::dynamic_arima;
  double fs_hz = 100.0;  ///< sample rate: sets the AMA q default and the dt plausibility check

  // AR(2) model (§1). Fitted on the first ar_fit_samples values (samples for the static model,
  // differences for the dynamic one, i.e. ar_fit_samples + 1 samples), unless both coefficients
  // are supplied, in which case nothing is buffered.
  std::size_t ar_fit_samples = 6000;
  ArMethod ar_method = ArMethod::yule_walker;
  std::optional<double> ar_a1;  ///< supplied a1 (with ar_a2)
  std::optional<double> ar_a2;  ///< supplied a2 (with ar_a1)
  std::optional<double>
      ar_mean_dps;  ///< supplied static mean [deg/s] (default 0 if supplied model)

  // Kalman filter (§2).
  double q_process_dps2 = 1e-4;      ///< Q: process noise variance [(deg/s)^2 per sample]
  double r_measurement_dps2 = 1e-2;  ///< R: measurement noise variance [(deg/s)^2]
  double p0_dps2 = 1.0;              ///< P_0 = p0 * I [(deg/s)^2]

  // Random weighting estimation (§4-6).
  std::size_t rwe_window_samples = 25;  ///< N
  std::uint64_t seed = 1;               ///< mt19937_64 seed of this filter's weight stream
  bool deterministic_weights = false;   ///< v_i = 1/N instead of Dirichlet draws (tests)
  /// How the Exp(1) variates behind the weights are drawn (random_weights.hpp): "ziggurat"
  /// (default, fast) or "inverse-cdf" (docs/algorithms.md §4's -log1p(-U), ~2x slower filters).
  WeightSampler weight_sampler = WeightSampler::ziggurat;
  InnovationWeightScale innovation_weight_scale = InnovationWeightScale::one;
  InnovationWindow innovation_window = InnovationWindow::including_current;
  RweCentring rwe_centring = RweCentring::window_mean;
  double r_min_fraction = 1e-4;  ///< safeguard R_min = r_min_fraction * R (§5)

  // Dual mode (§7): Q = q_process_dps2 (the paper's k1*R) when stable, Q = k2*R in transitions.
  double dm_q_over_r_transition = 0.1;  ///< k2

  // DFAKF (§8).
  DfakfTransitionMode transition_mode = DfakfTransitionMode::innovation_lifted;
  LiftKind lift = LiftKind::plain;

  // Command-scheduled KF (§13).
  CskfParams cskf;

  // Detector.
  Mode mode = Mode::offline;
  LiveDetector live_detector = LiveDetector::ama_fixed_lag;
  AmaParams ama;
  Chi2Params chi2;
};

/// A bad parameter: names the key (as in the key/value map) and says what is wrong.
class ParamError : public std::invalid_argument {
 public:
  ParamError(std::string key, const std::string& message);
  [[nodiscard]] const std::string& key() const noexcept { return key_; }

 private:
  std::string key_;
};

/// Sets the parameters named in `kv` on top of `base`. Values are strings as written in a TOML
/// plan or on a command line ("10", "1e-4", "true", "innovation-lifted"). Throws ParamError naming
/// the first unknown key or unparsable value; the result is also validate()d.
[[nodiscard]] FilterParams params_from_map(const std::map<std::string, std::string>& kv,
                                           FilterParams base = {});

/// Every key with its value, in a fixed order (keys of unset optionals are omitted). Round-trips
/// through params_from_map.
[[nodiscard]] std::vector<std::pair<std::string, std::string>> params_to_map(const FilterParams& p);

/// Throws ParamError (naming the key) for out-of-range values.
void validate(const FilterParams& p);

/// The AMA half-window actually used: half_window_samples, or round(0.1 s * fs) if that is 0.
[[nodiscard]] std::size_t resolved_ama_q(const FilterParams& p);

}  // namespace fogrig::filters
