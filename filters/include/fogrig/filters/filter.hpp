#pragma once
/// One interface for the seed paper's five filters (Yang et al., Sensors 15(10) 26940, 2015;
/// docs/algorithms.md) and the command-scheduled cskf (§13), used alike by the rig (live, every
/// gyro sample), `fogrig filter` and the tests. Create one with make_filter() (registry.hpp) from a
/// name and a FilterParams or a key/value map.
///
/// Data flow of one instance, per sample, in index order:
///
///   push(z, dt) --> [AR fit buffer] --> [detector: none | offline frame | fixed-lag | chi2]
///               --> [Kalman filter step (CKF / RWE-AKFG / DMKF / DMAKF / DFAKF / CSKF)] --> outputs
///   hint(), at_rate() --> [cskf's transition windows, by input position] --^
///
/// * AR fit: unless both coefficients are supplied, the first ar_fit_samples samples (+1 for the
///   dynamic model, which fits differences) are buffered; when the fit is done they are filtered
///   in one burst and nothing is lost (startup_samples()). A record shorter than that is fitted on
///   what there is when finish() is called.
/// * Detector latency (latency_samples()): 0 without a detector and for chi2; 5q for the
///   fixed-lag AMA; frame - 1 (+ the 5q+6 margin if on) for the offline frames.
/// * Every output carries the index of the input sample it belongs to (0 = the first push after
///   construction or reset()); indices come out once each, in increasing order.
///
/// Numbers in, numbers out: no clock, no I/O, no allocation per sample in steady state, no
/// exceptions after construction. Not thread-safe: one thread (or strand) per instance.
///
/// Decisions where docs/algorithms.md is silent, ambiguous or (for an implementation) wrong:
///  1. DMKF/DMAKF Q: stable Q = q_process_dps2 (= the paper's k1 R), transition Q = k2 R. Computing
///     k1 R would give 1.0000000000000002e-4, not 1e-4, and break the bit identity of the RWE
///     family on static data (§8.1).
///  2. DMAKF: innovations of flagged (CKF-gain) samples still enter the eq. 30 window: it is the
///     window of the N most recent innovations.
///  3. Warm-up (k < N) and "k > N" for eq. 46 count the samples in the windows, so a missing
///     (NaN) sample, which enters no window, does not count.
///  4. chi2 detector: E[V^2] = H P H^T + R-hat is estimated from the innovations (robust start,
///     then an exponential mean over 1024 samples) instead of the RWE gain's R-hat, which is too
///     noisy with N = 25 (17-20 % of a step record flagged, alpha = 1e-3); see kalman_core.hpp.
///  5. Fixed-lag AMA: "previous complete block plus the current look-ahead" is block-aligned
///     (blocks of N' samples from index 0), for eq. 7 per pass and for the threshold; in the
///     first block the threshold is recomputed every 64 samples, nothing is flagged before 64.
///  6. Offline frame margin: the threshold statistics are the frame core's, eq. 7's max D the
///     extended segment's. Medians of an even count are the mean of the two middle values.
///  7. The AMA needs q >= 2 (D' looks 2 samples ahead; with q = 1 the lag would not be 5q).
///  8. AR fit: "the first 6000 differences" needs 6001 samples (startup_samples()); the mean of
///     the differences is removed for the fit; a record shorter than that is fitted at finish().
///  9. dt does not enter the equations (the models are per sample); it is only checked.
/// 10. A non-finite sample is a missing measurement: prediction only, windows untouched; the
///     AMA sees the last finite value. A numerical failure (non-finite state) resets P to P_0;
///     "P is never reset" (§12 item 21) concerns normal operation.
/// 11. Eq. 30 is formed as sum E_i V_i^2 / sum E_i (one division; the same draw as v_i =
///     E_i / sum E_j, rounded differently). The E_i ~ Exp(1) come from a ziggurat by default
///     (weight_sampler, random_weights.hpp), not §4's -log1p(-U): same distribution, about half the
///     cost of an RWE filter step. glibc dispatches exp/log1p at run time (an FMA build on FMA
///     CPUs; the ziggurat uses them only to build its tables and on ~1 % of draws), so "bit for
///     bit" holds per binary and CPU class, not across all machines.
/// 12. The correlation-aware lift uses the predicted covariance of its own epoch (P-tilde at a
///     flagged sample); the Literal mode keeps the R-hat safeguard (mandatory wherever the RWE
///     gain is used, §5).
/// 13. Defaults: mode offline (the paper), live detector ama-fixed-lag (the paper's detector,
///     flags close to offline; §8.4 recommends chi2 for a device, available as an option), model
///     dynamic.
/// 14. cskf (§13): see kalman_core.hpp (step_cskf) for the choices where §13 is silent: partial
///     windows at the start, the fallback's partial sums after a transition, the order of the
///     gain and the R-hat update. Hints are positions on the input index (CommandHint), so the
///     filter stays clock-free; a window covers input k when begin <= k <= end.
/// Finding, not a choice: offline, a ramp longer than ~1.3 s (Table 3 rows S >= 130 deg/s at
/// 100 deg/s^2) raises the frame mean of s^2 so much that lambda = ln20 mean(s^2) leaves the ends
/// of the ramp unflagged; DFAKF (innovation-lifted) then runs the RWE gain on a ramp and loses
/// track (RMSE_full 0.3-3.5 deg/s). The fixed-lag detector's threshold (previous block) flags
/// the whole ramp and DFAKF stays at 0.012-0.021 deg/s on all 26 rows.
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "fogrig/filters/ar_model.hpp"
#include "fogrig/filters/params.hpp"

