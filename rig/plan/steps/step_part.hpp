#pragma once
// Plan step kinds as parts (issue 18). Each rig/plan/steps/<kind>.cpp defines one StepPart: the
// kind as written in `kind = "..."`, the keys its table may hold and its parser, which reads the
// table into a Node (expand.hpp). steps/registry.cpp lists the parts and walks a `steps` array
// with them. A parser sees the plan's mounting and limits and the [defaults], read before the
// steps; it neither expands the sequence (expand.cpp) nor checks it as a whole (checks/).
// Internal to rig/plan.
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "../expand.hpp"
#include "../toml_reader.hpp"
#include "fogrig/rig/plan.hpp"

namespace fogrig::rig::plan::detail {

/// [defaults]: what the steps fall back on when they leave a key out.
struct Defaults {
  std::optional<Val<std::int64_t>> axis;
  std::optional<Val<double>> accel_dps2, settle_s, settle_timeout_s, dwell_s, slew_dps;
  std::optional<Val<std::string>> settle;
};

/// A plan value after [defaults] were applied: where it was written and, when it came from
/// [defaults], a note saying so (errors are reported at the step that uses it).
struct Resolved {
  double v = 0.0;
  SourceRef where;
  std::string note;
};

/// What the step parsers read besides their tables.
struct StepEnv {
  Reporter& rep;
  const std::string& path;  ///< the plan file
  const Plan& plan;         ///< its mounting and limits
  const Defaults& defaults;
};

/// One step table being read into `node`: the fields every kind shares ([defaults] applied,
/// rates and accelerations checked against the axis's limits). A parser clears `ok` (or returns
/// false) when the step is unusable; its diagnostics are in the reporter either way.
class StepReader {
 public:
  StepReader(const StepEnv& e, Section& table, Node& n, int repeat_depth)
      : env(e),
        rep(e.rep),
        s(table),
        node(n),
        st(n.step),
        ctx(table.context()),
        depth(repeat_depth) {}

  const StepEnv& env;
  Reporter& rep;
  Section& s;
  Node& node;
  Step& st;
  const std::string& ctx;  ///< "step 3 (rate)"
  const int depth;         ///< repeats around this step
  bool ok = true;

  /// Sets the step's source position and reads its `label` (every kind but repeat).
  void begin();
  /// `axis` (or [defaults] or the mounting's input axis), which must have [limits].
  std::optional<int> axis(bool needs_limits = true);
  /// `key` from the table, else from [defaults]; an error when required and neither has it.
  std::optional<Resolved> resolved(std::string_view key, const std::optional<Val<double>>& fallback,
                                   bool required);
  bool check_rate(int axis, double rate, const SourceRef& at, const std::string& what);
  bool check_accel(int axis, const Resolved& a, const SourceRef& step_at);
  /// settle, settle_s (unless !read_hold) and settle_timeout_s.
  std::optional<Settle> settle(SettleCriterion dflt, const std::vector<std::string>& allowed,
                               bool use_defaults, bool read_hold = true);
  /// dwell_s (>= 0) into the step.
  void dwell(bool required);
  /// accel_dps2 (> 0, within the axis's max_accel_dps2) into the step.
  void accel(int axis);
};

/// A step kind: its name, the keys of its table ("kind" aside) and its parser.
struct StepPart {
  std::string_view kind;
  std::vector<std::string_view> keys;
  bool (*parse)(StepReader&);
};

const StepPart& rate_part();
const StepPart& position_part();
const StepPart& sine_part();
const StepPart& rest_part();
const StepPart& dwell_part();
const StepPart& wait_part();
const StepPart& ladder_part();
const StepPart& repeat_part();

/// The parts, in the order `kind`'s error message lists them.
const std::vector<const StepPart*>& step_parts();

/// The axis, acceleration and settle of a rate step, shared by `rate` and `ladder` (whose
/// settle_s may be per rung: read_hold false); nullopt when the axis is unusable.
std::optional<int> read_rate_motion(StepReader& in, bool read_hold);

/// Reads a `steps` array (the plan's, or a repeat's at `depth`) with the parts; a step that is
/// unusable is left out (its errors are reported).
std::vector<Node> read_steps(const StepEnv& env, const toml::array& steps,
                             const std::string& prefix, int depth);

}  // namespace fogrig::rig::plan::detail
