#pragma once
/// Command hints (docs/algorithms.md §13, docs/plans.md "Command hints").
///
/// A rate or rest step that changes the input-axis rate is a hint for the filters that take
/// them (cskf): given when the command is sent (position `from`), and again when the table has
/// acknowledged it, with the interval [from, acknowledged] in which the table got the GO. The
/// AT_RATE that settles the step confirms the end. Positions are device time, estimated like
/// the backlog gate (SampleGate::position), on the sample index. Each acknowledged hint and
/// confirmation is also an event (kind "hint"), from which `fogrig refilter` gives offline
/// filters the same (its details: type, sample, spread_samples, delta_dps, accel_dps2, axis,
/// base_sample, acknowledged).
#include <cstdint>
#include <optional>
#include <string>

#include "filter_pipeline.hpp"
#include "fogrig/rig/plan.hpp"

namespace fogrig::rig {

class CommandHints {
 public:
  CommandHints(FilterPipeline& pipeline, const plan::Plan& plan)
      : pipeline_(pipeline), plan_(plan) {}

  struct Issued {
    bool valid = false;
    double from = 0.0;  // sample position when the command was sent
    // The newest recorded sample `from` was extrapolated from: with it `fogrig refilter` puts the
    // hint where the live filter had it when frames were missing (a stall extrapolates past them).
    std::int64_t base = 0;
    double delta_dps = 0.0, accel_dps2 = 0.0;
    int axis = 0;
  };
  /// An event to record: message and details (JSON).
  struct Event {
    std::string message, details;
  };

  /// The hint of step `s` about to be commanded (rate steps on the input axis, rests), given to
  /// the pipeline at once; invalid for other steps or when the input-axis rate does not change
  /// from `table_dps` (what the table does now). `position`: the device time now on the sample
  /// index (nullopt before the first sample), `newest` the newest sample's index. A dwell or
  /// wait commands nothing: a wait until AT_RATE still confirms the hint before it.
  Issued issue(const plan::Step& s, std::optional<double> position, std::int64_t newest,
               double table_dps);
  /// The command of `h` was acknowledged at `position`: the window now spans the interval it
  /// was given in. Not acknowledged (the step was cancelled or its command failed): the filters
  /// keep the hint as given, which the event records too. Nullopt for an invalid hint.
  std::optional<Event> acknowledge(const Issued& h, std::optional<double> position,
                                   bool acknowledged = true);
  /// AT_RATE settled the step whose command was hinted (at `position`; `newest` as above).
  std::optional<Event> confirm(std::optional<double> position, std::int64_t newest);

 private:
  FilterPipeline& pipeline_;
  const plan::Plan& plan_;
  bool confirmable_ = false;  // the current step's command hint awaits its AT_RATE
};

}  // namespace fogrig::rig
