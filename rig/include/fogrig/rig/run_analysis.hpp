#pragma once
/// Analyses of stored runs (issue 7): Allan deviation, per-segment filter metrics, calibration
/// and its repeatability across runs, and offline re-filtering. Each reads a run through a
/// RunStore and returns the JSON that `fogrig allan|segments|calibrate RUN --json` prints and
/// the monitor serves verbatim (/api/runs/{id}/allan, /segments, /calibration); the shapes are
/// documented in docs/analysis.md ("Stored runs") and are a contract: add keys, never rename.
///
/// The numbers come from fogrig::filters::analysis (allan.hpp, noise_terms.hpp,
/// calibration.hpp, segments.hpp); this layer only selects samples, builds the truth and the
/// commanded rates from the stored segments and the run's mounting, and shapes the JSON.
///
/// Units: deg/s for rates, s for times, deg/h for biases, ppm for scale-factor errors. Times
/// and sample indices are the store's (docs/schema.md).
///
/// Threading: the functions hold no state; they may run on any thread, each with its own
/// RunStore or sharing one (RunStore is internally locked).
///
/// Errors: AnalysisError (a std::runtime_error) with a message naming what is wrong (the run,
/// the segment, the filter) for bad input: unknown run, unknown filter label or type, a bad
/// parameter, too few usable segments, a NaN sample. std::system_error / SQLite::Exception from
/// the store pass through. Nothing is written by the read-only analyses; refilter() checks
/// everything (labels, filter types, parameters) before it writes anything.
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "fogrig/filters/analysis/allan.hpp"
#include "fogrig/filters/analysis/calibration.hpp"
#include "fogrig/filters/analysis/noise_terms.hpp"
#include "fogrig/rig/plan.hpp"
#include "fogrig/rig/run_store.hpp"

namespace fogrig::rig::analysis {

/// Bad input to an analysis of a stored run. `kind()` says which, for exit codes and HTTP
/// statuses: usage errors (unknown run / filter / segment, bad option) are `bad_request`, data
/// that cannot give the result (too few segments, NaN samples) is `unusable_data`.
class AnalysisError : public std::runtime_error {
 public:
  enum class Kind : std::uint8_t { bad_request, unusable_data };
  AnalysisError(Kind kind, const std::string& message) : std::runtime_error(message), kind_(kind) {}
  [[nodiscard]] Kind kind() const noexcept { return kind_; }

