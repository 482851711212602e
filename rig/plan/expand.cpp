#include "expand.hpp"

#include <algorithm>
#include <utility>

namespace fogrig::rig::plan::detail {

std::size_t expanded_size(const std::vector<Node>& nodes, std::size_t max_steps) {
  std::size_t n = 0;
  const std::size_t cap = max_steps + 1;
  for (const Node& node : nodes) {
    std::size_t k = 1;
    if (node.type == Node::Type::ladder) {
      std::size_t rungs = 0;
      for (const Rung& r : node.rungs) rungs += (node.mirror && r.rate_dps != 0.0) ? 2 : 1;
      k = rungs * (node.rest_s > 0.0 ? 2 : 1);
    } else if (node.type == Node::Type::repeat) {
      const std::size_t inner = expanded_size(node.children, max_steps);
      const auto count = static_cast<std::size_t>(node.count);
      k = inner != 0 && count > cap / inner ? cap : inner * count;
    }
    n = std::min(cap, n + k);
  }
  return n;
}

void expand(const std::vector<Node>& nodes, const std::string& suffix, std::vector<Step>& out) {
  for (const Node& node : nodes) {
    switch (node.type) {
      case Node::Type::step: {
        Step st = node.step;
        st.origin = node.name + suffix;
        out.push_back(std::move(st));
        break;
      }
      case Node::Type::ladder: {
        std::vector<std::pair<const Rung*, double>> order;  // rung, sign
        for (const Rung& r : node.rungs) {
          order.emplace_back(&r, 1.0);
          if (node.mirror && node.alternate && r.rate_dps != 0.0) order.emplace_back(&r, -1.0);
        }
        if (node.mirror && !node.alternate)
          for (const Rung& r : node.rungs)
            if (r.rate_dps != 0.0) order.emplace_back(&r, -1.0);
        const std::size_t m = order.size();
        for (std::size_t j = 0; j < m; ++j) {
          const auto& [r, sign] = order[j];
          Step st = node.step;
          st.rate = DegPerSec{sign * r->rate_dps};
          st.dwell = Seconds{r->dwell_s};
          st.settle.hold = Seconds{r->hold_s};
          st.where = r->where;
          const std::string rung =
              " ladder rung " + std::to_string(j + 1) + "/" + std::to_string(m);
          st.origin = node.name + rung + suffix;
          out.push_back(st);
          if (node.rest_s > 0.0) {
            Step rest = node.step;
            rest.kind = StepKind::rest;
            rest.axis = 0;
            rest.rate = DegPerSec{0.0};
            rest.dwell = Seconds{node.rest_s};
            rest.settle.hold = Seconds{r->hold_s};
            rest.where = node.where;
            rest.origin = node.name + " rest after" + rung + suffix;
            out.push_back(std::move(rest));
          }
        }
        break;
      }
      case Node::Type::repeat:
        for (std::int64_t k = 1; k <= node.count; ++k) {
          const std::string inner = "; " + node.name + " repeat " + std::to_string(k) + "/" +
                                    std::to_string(node.count) +
                                    (node.step.label.empty() ? "" : " [" + node.step.label + "]");
          expand(node.children, inner + suffix, out);
        }
        break;
    }
  }
}

}  // namespace fogrig::rig::plan::detail
