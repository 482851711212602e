// `kind = "dwell"`: record for dwell_s with the table as it is (docs/plans.md).
#include "step_part.hpp"

namespace fogrig::rig::plan::detail {
namespace {

bool parse_dwell(StepReader& in) {
  in.begin();
  in.st.kind = StepKind::dwell;
  in.st.axis = 0;
  in.st.settle.criterion = SettleCriterion::none;
  in.dwell(true);
  return in.ok;
}

}  // namespace

const StepPart& dwell_part() {
  static const StepPart part{"dwell", {"label", "dwell_s"}, parse_dwell};
  return part;
}

}  // namespace fogrig::rig::plan::detail
