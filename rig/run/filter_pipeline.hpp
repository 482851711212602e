#pragma once
// The plan's filters in live mode, fed every recorded sample in order (and a NaN for every
// frame that never arrived), with their outputs mapped back to the raw sample indices of the
// store. A missing frame is a filter input without a raw sample: its output is not stored.
#include <cstdint>
#include <deque>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "fogrig/filters/filter.hpp"
#include "fogrig/rig/plan.hpp"

namespace fogrig::rig {

class FilterPipeline {
 public:
  struct Output {
    std::size_t filter = 0;         ///< index into labels()
    std::int64_t sample_index = 0;  ///< raw sample (samples.sample_index)
    double value_dps = 0.0;
    /// bit 0: detector transition flag; bit 1: gated out (prediction only); bit 2: numerical
    /// failure (state reinitialised). Stored as filtered_samples.flag.
    std::int32_t flags = 0;
  };

  /// Builds every filter with the registry: the plan's parameters, `fs_hz` = the gyro rate,
  /// mode live. Throws filters::ParamError for parameters the registry refuses.
  FilterPipeline(const std::vector<plan::FilterSpec>& specs, double fs_hz);

  /// A commanded change of the input-axis rate (docs/algorithms.md §13), for the filters that
  /// accept hints (cskf; the others never see it). Positions are on the raw sample index scale,
  /// extrapolated by device time from the newest recorded sample (fractional): the command was
  /// given somewhere in [sample, sample + spread_samples].
  struct Hint {
    double sample = 0.0;
    double spread_samples = 0.0;
    double delta_dps = 0.0;   ///< along the gyro's input axis, polarity applied
    double accel_dps2 = 0.0;  ///< the commanded acceleration
  };

  [[nodiscard]] const std::vector<std::string>& labels() const noexcept { return labels_; }
  /// True when some filter takes hints.
  [[nodiscard]] bool wants_hints() const noexcept { return wants_hints_; }
  /// Hands a hint to the filters that take hints. Before the first sample was pushed it waits
  /// for it (the filters start at the first dwell): its position is then taken relative to it.
  void hint(const Hint& h);
  /// The table confirmed AT_RATE at this position (same scale as Hint::sample).
  void at_rate(double sample);
  /// One recorded sample (NaN rate: invalid frame, a missing measurement).
  std::span<const Output> push(std::int64_t sample_index, double rate_dps);
  /// `n` frames that never arrived (NaN to every filter).
  std::span<const Output> push_missing(std::uint64_t n);
  /// The end of the record: what the filters still hold.
  std::span<const Output> finish();

 private:
  void collect(std::size_t f, std::span<const filters::FilterOutput> outs);
  void trim();
  void give(const Hint& h);
  void give_at_rate(double sample);

  std::vector<std::unique_ptr<filters::Filter>> filters_;
  std::vector<std::string> labels_;
  filters::Seconds dt_;
  // Filter input ordinal -> raw sample index (-1: a missing frame), from ordinal base_ on.
  std::deque<std::int64_t> inputs_;
  std::uint64_t base_ = 0;
  std::vector<std::uint64_t> next_out_;  // per filter: the next input ordinal it will emit
  std::vector<Output> out_;
  // Hints: raw position -> filter input ordinal by the newest pushed raw sample.
  bool wants_hints_ = false;
  bool have_raw_ = false;
  double raw_to_ordinal_ = 0.0;  // ordinal - raw index of the newest pushed raw sample
  std::vector<Hint> pending_hints_;
  std::vector<double> pending_at_rate_;
};

}  // namespace fogrig::rig
