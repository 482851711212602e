#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "checks.hpp"
#include "fogrig/rig/plan_timeline.hpp"

namespace fogrig::rig::plan::detail {
namespace {

constexpr int kAxes = protocols::turntable::kAxisCount;

}  // namespace

void check_kinematics(Plan& plan, Reporter& rep, bool have_mounting, const SourceRef& file_start) {
  auto& steps = plan.steps;
  // Commanded rates, step by step, for the "what the gyro should sense" annotation and for the
  // position/sine preconditions.
  std::array<double, kAxes> cmd{};
  std::vector<std::array<double, kAxes>> cmd_at_start;
  cmd_at_start.reserve(steps.size());
  for (Step& st : steps) {
    cmd_at_start.push_back(cmd);
    switch (st.kind) {
      case StepKind::rate:
        cmd[static_cast<std::size_t>(st.axis - 1)] = st.rate.value;
        break;
      case StepKind::rest:
        cmd.fill(0.0);
        break;
      case StepKind::position:
      case StepKind::sine:
        cmd[static_cast<std::size_t>(st.axis - 1)] = 0.0;
        break;
      case StepKind::dwell:
      case StepKind::wait:
        break;
    }
    st.input_axis_rate = DegPerSec{cmd[static_cast<std::size_t>(plan.mounting.input_axis - 1)]};
  }
  if (!have_mounting) return;
  if (!plan.axis_limits(plan.mounting.input_axis).configured)
    rep.error(file_start, "mounting: the input axis (axis " +
                              std::to_string(plan.mounting.input_axis) + ") has no [limits.axis" +
                              std::to_string(plan.mounting.input_axis) + "]");

  const Timeline tl = compute_timeline(plan);
  const double table_settle = std::chrono::duration<double>(plan.devices.table.settle_time).count();
  std::array<bool, kAxes> wrap_reported{};
  for (std::size_t i = 0; i < steps.size(); ++i) {
    const Step& st = steps[i];
    const StepTiming& t = tl.steps[i];
    const std::string ctx =
        "step " + std::to_string(i + 1) + " of the expanded plan (" + st.origin + ")";
    if (st.kind == StepKind::position || st.kind == StepKind::sine) {
      const auto k = static_cast<std::size_t>(st.axis - 1);
      const double moving = cmd_at_start[i][k] != 0.0 ? cmd_at_start[i][k] : t.rate_at_start_dps[k];
      if (std::abs(moving) > 1e-9)
        rep.error(st.where,
                  ctx + ": axis " + std::to_string(st.axis) + " is turning at " + num(moving) +
                      " deg/s when this " + to_string(st.kind) +
                      " step starts; it needs the axis at rest (add a rest or a rate step to 0 "
                      "with a settle first)");
    }
    if (st.kind == StepKind::rest) {
      for (int axis = 1; axis <= kAxes; ++axis) {
        const auto k = static_cast<std::size_t>(axis - 1);
        const bool turning = cmd_at_start[i][k] != 0.0 || std::abs(t.rate_at_start_dps[k]) > 1e-9;
        const AxisLimits& L = plan.limits[k];
        if (turning && L.configured && st.accel.value > L.max_accel_dps2)
          rep.error(st.where, ctx + ": the rest ramps axis " + std::to_string(axis) + " down at " +
                                  num(st.accel.value) +
                                  " deg/s^2, over its max_accel_dps2 = " + num(L.max_accel_dps2));
      }
    }
    const bool flag_criterion = st.settle.criterion == SettleCriterion::at_rate ||
                                st.settle.criterion == SettleCriterion::in_position;
    if ((st.kind == StepKind::rate || st.kind == StepKind::rest || st.kind == StepKind::position) &&
        flag_criterion && t.motion.count() + table_settle > st.settle.timeout.count()) {
      rep.error(st.where, ctx + ": settle_timeout_s = " + num(st.settle.timeout.count()) +
                              " s is shorter than the " +
                              (st.kind == StepKind::position ? "move (" : "ramp (") +
                              num(std::round(t.motion.count() * 1000) / 1000) +
                              " s) plus the table's settle time (" + num(table_settle) + " s)");
    }
    if (st.kind == StepKind::rate && st.settle.criterion == SettleCriterion::time) {
      const auto k = static_cast<std::size_t>(st.axis - 1);
      const double ramp = std::abs(st.rate.value - t.rate_at_start_dps[k]) / st.accel.value;
      if (st.settle.hold.count() < ramp)
        rep.warning(st.where, ctx + ": the dwell starts " + num(st.settle.hold.count()) +
                                  " s after the command but the ramp takes " +
                                  num(std::round(ramp * 1000) / 1000) + " s");
    }
    // The nominal wait is the remaining ramp plus the table's settle time.
    if (st.kind == StepKind::wait && st.wait.until == WaitUntil::at_rate &&
        t.duration.count() > st.wait.timeout.count()) {
      rep.error(st.where,
                ctx + ": timeout_s = " + num(st.wait.timeout.count()) +
                    " s is shorter than the remaining ramp plus the table's settle time (" +
                    num(std::round(t.duration.count() * 1000) / 1000) + " s)");
    }
    for (int axis = 1; axis <= kAxes; ++axis) {
      const auto k = static_cast<std::size_t>(axis - 1);
      const auto& wrap = plan.limits[k].cable_wrap_deg;
      if (!wrap || wrap_reported[k]) continue;
      const auto& p = t.positions[k];
      if (p.min_deg < wrap->first - 1e-9 || p.max_deg > wrap->second + 1e-9) {
        const double reach = p.max_deg > wrap->second ? p.max_deg : p.min_deg;
        rep.error(st.where, ctx + ": axis " + std::to_string(axis) + " has a cable wrap of [" +
                                num(wrap->first) + ", " + num(wrap->second) +
                                "] deg but may reach " + num(std::round(reach * 1000) / 1000) +
                                " deg during this step (" + describe(st) +
                                "), counting settles and waits at their timeouts (a shorter "
                                "settle_timeout_s narrows this)");
        wrap_reported[k] = true;
      }
    }
  }
  for (int axis = 1; axis <= kAxes; ++axis) {
    const auto k = static_cast<std::size_t>(axis - 1);
    const auto& wrap = plan.limits[k].cable_wrap_deg;
    if (!wrap || wrap_reported[k]) continue;
    const auto& p = tl.positions[k];
    if (p.min_deg < wrap->first - 1e-9 || p.max_deg > wrap->second + 1e-9)
      rep.error(steps.empty() ? file_start : steps.back().where,
                "plan: axis " + std::to_string(axis) + " may leave its cable wrap [" +
                    num(wrap->first) + ", " + num(wrap->second) +
                    "] deg while the table stops after the last step");
  }
}

}  // namespace fogrig::rig::plan::detail
