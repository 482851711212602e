#pragma once
// The plan's steps as parsed, before the generators are unrolled (so each is checked once), and
// their expansion into the flat sequence the runner executes (docs/plans.md, "Generators").
// The step parsers (steps/) build the tree; expand() only reads it. Internal to rig/plan.
#include <cstdint>
#include <string>
#include <vector>

#include "fogrig/rig/plan.hpp"

namespace fogrig::rig::plan::detail {

/// One rate of a ladder, with the dwell and settle hold it runs with.
struct Rung {
  double rate_dps = 0.0;
  SourceRef where;
  double dwell_s = 0.0;
  double hold_s = 0.0;
};

/// A parsed step of the file: a plain step, a ladder (a rate step template and its rungs) or a
/// repeat (its children, `count` times).
struct Node {
  enum class Type : std::uint8_t { step, ladder, repeat } type = Type::step;
  Step step;  // a plain step, or the template of a ladder's rungs
  std::vector<Rung> rungs;
  bool mirror = false;
  bool alternate = false;
  double rest_s = 0.0;
  std::int64_t count = 1;
  std::vector<Node> children;
  SourceRef where;
  std::string name;  // "step 3" / "step 2.1"
};

/// How many steps `nodes` expand to, counted up to max_steps + 1 (a huge repeat count is not
/// multiplied out).
[[nodiscard]] std::size_t expanded_size(const std::vector<Node>& nodes, std::size_t max_steps);

/// Appends the expanded steps of `nodes` to `out`, each with its origin ("step 2.1 ladder rung
/// 3/16; step 2 repeat 1/3") ending in `suffix`.
void expand(const std::vector<Node>& nodes, const std::string& suffix, std::vector<Step>& out);

}  // namespace fogrig::rig::plan::detail