 private:
  Kind kind_;
};

/// How the gyro is mounted, as recorded with the run (runs.devices_json "mounting"; if absent,
/// the plan text is parsed; if that fails too, the defaults: axis 1, polarity +1, up, 0 deg).
[[nodiscard]] plan::Mounting run_mounting(store::RunStore& store, store::RunId run);

/// Parses a run reference: "12" or "run:12". Empty when `text` is neither.
[[nodiscard]] std::optional<store::RunId> parse_run_ref(const std::string& text);

// ---- Allan deviation ------------------------------------------------------------------------

struct AllanRunOptions {
  std::string filter;                   ///< "" = the raw rate; else a filter label
  /// segment_index: only its dwell. Empty (and not whole_run): the rest dwells (the default).
  std::optional<std::int64_t> segment;
  /// The whole run (each member of its logical run), rate steps included: warned, and no noise
  /// term is identified when the table moved. Excludes `segment`.
  bool whole_run = false;
  std::string taus = "octave";             ///< filters::analysis::parse_tau_set() syntax
  double confidence = 0.6826894921370859;  ///< two-sided, of adev_lo/adev_hi
  std::string method = "fit";              ///< "fit" or "slope": which terms are "terms"
};

/// Allan deviation (overlapping) of one run's rate (raw or one filter's values), its
/// 1-sigma-type confidence bounds, the IEEE Std 952 noise terms by both methods with their
/// standard errors and identification status, and the fitted lines (adev = coefficient *
/// tau^slope) a log-log plot draws. Over (docs/analysis.md, "allan_json"):
/// - by default the run's static data: every complete `rest` dwell of its logical run, each
///   analysed on its own and listed under `rests`; the one with the most samples is the result
///   at the top level (today's keys);
/// - `segment`: that segment's dwell; `whole_run`: every sample, with a warning (and no term
///   identified) when the run has rate steps.
/// Gap-aware: a record is cut into stretches at the gaps table's rows, at device-time jumps, at
/// missing values and missing rows; the stretches' Allan sums are pooled
/// (filters::analysis::allan_deviation_pooled()), never joined or interpolated. Every output
/// names the segments and stretches used. Throws AnalysisError: unknown run/filter/segment,
/// segment and whole_run together, a bad tau set (bad_request); a run without a usable rest
/// dwell (naming --segment N and --whole-run), a segment without 3 evenly spaced samples
/// (unusable_data).
[[nodiscard]] nlohmann::ordered_json allan_json(store::RunStore& store, store::RunId run,
                                                const AllanRunOptions& options = {});

// ---- per-segment metrics --------------------------------------------------------------------

/// What the filters are compared with (docs/analysis.md, "Truth").
enum class TruthModel : std::uint8_t {
  /// SF * (polarity * r(t) + Earth's rate) + bias, with SF and bias from this run's own
  /// calibration (raw dwell means): the gyro's ideal noiseless output, what a filter of the
  /// raw rate can converge to. Falls back to `nominal` when the run cannot be calibrated.
  calibrated,
  /// polarity * r(t) + Earth's rate (SF = 1, bias = 0).
  nominal,
  /// polarity * r(t): the table rate about the input axis alone.
  commanded,
};
[[nodiscard]] const char* to_string(TruthModel m) noexcept;
[[nodiscard]] std::optional<TruthModel> parse_truth_model(const std::string& s) noexcept;

struct SegmentsRunOptions {
  TruthModel truth = TruthModel::calibrated;
  /// r(t) ramps from the previous commanded rate at the step's acceleration (from the stored
  /// plan) starting at the segment's settle_start_index; false: a step at settle_start_index.
  bool ramp = true;
  std::vector<std::string> filters;  ///< labels; empty = every filter of the run
  bool include_raw = true;           ///< also evaluate the raw rate ("raw")
  double guard_s = 2.0;              ///< §10 T_guard
  double pre_s = 0.5;                ///< §10 T_pre
  double startup_s = 20.0;           ///< §10: skipped in the first segment for eps_abs
};

/// Per segment x per series (raw and every filter) RMSE_full, RMSE_steady and T_conv
/// (docs/algorithms.md §10, filters::analysis::segment_metrics()) against the truth over the
/// segments with a constant commanded input-axis rate (rate, rest, dwell, wait). A segment runs
/// from its settle_start_index to the next segment's (the last: to its dwell end). Evaluation
/// starts at the first sample every compared series has a value. Throws AnalysisError: unknown
/// run or filter label, no evaluable segment.
[[nodiscard]] nlohmann::ordered_json segments_json(store::RunStore& store, store::RunId run,
                                                   const SegmentsRunOptions& options = {});

// ---- calibration ----------------------------------------------------------------------------

struct CalibrationRunOptions {
  double settle_s = 0.0;          ///< also skipped at the start of each dwell [s]
  double full_scale_dps = 0.0;    ///< 0: the largest |commanded| of the segments
  bool remove_earth_rate = true;  ///< remove Earth's rate (mounting orientation and latitude)
  double stability_tau_s = 10.0;  ///< bias stability averaging time (zero-rate dwells)
};

/// IEEE Std 952 rate-test calibration of each run from its dwells (segments of kind rate, rest
/// or dwell with a recorded dwell; the commanded input is polarity * input_axis_rate_dps), the
/// dwell means of filters::analysis::dwell_statistics() over the raw rate (times: device time),
/// filters::analysis::calibrate(): the IEEE 952 two-slope model (scale factor (K+ + K-)/2,
/// asymmetry, bias as its intercept with Earth's rate removed, nonlinearity as its residuals,
/// a temperature term when the dwells' temperatures call for it) and the single-slope line
/// beside it (`single_slope`), per-point residuals [ppm FS and deg/s], bias stability.
/// A run is calibrated as its logical run: with the runs it is linked to by resume_of
/// (store::logical_run(); the members are listed under `logical_run`). With several runs also a
/// pooled fit and the repeatability (scale factor ppm, bias deg/h, 1-sigma across the runs).
/// Throws AnalysisError: no runs, an unknown run, two runs of one logical run, a run with fewer
/// than 3 usable dwells or only one distinct rate (naming the run).
[[nodiscard]] nlohmann::ordered_json calibration_json(store::RunStore& store,
                                                      std::span<const store::RunId> runs,
                                                      const CalibrationRunOptions& options = {});

/// A rate-test record ready for the fit, whatever it came from (a CSV record or a stored run):
/// the one path from dwell samples to the calibration JSON that `fogrig calibrate FILE` and
/// calibration_json() share.
class CalibrationRecord {
 public:
  /// Adds the dwell of `commanded_dps` whose samples are given (t_s: the samples' times, rising;
  /// temperature_c empty or one per sample), through filters::analysis::dwell_statistics() with
  /// `settle_s` after `t_start_s` left out; a dwell that cannot be used is listed under
  /// `skipped_segments` with the reason. `where` are the keys that say where the dwell is (a
  /// stored run's segment_index, a CSV's t_start_s): they open its JSON; with `sample_index`
  /// (one per sample) it also names the first and last sample averaged.
  void add_dwell(double commanded_dps, std::span<const double> t_s,
                 std::span<const double> rate_dps, std::span<const double> temperature_c,
                 double t_start_s, double settle_s, nlohmann::ordered_json where,
                 std::span<const std::int64_t> sample_index = {});
  /// Lists a segment that is not a dwell (or not complete) under `skipped_segments`.
  void skip(nlohmann::ordered_json where, const std::string& reason);
  /// The sample rate for the bias stability (empty: not evenly sampled, no bias stability).
  void set_rate_hz(std::optional<double> fs_hz) { fs_hz_ = fs_hz; }

