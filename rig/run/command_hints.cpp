#include "command_hints.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "event_json.hpp"

namespace fogrig::rig {

using plan::StepKind;

CommandHints::Issued CommandHints::issue(const plan::Step& s, std::optional<double> position,
                                         std::int64_t newest, double table_dps) {
  Issued h;
  if (s.kind == StepKind::dwell || s.kind == StepKind::wait) return h;
  confirmable_ = false;
  const int in_axis = plan_.mounting.input_axis;
  if (!(s.kind == StepKind::rest || (s.kind == StepKind::rate && s.axis == in_axis))) return h;
  if (!position) return h;
  // The change from what the table does now (after a pause or at the start it is at rest,
  // whatever the plan's previous step commanded).
  const double dw = plan_.mounting.polarity * (s.input_axis_rate.value - table_dps);
  if (!(std::abs(dw) > plan_.devices.table.at_rate_tolerance_dps)) return h;
  h = {true, *position, newest, dw, s.accel.value, in_axis};
  pipeline_.hint({h.from, 0.0, h.delta_dps, h.accel_dps2});
  return h;
}

std::optional<CommandHints::Event> CommandHints::acknowledge(const Issued& h,
                                                             std::optional<double> position,
                                                             bool acknowledged) {
  if (!h.valid) return std::nullopt;
  const double to = acknowledged ? position.value_or(h.from) : h.from;
  const double spread = std::max(0.0, to - h.from);
  if (acknowledged) {
    pipeline_.hint({h.from, spread, h.delta_dps, h.accel_dps2});
    confirmable_ = true;
  }
  char msg[200];
  std::snprintf(msg, sizeof msg,
                "command hint: input-axis rate %+.6g deg/s at %.6g deg/s^2 (axis %d), given "
                "in samples %.2f .. %.2f%s",
                h.delta_dps, h.accel_dps2, h.axis, h.from, h.from + spread,
                acknowledged ? "" : " (the command was not acknowledged)");
  return Event{msg, details_text(DetailsJson{{"type", "command"},
                                             {"sample", h.from},
                                             {"spread_samples", spread},
                                             {"delta_dps", h.delta_dps},
                                             {"accel_dps2", h.accel_dps2},
                                             {"axis", h.axis},
                                             {"base_sample", h.base},
                                             {"acknowledged", acknowledged}})};
}

std::optional<CommandHints::Event> CommandHints::confirm(std::optional<double> position,
                                                         std::int64_t newest) {
  if (!confirmable_) return std::nullopt;
  confirmable_ = false;
  if (!position) return std::nullopt;
  pipeline_.at_rate(*position);
  char msg[120];
  std::snprintf(msg, sizeof msg, "command hint: AT_RATE confirmed at sample %.2f", *position);
  return Event{msg, details_text(DetailsJson{
                        {"type", "at_rate"}, {"sample", *position}, {"base_sample", newest}})};
}

}  // namespace fogrig::rig
