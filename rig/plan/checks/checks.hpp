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

/// Loads a table map description (`device` = a shipped name or a path relative to `base_dir`);
/// its problems are errors at `where` ("WHAT = \"X\": FILE:LINE:COLUMN: ..."). Null on error.
[[nodiscard]] std::shared_ptr<const devices::TableMap> load_table_description(
    const std::string& spec, const std::string& base_dir, const SourceRef& where, Reporter& rep,
    const std::string& what);
/// The plan against its table's description (table_device.cpp, docs/plans.md "Devices"): every
/// step's axis, mode, rate, acceleration and travel; limits of axes the table lacks are ignored
/// when no step uses them.
void check_table_device(const Plan& plan, Reporter& rep);

}  // namespace fogrig::rig::plan::detail