  [[nodiscard]] std::size_t dwells() const noexcept { return dwells_.size(); }
  /// filters::analysis::calibrate() over the dwells; AnalysisError (unusable_data) naming `what`.
  [[nodiscard]] filters::analysis::CalibrationResult calibrate(
      const filters::analysis::CalibrationOptions& options, const std::string& what) const;
  /// The calibration's JSON: calibration_summary_json(), `segments` (each dwell's `where`,
  /// commanded, mean, mean_sigma, n, non_finite, dwell_s, temperature_c, residuals of the model
  /// and of the single slope), bias_stability_deg_h with bias_stability_tau_s, skipped_segments.
  [[nodiscard]] nlohmann::ordered_json json(const filters::analysis::CalibrationResult& c,
                                            bool earth_rate_removed, double stability_tau_s) const;
  /// Every dwell of `records` in one record (the pooled fit); `tag(i)` adds keys to the `where`
  /// of record i's dwells (e.g. its run_id).
  [[nodiscard]] static CalibrationRecord pooled(
      const std::vector<const CalibrationRecord*>& records,
      const std::function<nlohmann::ordered_json(std::size_t)>& tag);

 private:
  struct Dwell {
    filters::analysis::RateSegment seg;
    std::size_t non_finite = 0;
    nlohmann::ordered_json where;
  };
  std::vector<Dwell> dwells_;
  std::vector<std::vector<double>> zero_rate_dps_;
  std::optional<double> fs_hz_;
  nlohmann::ordered_json skipped_ = nlohmann::ordered_json::array();
};

/// {"runs", "scale_factor_sigma_ppm", "bias_sigma_deg_h", "scale_factor_mean", "bias_mean_deg_h"}
/// of several calibrations (null for fewer than two).
[[nodiscard]] nlohmann::ordered_json repeatability_json(
    std::span<const filters::analysis::CalibrationResult> runs);

/// The runs of a campaign (runs.campaign), in run-id order, whatever their status.
[[nodiscard]] std::vector<store::RunId> campaign_runs(store::RunStore& store,
                                                      const std::string& campaign);

// ---- offline re-filtering -------------------------------------------------------------------

/// A filter to run: registry type, parameters as text, label (default: the type). The same as a
/// plan's [[filters]] entry.
using FilterSpec = plan::FilterSpec;

/// Parses "TYPE[:KEY=VALUE[,KEY=VALUE...]]", e.g. "ckf" or
/// "dfakf:model=dynamic,ar_fit_samples=1000"; the key `label` names the stored column
/// (default: TYPE). Throws AnalysisError (bad_request) for a malformed spec; types and
/// parameters are checked by refilter().
[[nodiscard]] FilterSpec parse_filter_spec(const std::string& spec);

/// Which samples the filters see.
enum class RefilterStart : std::uint8_t {
  first_dwell,  ///< from the first sample of the first recorded dwell (the plans' default)
  run,          ///< from the run's first sample
};

struct RefilterOptions {
  RefilterStart start = RefilterStart::first_dwell;
};

struct RefilterResult {
  struct Added {
    std::string label;
    std::string type;
    std::string params_json;
    std::int64_t rows = 0;
    std::int64_t first_sample_index = 0;
    std::int64_t flagged = 0;  ///< detector flags set
    /// Filters that take command hints (cskf): how many it was given, and from where: "events"
    /// (the runner's hint events), "segments" (a run recorded without them) or "none".
    std::optional<std::int64_t> hints;
    std::string hint_source;
  };
  std::vector<Added> added;
};

/// Runs each filter offline (Filter::run over the stored raw rate, one value per stored sample,
/// fs_hz = the run's gyro rate unless given) and stores it with add_filtered() under its label,
/// source "refilter". A filter that takes command hints (cskf) gets the run's: the runner's
/// "hint" events, or for older runs the segments' commands (RefilterResult::Added::hints).
/// Checks every spec first (type, parameters, label unique in the run and
/// among the specs) and writes nothing if one is bad: AnalysisError (bad_request) naming it.
RefilterResult refilter(store::RunStore& store, store::RunId run,
                        const std::vector<FilterSpec>& specs, const RefilterOptions& options = {});

// ---- JSON pieces shared with the file-based commands (`fogrig allan|calibrate FILE`) ----------

/// {"Q_urad", "N_deg_rt_h", "B_deg_h", "K_deg_h15", "R_deg_h2"}, null where a term is absent.
[[nodiscard]] nlohmann::ordered_json noise_terms_json(const filters::analysis::NoiseTerms& t);

/// The arrays of a curve: "tau", "adev", "adev_lo", "adev_hi", "m", "edf", "noise",
/// "noise_identified" (the point's noise type came from the lag-1 autocorrelation, or was
/// forced: `noise_forced`).
[[nodiscard]] nlohmann::ordered_json allan_curve_json(
    std::span<const filters::analysis::AllanPoint> points, bool noise_forced = false);

/// The summary of a calibration (model, scale_factor, its sigmas, bias_deg_h, bias_source,
/// earth_rate_deg_h, earth_rate_removed, nonlinearity_ppm, nonlinearity {...}, asymmetry_ppm,
/// ..., temperature {...}, residual_sigma_dps, single_slope {...}), without the per-segment
/// points. Every headline number is the model's (`model`); `single_slope` the straight line's.
[[nodiscard]] nlohmann::ordered_json calibration_summary_json(
    const filters::analysis::CalibrationResult& c, bool earth_rate_removed);

}  // namespace fogrig::rig::analysis
