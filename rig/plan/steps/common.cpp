// The fields the step kinds share: axis, [defaults], settle, dwell and acceleration, each checked
// against the axis's [limits] where it is read.
#include <cmath>
#include <string>
#include <vector>

#include "step_part.hpp"

namespace fogrig::rig::plan::detail {
namespace {

constexpr int kAxes = protocols::turntable::kAxisCount;

}  // namespace

void StepReader::begin() {
  st.where = node.where;
  if (auto l = s.string("label")) st.label = l->v;
}

std::optional<int> StepReader::axis(bool needs_limits) {
  int axis = env.plan.mounting.input_axis;
  SourceRef at = s.where();
  if (auto a = s.integer("axis")) {
    if (a->v < 1 || a->v > kAxes) {
      rep.error(a->where, ctx + ": 'axis' must be 1, 2 or 3");
      return std::nullopt;
    }
    axis = static_cast<int>(a->v);
    at = a->where;
  } else if (env.defaults.axis) {
    axis = static_cast<int>(env.defaults.axis->v);
  }
  if (needs_limits && !env.plan.axis_limits(axis).configured) {
    rep.error(at, ctx + ": axis " + std::to_string(axis) + " has no [limits.axis" +
                      std::to_string(axis) +
                      "] (max_rate_dps, max_accel_dps2) to check it against");
    return std::nullopt;
  }
  return axis;
}

std::optional<Resolved> StepReader::resolved(std::string_view key,
                                             const std::optional<Val<double>>& fallback,
                                             bool required) {
  if (s.has(key)) {
    if (auto v = s.number(key)) return Resolved{v->v, v->where, ""};
    return std::nullopt;
  }
  if (fallback)
    return Resolved{fallback->v, s.where(),
                    " (from [defaults], line " + std::to_string(fallback->where.line) + ")"};
  if (required)
    rep.error(s.where(), ctx + ": missing required key '" + std::string(key) +
                             "' (set it here or in [defaults])");
  return std::nullopt;
}

bool StepReader::check_rate(int axis, double rate, const SourceRef& at, const std::string& what) {
  const AxisLimits& L = env.plan.axis_limits(axis);
  if (std::abs(rate) > L.max_rate_dps) {
    rep.error(at, what + " = " + num(rate) + " deg/s exceeds axis " + std::to_string(axis) +
                      "'s max_rate_dps = " + num(L.max_rate_dps));
    return false;
  }
  return true;
}

bool StepReader::check_accel(int axis, const Resolved& a, const SourceRef& step_at) {
  const SourceRef& at = a.note.empty() ? a.where : step_at;
  if (!(a.v > 0.0)) {
    rep.error(at, ctx + ": 'accel_dps2' = " + num(a.v) + a.note + " must be > 0");
    return false;
  }
  const AxisLimits& L = env.plan.axis_limits(axis);
  if (a.v > L.max_accel_dps2) {
    rep.error(at, ctx + ": 'accel_dps2' = " + num(a.v) + a.note + " exceeds axis " +
                      std::to_string(axis) + "'s max_accel_dps2 = " + num(L.max_accel_dps2));
    return false;
  }
  return true;
}

std::optional<Settle> StepReader::settle(SettleCriterion dflt,
                                         const std::vector<std::string>& allowed, bool use_defaults,
                                         bool read_hold) {
  Settle out;
  out.criterion = dflt;
  bool valid = true;
  if (s.has("settle")) {
    auto c = s.choice("settle", allowed);
    if (!c) return std::nullopt;
    out.criterion = c->v == "at_rate"       ? SettleCriterion::at_rate
                    : c->v == "in_position" ? SettleCriterion::in_position
                    : c->v == "time"        ? SettleCriterion::time
                                            : SettleCriterion::none;
  } else if (use_defaults && env.defaults.settle) {
    const std::string& c = env.defaults.settle->v;
    out.criterion = c == "at_rate" ? SettleCriterion::at_rate
                    : c == "time"  ? SettleCriterion::time
                                   : SettleCriterion::none;
  }
  if (!read_hold) {
    s.allow("settle_s");  // the caller reads it (a ladder's may be per rung)
  } else if (auto h = resolved("settle_s", env.defaults.settle_s, false)) {
    if (h->v < 0.0) {
      rep.error(h->where, ctx + ": 'settle_s' must be >= 0");
      valid = false;
    }
    out.hold = Seconds{h->v};
  }
  if (out.criterion == SettleCriterion::time && !s.has("settle_s") && !env.defaults.settle_s) {
    rep.error(s.where(), ctx + ": settle = \"time\" needs 'settle_s' (how long after the command)");
    valid = false;
  }
  if (auto t = resolved("settle_timeout_s", env.defaults.settle_timeout_s, false)) {
    if (!(t->v > 0.0)) {
      rep.error(t->where, ctx + ": 'settle_timeout_s' must be > 0");
      valid = false;
    }
    out.timeout = Seconds{t->v};
  }
  if (!valid) return std::nullopt;
  return out;
}

void StepReader::dwell(bool required) {
  if (auto d = resolved("dwell_s", env.defaults.dwell_s, required)) {
    if (d->v < 0.0) {
      rep.error(d->where, ctx + ": 'dwell_s' must be >= 0");
      ok = false;
    }
    st.dwell = Seconds{d->v};
  } else if (required) {
    ok = false;
  }
}

void StepReader::accel(int axis) {
  if (auto a = resolved("accel_dps2", env.defaults.accel_dps2, true)) {
    ok = check_accel(axis, *a, s.where()) && ok;
    st.accel = DegPerSec2{a->v};
  } else {
    ok = false;
  }
}

}  // namespace fogrig::rig::plan::detail
