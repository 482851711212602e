// `kind = "sine"`: oscillate an axis, amplitude_deg at frequency_hz for `cycles`, its peak rate
// and acceleration within the axis's limits (docs/plans.md).
#include <cmath>
#include <string>

#include "step_part.hpp"

namespace fogrig::rig::plan::detail {
namespace {

constexpr double kPi = 3.14159265358979323846;

bool parse_sine(StepReader& in) {
  in.begin();
  in.st.kind = StepKind::sine;
  const auto axis = in.axis();
  if (!axis) return false;
  in.st.axis = *axis;
  const auto amp = in.s.number("amplitude_deg", true);
  const auto freq = in.s.number("frequency_hz", true);
  const auto cycles = in.s.integer("cycles", true);
  if (auto ph = in.s.number("phase_deg")) in.st.sine.phase_deg = ph->v;
  if (auto sc = in.s.integer("settle_cycles")) {
    if (sc->v < 0 || sc->v > 1000000) {
      in.rep.error(sc->where, in.ctx + ": 'settle_cycles' must be in 0..1000000");
      in.ok = false;
    } else {
      in.st.sine.settle_cycles = static_cast<unsigned>(sc->v);
    }
  }
  if (!amp || !freq || !cycles) return false;
  if (!(amp->v > 0.0)) {
    in.rep.error(amp->where, in.ctx + ": 'amplitude_deg' must be > 0");
    in.ok = false;
  }
  if (!(freq->v > 0.0)) {
    in.rep.error(freq->where, in.ctx + ": 'frequency_hz' must be > 0");
    in.ok = false;
  }
  if (cycles->v < 1 || cycles->v > 1000000) {
    in.rep.error(cycles->where, in.ctx + ": 'cycles' must be in 1..1000000");
    in.ok = false;
  }
  if (!in.ok) return false;
  in.st.sine.amplitude_deg = amp->v;
  in.st.sine.frequency_hz = freq->v;
  in.st.sine.cycles = static_cast<unsigned>(cycles->v);
  in.st.settle.criterion = SettleCriterion::none;
  const double w = 2.0 * kPi * freq->v;
  const AxisLimits& L = in.env.plan.axis_limits(*axis);
  if (w * amp->v > L.max_rate_dps) {
    in.rep.error(amp->where,
                 in.ctx + ": peak rate 2*pi*f*A = " + num(std::round(w * amp->v * 1000) / 1000) +
                     " deg/s exceeds axis " + std::to_string(*axis) +
                     "'s max_rate_dps = " + num(L.max_rate_dps));
    in.ok = false;
  }
  if (w * w * amp->v > L.max_accel_dps2) {
    in.rep.error(freq->where, in.ctx + ": peak acceleration (2*pi*f)^2*A = " +
                                  num(std::round(w * w * amp->v * 1000) / 1000) +
                                  " deg/s^2 exceeds axis " + std::to_string(*axis) +
                                  "'s max_accel_dps2 = " + num(L.max_accel_dps2));
    in.ok = false;
  }
  return in.ok;
}

}  // namespace

const StepPart& sine_part() {
  static const StepPart part{
      "sine",
      {"label", "axis", "amplitude_deg", "frequency_hz", "cycles", "phase_deg", "settle_cycles"},
      parse_sine};
  return part;
}

}  // namespace fogrig::rig::plan::detail
