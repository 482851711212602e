// `kind = "rest"`: ramp every turning axis to 0 at accel_dps2, settle, dwell (docs/plans.md).
#include <string>

#include "step_part.hpp"

namespace fogrig::rig::plan::detail {
namespace {

bool parse_rest(StepReader& in) {
  in.begin();
  in.st.kind = StepKind::rest;
  in.st.axis = 0;
  if (auto a = in.resolved("accel_dps2", in.env.defaults.accel_dps2, true)) {
    in.st.accel = DegPerSec2{a->v};
    // Which axes it ramps (those turning then) is known only over the sequence: checked there.
    if (!(a->v > 0.0)) {
      in.rep.error(a->note.empty() ? a->where : in.s.where(),
                   in.ctx + ": 'accel_dps2' must be > 0");
      in.ok = false;
    }
  } else {
    in.ok = false;
  }
  if (auto settle = in.settle(SettleCriterion::at_rate, {"at_rate", "time", "none"}, true))
    in.st.settle = *settle;
  else
    in.ok = false;
  in.dwell(true);
  return in.ok;
}

}  // namespace

const StepPart& rest_part() {
  static const StepPart part{
      "rest",
      {"label", "accel_dps2", "settle", "settle_s", "settle_timeout_s", "dwell_s"},
      parse_rest};
  return part;
}

}  // namespace fogrig::rig::plan::detail
