// `kind = "rate"`: ramp an axis to rate_dps at accel_dps2, settle, dwell (docs/plans.md).
#include <string>

#include "step_part.hpp"

namespace fogrig::rig::plan::detail {

std::optional<int> read_rate_motion(StepReader& in, bool read_hold) {
  in.st.kind = StepKind::rate;
  const auto axis = in.axis();
  if (!axis) return std::nullopt;
  in.st.axis = *axis;
  in.accel(*axis);
  if (auto settle =
          in.settle(SettleCriterion::at_rate, {"at_rate", "time", "none"}, true, read_hold))
    in.st.settle = *settle;
  else
    in.ok = false;
  return axis;
}

namespace {

bool parse_rate(StepReader& in) {
  in.begin();
  const auto axis = read_rate_motion(in, true);
  if (!axis) return false;
  if (auto r = in.s.number("rate_dps", true)) {
    in.ok = in.check_rate(*axis, r->v, r->where, in.ctx + ": 'rate_dps'") && in.ok;
    in.st.rate = DegPerSec{r->v};
  } else {
    in.ok = false;
  }
  in.dwell(true);
  return in.ok;
}

}  // namespace

const StepPart& rate_part() {
  static const StepPart part{"rate",
                             {"label", "axis", "accel_dps2", "settle", "settle_s",
                              "settle_timeout_s", "rate_dps", "dwell_s"},
                             parse_rate};
  return part;
}

}  // namespace fogrig::rig::plan::detail
