#pragma once
/// Constant-rate segments of a commanded-rate series, and the per-segment, per-filter metrics
/// of docs/algorithms.md §10: RMSE_full, RMSE_steady (guard times) and the convergence time T_conv
/// with the band / hold / search rule of §10.
///
/// Pure functions over sample arrays at a fixed rate fs; no I/O, any thread. Units: deg/s, s.
#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace fogrig::filters::analysis {

/// Samples [begin, end) over which the command is constant.
struct SegmentBounds {
  std::size_t begin = 0;
  std::size_t end = 0;
  double commanded_dps = 0.0;
};

/// Splits a commanded-rate series into maximal runs of the same command (equal within
/// `tolerance_dps`). Every sample belongs to exactly one segment, in order.
[[nodiscard]] std::vector<SegmentBounds> find_constant_segments(
    std::span<const double> commanded_dps, double tolerance_dps = 1e-9);

/// Options of segment_metrics(); the defaults are §10's.
struct SegmentMetricOptions {
  double guard_s = 2.0;         ///< T_guard: RMSE_steady starts this long after the onset
  double pre_s = 0.5;           ///< T_pre: RMSE_steady and the T_conv search end this early
  double hold_s = 2.0;          ///< T_conv: the smoothed error must stay in the band this long
  double smooth_s = 0.05;       ///< centered moving average of the error for T_conv
  double band_fraction = 0.02;  ///< band = max(band_fraction * |step|, eps_abs)
  double eps_abs_factor = 4.0;  ///< eps_abs = factor * max steady error std, first segment
  double startup_s = 20.0;      ///< skipped at the start of the first segment for eps_abs
};

/// One estimate series to evaluate (same length and rate as the truth).
struct NamedSeries {
  std::string name;
  std::span<const double> values_dps;
};

/// Metrics of one filter over one segment.
struct SegmentMetrics {
  double commanded_dps = 0.0;
  double step_dps = 0.0;     ///< command change at the onset (0 for the first segment)
  double rmse_full = 0.0;    ///< over the whole segment (NaN without a value) [deg/s]
  double rmse_steady = 0.0;  ///< over [onset + guard, end - pre] (NaN if empty) [deg/s]
  std::size_t n_full = 0;    ///< samples with a value (estimate and truth finite) in each range
  std::size_t n_steady = 0;
  /// Time from the onset to convergence [s]; empty for the first segment and when no hold
  /// fits before the search end (then conv_beyond_segment is true).
  std::optional<double> t_conv_s;
  bool conv_beyond_segment = false;
  double band_dps = 0.0;  ///< the band used for T_conv
};

/// Result of segment_metrics(): per filter (input order), per segment.
struct SegmentMetricsResult {
  double eps_abs_dps = 0.0;  ///< the data set's absolute band floor (§10)
  std::vector<std::vector<SegmentMetrics>> per_filter;
};

/// Evaluates every filter against `truth_dps` over `segments` (from find_constant_segments()
/// on the command, or the profile's onsets). eps_abs comes from the first segment, across all
/// filters: 4 x the largest standard deviation of a filter's error over
/// [start + startup_s, end - pre_s] (the whole first segment before end - pre_s if it is
/// shorter than startup_s). T_conv for segment k > 0: the first time t >= onset_k from which
/// the error, smoothed by a centered smooth_s moving average, stays within
/// max(band_fraction |step|, eps_abs) for hold_s; the hold must end by onset_{k+1} - pre_s
/// (the end of the data for the last segment). A missing value (NaN in a series or the truth)
/// is left out of every statistic: RMSEs and eps_abs are over the samples with a value, the
/// smoothed error averages the values in its window (a window without one is outside the band),
/// so a NaN never affects samples outside its own window. Throws std::invalid_argument when a
/// series' length differs from the truth's, a segment lies outside it, or fs_hz <= 0.
[[nodiscard]] SegmentMetricsResult segment_metrics(std::span<const double> truth_dps,
                                                   std::span<const NamedSeries> filters,
                                                   std::span<const SegmentBounds> segments,
                                                   double fs_hz,
                                                   const SegmentMetricOptions& options = {});

}  // namespace fogrig::filters::analysis
