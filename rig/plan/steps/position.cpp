// `kind = "position"`: move an axis to position_deg (absolute) or by move_deg (relative) at
// slew_dps, settle in position, dwell (docs/plans.md).
#include <cmath>
#include <string>

#include "step_part.hpp"

namespace fogrig::rig::plan::detail {
namespace {

constexpr double kMaxAbsolutePositionDeg = 2147.0;  // int32 micro-degrees in the table registers

bool parse_position(StepReader& in) {
  in.begin();
  in.st.kind = StepKind::position;
  const auto axis = in.axis();
  if (!axis) return false;
  in.st.axis = *axis;
  const auto pos = in.s.number("position_deg");
  const auto move = in.s.number("move_deg");
  if (pos && move) {
    in.rep.error(move->where, in.ctx + ": give either 'position_deg' or 'move_deg', not both");
    in.ok = false;
  } else if (pos) {
    in.st.position = Deg{pos->v};
    if (std::abs(pos->v) > kMaxAbsolutePositionDeg) {
      in.rep.error(pos->where, in.ctx + ": 'position_deg' must be within +/-" +
                                   num(kMaxAbsolutePositionDeg) +
                                   " deg (the table's int32 micro-degree range)");
      in.ok = false;
    }
  } else if (move) {
    in.st.position = Deg{move->v};
    in.st.relative = true;
  } else if (!in.s.has("position_deg") && !in.s.has("move_deg")) {
    in.rep.error(in.s.where(),
                 in.ctx + ": missing 'position_deg' (absolute) or 'move_deg' (relative)");
    in.ok = false;
  } else {
    in.ok = false;
  }
  if (auto v = in.resolved("slew_dps", in.env.defaults.slew_dps, true)) {
    if (!(v->v > 0.0)) {
      in.rep.error(v->note.empty() ? v->where : in.s.where(), in.ctx + ": 'slew_dps' must be > 0");
      in.ok = false;
    } else {
      in.ok = in.check_rate(*axis, v->v, v->note.empty() ? v->where : in.s.where(),
                            in.ctx + ": 'slew_dps'" + v->note) &&
              in.ok;
    }
    in.st.rate = DegPerSec{v->v};
  } else {
    in.ok = false;
  }
  in.accel(*axis);
  if (auto settle = in.settle(SettleCriterion::in_position, {"in_position", "time", "none"}, false))
    in.st.settle = *settle;
  else
    in.ok = false;
  in.dwell(true);
  return in.ok;
}

}  // namespace

const StepPart& position_part() {
  static const StepPart part{"position",
                             {"label", "axis", "position_deg", "move_deg", "slew_dps", "accel_dps2",
                              "settle", "settle_s", "settle_timeout_s", "dwell_s"},
                             parse_position};
  return part;
}

}  // namespace fogrig::rig::plan::detail
