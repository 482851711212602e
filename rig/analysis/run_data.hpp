#pragma once
// What the analyses of a stored run share: checked access to the run, its filters and
// segments, the commanded input-axis rate per sample, and small JSON helpers.
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "fogrig/rig/run_analysis.hpp"

namespace fogrig::rig::analysis::detail {

[[noreturn]] void bad_request(const std::string& message);
[[noreturn]] void unusable(const std::string& message);

/// "run N" for messages.
std::string run_name(store::RunId run);

/// The run's metadata; AnalysisError (bad_request) when there is no such run.
store::RunInfo require_run(store::RunStore& store, store::RunId run);

/// The run's sample rate [Hz]; AnalysisError (unusable_data) when it is not positive.
double run_rate_hz(const store::RunInfo& info);

/// AnalysisError (bad_request) naming the run's labels when `label` is not one of its filters.
void require_filter(store::RunStore& store, store::RunId run, const std::string& label);

/// Earth's rate along the input axis [deg/s] of a mounting.
double earth_rate_dps(const plan::Mounting& m);

/// A segment whose input-axis rate is constant once the table has settled (rate, rest, dwell,
/// wait with a recorded input_axis_rate_dps).
bool constant_rate_segment(const store::Segment& s);

/// The acceleration [deg/s^2] of each step of the run's stored plan (empty if the plan does not
/// parse: no ramps then).
std::vector<double> step_accels(const store::RunInfo& info);

/// A value that may be missing: the value, or JSON null (NaN too).
nlohmann::ordered_json opt(const std::optional<double>& v);
nlohmann::ordered_json num(double v);

}  // namespace fogrig::rig::analysis::detail
