// The step kinds a plan may use, and the walk over a `steps` array that hands each table to its
// kind's parser. The parts are listed here rather than registered by static objects in their
// files: rig is a static library, and the linker drops an object file nothing refers to.
#include <stdexcept>
#include <string>
#include <vector>

#include "step_part.hpp"

namespace fogrig::rig::plan::detail {
namespace {

const StepPart* find_part(const std::string& kind) {
  for (const StepPart* p : step_parts())
    if (p->kind == kind) return p;
  return nullptr;
}

const std::vector<std::string>& kind_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v;
    for (const StepPart* p : step_parts()) v.emplace_back(p->kind);
    return v;
  }();
  return names;
}

// A parser that reads a key its part does not list is a programming error: the list is what
// docs/plans.md and the unknown-key check are kept in step with.
void check_registered(const StepPart& part, const Section& s) {
  for (const auto& key : s.known()) {
    if (key == "kind") continue;
    bool listed = false;
    for (const auto k : part.keys) listed = listed || k == key;
    if (!listed)
      throw std::logic_error("plan step kind '" + std::string(part.kind) + "' reads key '" + key +
                             "', which its part does not list");
  }
}

}  // namespace

const std::vector<const StepPart*>& step_parts() {
  static const std::vector<const StepPart*> parts{&rate_part(),   &position_part(), &sine_part(),
                                                  &rest_part(),   &dwell_part(),    &wait_part(),
                                                  &ladder_part(), &repeat_part()};
  return parts;
}

std::vector<Node> read_steps(const StepEnv& env, const toml::array& steps,
                             const std::string& prefix, int depth) {
  std::vector<Node> out;
  for (std::size_t i = 0; i < steps.size(); ++i) {
    const toml::node& el = *steps.get(i);
    Node node;
    node.name = prefix + std::to_string(i + 1);
    node.where = ref(el.source(), env.path);
    const toml::table* t = el.as_table();
    if (!t) {
      env.rep.error(
          node.where,
          node.name + ": a step must be a table ([[steps]] or {kind = ...}), not " + type_name(el));
      continue;
    }
    Section s(env.rep, env.path, t, node.name);
    const auto kind = s.choice("kind", kind_names(), true);
    if (!kind) {
      s.allow("kind");
      continue;  // without a kind its keys mean nothing; one error is enough
    }
    const StepPart& part = *find_part(kind->v);
    Section ks(env.rep, env.path, t, node.name + " (" + kind->v + ")");
    ks.allow("kind");
    StepReader in(env, ks, node, depth);
    const bool ok = part.parse(in);
    check_registered(part, ks);
    ks.finish();
    if (ok) out.push_back(std::move(node));
  }
  return out;
}

}  // namespace fogrig::rig::plan::detail