namespace fogrig::filters {

/// Sample period type (same as fogrig::Seconds).
using Seconds = std::chrono::duration<double>;

/// Outcome of the measurement update of one sample (STYLE.md 3.7).
enum class UpdateResult : std::uint8_t {
  accepted,           ///< normal update
  gated_out,          ///< non-finite input: prediction only, the value is the prediction
  numerical_failure,  ///< non-finite state after the update: state restored/reinitialised
};

/// The filtered value of one input sample.
struct FilterOutput {
  std::uint64_t sample_index = 0;  ///< index of the input sample this value belongs to
  double value_dps = 0.0;          ///< filtered rate [deg/s]
  bool flag = false;  ///< detector transition flag of that sample (always false without detector)
  UpdateResult result = UpdateResult::accepted;
};

/// Counters since construction or reset().
struct FilterStats {
  std::uint64_t pushed = 0;
  std::uint64_t emitted = 0;
  std::uint64_t flagged = 0;
  std::uint64_t gated_out = 0;
  std::uint64_t numerical_failures = 0;
  /// Samples whose dt differed from 1/fs_hz by more than 25 %. The models are per sample (AR
  /// fitted at the sample rate), so dt does not enter the equations; a known missing sample should
  /// be pushed as NaN (bridged by prediction), not skipped.
  std::uint64_t irregular_dt = 0;
};

/// A commanded change of the rate the gyro senses, for the filters that use the rig's commands
/// (cskf, docs/algorithms.md §13; the others ignore it). Times are positions on the filter's input
/// index, sample k being the k-th push since construction or reset() (fractions allowed), so
/// that the filter needs no clock: the caller maps its time (the rig's device time) onto it.
struct CommandHint {
  double sample = 0.0;          ///< when the command was given (the ramp may start)
  double spread_samples = 0.0;  ///< it was given somewhere in [sample, sample + spread] (>= 0)
  double delta_dps = 0.0;       ///< the commanded change of the input-axis rate (0: ignored)
  double accel_dps2 = 0.0;      ///< its acceleration magnitude; <= 0: the filter's accel_dps2
};

class Filter {
 public:
  virtual ~Filter() = default;
  Filter(const Filter&) = delete;
  Filter& operator=(const Filter&) = delete;

  /// Feeds one raw rate sample [deg/s] (NaN = missing: predicted, UpdateResult::gated_out) and its
  /// period dt. Returns the outputs that became available: usually one (for sample
  /// `pushed - 1 - latency_samples()`), none while the AR fit or the detector fills, many when
  /// the fit completes or an offline frame is done. The span is valid until the next call.
  /// After finish(), push() is ignored until reset().
  [[nodiscard]] virtual std::span<const FilterOutput> push(double z_dps, Seconds dt) = 0;

  /// Ends the record: fits the model on what was buffered if needed and flushes the detector
  /// (truncated windows at the end). Returns the remaining outputs.
  [[nodiscard]] virtual std::span<const FilterOutput> finish() = 0;

  /// Back to the state after construction (same seed: the same outputs again).
  virtual void reset() = 0;

  /// Batch over a complete record: reset(), push every sample with period dt, finish(); one output
  /// per input sample, in index order. Equal to the push loop bit for bit.
  [[nodiscard]] std::vector<FilterOutput> run(std::span<const double> z_dps, Seconds dt);

  /// Same, with the command hints and AT_RATE confirmations (input positions) given after the
  /// reset(), before the first push (what an offline caller knows in advance).
  [[nodiscard]] std::vector<FilterOutput> run(std::span<const double> z_dps, Seconds dt,
                                              std::span<const CommandHint> hints,
                                              std::span<const double> at_rate_samples = {});

  /// True for the filters that use command hints (cskf); the others ignore hint() and at_rate()
  /// and behave exactly as without them.
  [[nodiscard]] virtual bool accepts_hints() const noexcept { return false; }
  /// A commanded rate change. It may come before or after (live: slightly after) the inputs it
  /// covers; inputs already filtered are not revisited. Cleared by reset().
  virtual void hint(const CommandHint& /*hint*/) {}
  /// The table confirmed AT_RATE at input position `sample`: the transition windows of the hints
  /// given before it end at the latest hint_timing_s after it.
  virtual void at_rate(double /*sample*/) {}

  [[nodiscard]] virtual FilterKind kind() const noexcept = 0;
  /// Registry name: ckf, rwe-akfg, dmkf, dmakf, dfakf, cskf.
  [[nodiscard]] virtual std::string_view name() const noexcept = 0;
  [[nodiscard]] virtual const FilterParams& params() const noexcept = 0;
  /// Steady-state output delay [samples]: the output for sample i comes with the push of sample
  /// i + latency_samples() (or with finish()).
  [[nodiscard]] virtual std::size_t latency_samples() const noexcept = 0;
  /// Samples buffered for the AR fit before the first output (0 with supplied coefficients); the
  /// first outputs then come with the push of sample startup_samples() - 1 + latency_samples().
  [[nodiscard]] virtual std::size_t startup_samples() const noexcept = 0;
  /// True for the detector-based filters (dmkf, dmakf, dfakf; cskf's fallback detector).
  [[nodiscard]] virtual bool has_detector() const noexcept = 0;
  /// The AR model in use: supplied at once, fitted after startup_samples() pushes (or finish()).
  [[nodiscard]] virtual std::optional<Ar2Model> model() const = 0;
  [[nodiscard]] virtual FilterStats stats() const noexcept = 0;

 protected:
  Filter() = default;
};

}  // namespace fogrig::filters
