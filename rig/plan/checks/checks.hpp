#pragma once
// Checks over the whole expanded plan, after the document was read: the kinematics of the
// sequence (what each step starts from, settle timeouts, cable wraps) and the gyro link. They
// read the Plan only, not the parser's state. Internal to rig/plan.
#include "../toml_reader.hpp"
#include "fogrig/rig/plan.hpp"

namespace fogrig::rig::plan::detail {

/// Annotates every step with the rate commanded on the input axis while it runs
/// (Step::input_axis_rate), then, when the plan has a [mounting], checks the sequence: position
/// and sine steps start with their axis at rest, rests ramp within max_accel_dps2, settle and
/// wait timeouts cover the ramps, every axis stays in its cable wrap (docs/plans.md, "Checks").
/// `file_start` is where plan-wide problems are reported.
void check_kinematics(Plan& plan, Reporter& rep, bool have_mounting, const SourceRef& file_start);

/// check_devices(plan), each diagnostic placed at `rate_at` (devices.gyro.rate_hz).
void check_gyro(const Plan& plan, Reporter& rep, const SourceRef& rate_at);

}  // namespace fogrig::rig::plan::detail
