#pragma once
/// The expected timeline of a plan: when each step starts, how long its motion, settle and dwell
/// take, and where every axis can be (the cable-wrap check). Computed from a kinematic model of
/// the table (trapezoidal rate ramps at the commanded acceleration, AT_RATE after the table's
/// settle time); the runner's progress display and `fogrig plan check` use it. Pure functions.
#include <array>
#include <string>
#include <utility>
#include <vector>

#include "fogrig/rig/plan.hpp"

namespace fogrig::rig::plan {

/// Position range [deg] an axis may pass through.
struct PositionRange {
  double min_deg = 0.0;
  double max_deg = 0.0;
};

struct StepTiming {
  Seconds start{0.0};     ///< nominal start, from the start of the run
  Seconds motion{0.0};    ///< nominal ramp / move / sine settle cycles before the settle criterion
  Seconds settle{0.0};    ///< nominal wait for the criterion (motion excluded) plus the hold
  Seconds dwell{0.0};     ///< recorded time (the sine's recorded cycles; a wait's wait)
  Seconds duration{0.0};  ///< nominal: motion + settle + dwell
  /// Longest the step can take: criteria and waits running to their timeouts.
  Seconds max_duration{0.0};
  /// Actual rate of each axis when the step starts [deg/s] (the model's; [0] is axis 1).
  std::array<double, protocols::turntable::kAxisCount> rate_at_start_dps{};
  /// Positions each axis can pass through during the step, timeouts included.
  std::array<PositionRange, protocols::turntable::kAxisCount> positions{};
};

struct Timeline {
  std::vector<StepTiming> steps;  ///< one per Plan::steps entry
  Seconds final_stop{0.0};        ///< ramping every axis to rest after the last step
  Seconds total{0.0};             ///< nominal duration of the run
  Seconds max_total{0.0};         ///< every criterion and wait at its timeout
  /// Positions each axis can pass through during the whole run.
  std::array<PositionRange, protocols::turntable::kAxisCount> positions{};

  /// Nominal time left [s] when step `index` has run for `elapsed_in_step`.
  [[nodiscard]] Seconds remaining(std::size_t index, Seconds elapsed_in_step) const;
};

/// Timeline of a plan's steps. Steps need accelerations > 0 where they move (the loader checks).
[[nodiscard]] Timeline compute_timeline(const Plan& plan);

/// One line saying what a step does, e.g.
/// "rate axis 1 -> +10 deg/s at 50 deg/s^2, settle AT_RATE + 1 s, dwell 20 s".
[[nodiscard]] std::string describe(const Step& step);

/// A number for people: the shortest text that reads back as it after rounding away float noise
/// below 1e-9 ("5", "0.25", "-12.5", "1e-12" -> "0"), as plans and messages show values.
[[nodiscard]] std::string format_number(double v);

/// "0.5 s", "42 s", "12 min 05 s", "3 h 00 min 10 s".
[[nodiscard]] std::string format_duration(Seconds s);

}  // namespace fogrig::rig::plan
