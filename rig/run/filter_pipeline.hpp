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

  [[nodiscard]] const std::vector<std::string>& labels() const noexcept { return labels_; }
  /// One recorded sample (NaN rate: invalid frame, a missing measurement).
  std::span<const Output> push(std::int64_t sample_index, double rate_dps);
  /// `n` frames that never arrived (NaN to every filter).
  std::span<const Output> push_missing(std::uint64_t n);
  /// The end of the record: what the filters still hold.
  std::span<const Output> finish();

 private:
  void collect(std::size_t f, std::span<const filters::FilterOutput> outs);
  void trim();

  std::vector<std::unique_ptr<filters::Filter>> filters_;
  std::vector<std::string> labels_;
  filters::Seconds dt_;
  // Filter input ordinal -> raw sample index (-1: a missing frame), from ordinal base_ on.
  std::deque<std::int64_t> inputs_;
  std::uint64_t base_ = 0;
  std::vector<std::uint64_t> next_out_;  // per filter: the next input ordinal it will emit
  std::vector<Output> out_;
};

}  // namespace fogrig::rig
