#include "interlock_supervisor.hpp"

namespace fogrig::rig {

const char* cause_name(Cause c) noexcept {
  switch (c) {
    case Cause::table_fault:
      return "table fault";
    case Cause::link_loss:
      return "table link loss";
    case Cause::gyro_stall:
      return "gyro stall";
    case Cause::gyro_unplug:
      return "gyro unplug";
    case Cause::temperature:
      return "temperature out of range";
  }
  return "?";
}

InterlockSupervisor::Verdict InterlockSupervisor::judge(Cause c, plan::Reaction r,
                                                        RunState s) const {
  if (s == RunState::connecting) return Verdict::abort_connect;
  if (s == RunState::stopping || s == RunState::done) return Verdict::ignore;
  if (s == RunState::paused && holds(c)) return Verdict::already_paused;
  return r == plan::Reaction::abort ? Verdict::abort : Verdict::pause;
}

std::string InterlockSupervisor::held_names() const {
  std::string out;
  for (const auto c : causes_) out.append(out.empty() ? "" : ", ").append(cause_name(c));
  return out;
}

}  // namespace fogrig::rig
