#pragma once
/// The interlock supervisor of a run (docs/plans.md "Interlocks"): what a tripped interlock does
/// in the run's state, and the conditions a paused run waits to clear. Pure: the step machine
/// (step_machine.hpp) asks it and acts on the verdict.
#include <cstdint>
#include <set>
#include <string>

#include "fogrig/rig/plan.hpp"

namespace fogrig::rig {

/// Where a run is: connecting the devices, running steps, paused by an interlock, stopping the
/// table (finish called), done (everything committed).
enum class RunState : std::uint8_t { connecting, running, paused, stopping, done };

/// The conditions an interlock watches (and a pause waits to clear).
enum class Cause : std::uint8_t { table_fault, link_loss, gyro_stall, gyro_unplug, temperature };

/// "table fault", "table link loss", "gyro stall", "gyro unplug", "temperature out of range":
/// the names the `interlock` events carry.
[[nodiscard]] const char* cause_name(Cause c) noexcept;

class InterlockSupervisor {
 public:
  enum class Verdict : std::uint8_t {
    ignore,          ///< the run is stopping already
    abort_connect,   ///< tripped while connecting: the run aborts (no interlock event)
    already_paused,  ///< paused on this very condition: nothing new
    abort,           ///< the plan's reaction is abort
    pause,           ///< the plan's reaction is pause
  };
  /// What tripping `c` (the plan's reaction `r`) does in state `s`.
  [[nodiscard]] Verdict judge(Cause c, plan::Reaction r, RunState s) const;

  /// The paused run waits for `c` to clear too.
  void hold(Cause c) { causes_.insert(c); }
  /// `c` cleared; true when the run was waiting for it.
  bool clear(Cause c) { return causes_.erase(c) > 0; }
  [[nodiscard]] bool holds(Cause c) const { return causes_.count(c) > 0; }
  [[nodiscard]] bool clear_of_all() const { return causes_.empty(); }
  /// The conditions still held, comma-separated, in Cause order ("gyro stall, gyro unplug").
  [[nodiscard]] std::string held_names() const;

 private:
  std::set<Cause> causes_;
};

}  // namespace fogrig::rig
