// `kind = "repeat"`: its nested steps, `count` times; expand() unrolls it (docs/plans.md,
// "Generators").
#include <string>

#include "step_part.hpp"

namespace fogrig::rig::plan::detail {
namespace {

constexpr int kMaxRepeatDepth = 8;

bool parse_repeat(StepReader& in) {
  Section& ks = in.s;
  Node& node = in.node;
  bool ok = true;
  node.type = Node::Type::repeat;
  if (auto c = ks.integer("count", true)) {
    if (c->v < 1) {
      in.rep.error(c->where, ks.context() + ": 'count' must be >= 1");
      ok = false;
    }
    node.count = c->v;
  } else {
    ok = false;
  }
  if (auto l = ks.string("label")) node.step.label = l->v;
  if (const toml::array* sub = ks.array("steps", true)) {
    if (sub->empty()) in.rep.error(ks.where_of(*sub), ks.context() + ": 'steps' is empty");
    if (in.depth >= kMaxRepeatDepth) {
      in.rep.error(node.where, ks.context() + ": repeats nested deeper than 8 levels");
      ok = false;
    } else {
      node.children = read_steps(in.env, *sub, node.name + ".", in.depth + 1);
    }
  } else {
    ok = false;
  }
  return ok;
}

}  // namespace

const StepPart& repeat_part() {
  static const StepPart part{"repeat", {"count", "label", "steps"}, parse_repeat};
  return part;
}

}  // namespace fogrig::rig::plan::detail
