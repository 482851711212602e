// `kind = "wait"`: wait for a time, for an axis at rate or for a temperature, with a timeout
// that aborts or continues (docs/plans.md).
#include <string>

#include "step_part.hpp"

namespace fogrig::rig::plan::detail {
namespace {

bool parse_wait(StepReader& in) {
  in.begin();
  in.st.kind = StepKind::wait;
  in.st.settle.criterion = SettleCriterion::none;
  const auto until = in.s.choice("until", {"at_rate", "time", "temperature"}, true);
  if (!until) return false;
  if (auto o = in.s.choice("on_timeout", {"abort", "continue"}))
    in.st.wait.continue_on_timeout = o->v == "continue";
  auto timeout = [&](bool required) {
    if (auto t = in.s.number("timeout_s", required)) {
      if (!(t->v > 0.0)) {
        in.rep.error(t->where, in.ctx + ": 'timeout_s' must be > 0");
        in.ok = false;
      }
      in.st.wait.timeout = Seconds{t->v};
    } else if (required) {
      in.ok = false;
    }
  };
  if (until->v == "time") {
    in.st.wait.until = WaitUntil::time;
    if (auto d = in.s.number("duration_s", true)) {
      if (d->v < 0.0) {
        in.rep.error(d->where, in.ctx + ": 'duration_s' must be >= 0");
        in.ok = false;
      }
      in.st.wait.duration = Seconds{d->v};
    } else {
      in.ok = false;
    }
  } else if (until->v == "at_rate") {
    in.st.wait.until = WaitUntil::at_rate;
    const auto axis = in.axis();
    if (!axis) return false;
    in.st.axis = *axis;
    in.st.wait.timeout = Seconds{60.0};
    timeout(false);
  } else {
    in.st.wait.until = WaitUntil::temperature;
    if (auto t = in.s.number("temperature_c", true))
      in.st.wait.temperature_c = t->v;
    else
      in.ok = false;
    if (auto t = in.s.number("tolerance_c")) {
      if (!(t->v > 0.0)) {
        in.rep.error(t->where, in.ctx + ": 'tolerance_c' must be > 0");
        in.ok = false;
      }
      in.st.wait.tolerance_c = t->v;
    }
    if (auto h = in.s.number("hold_s")) {
      if (h->v < 0.0) {
        in.rep.error(h->where, in.ctx + ": 'hold_s' must be >= 0");
        in.ok = false;
      }
      in.st.wait.hold = Seconds{h->v};
    }
    timeout(true);  // a temperature may never come: the plan says how long to wait
  }
  return in.ok;
}

}  // namespace

const StepPart& wait_part() {
  static const StepPart part{"wait",
                             {"label", "until", "on_timeout", "duration_s", "axis", "timeout_s",
                              "temperature_c", "tolerance_c", "hold_s"},
                             parse_wait};
  return part;
}

}  // namespace fogrig::rig::plan::detail
