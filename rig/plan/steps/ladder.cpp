// `kind = "ladder"`: a rate step per entry of rates_dps, optionally mirrored (alternating) and
// followed by rests; expand() unrolls it (docs/plans.md, "Generators").
#include <string>

#include "step_part.hpp"

namespace fogrig::rig::plan::detail {
namespace {

bool parse_ladder(StepReader& in) {
  in.begin();
  const auto axis = read_rate_motion(in, false);
  if (!axis) return false;
  in.node.type = Node::Type::ladder;
  const toml::array* rates = in.s.array("rates_dps", true);
  if (!rates) return false;
  if (rates->empty()) {
    in.rep.error(in.s.where_of(*rates), in.ctx + ": 'rates_dps' is empty");
    return false;
  }
  for (std::size_t i = 0; i < rates->size(); ++i) {
    const toml::node& el = *rates->get(i);
    const auto v =
        as_number(in.rep, in.env.path, el, in.ctx + ": rates_dps[" + std::to_string(i) + "]");
    if (!v) {
      in.ok = false;
      continue;
    }
    const auto at = ref(el.source(), in.env.path);
    in.ok =
        in.check_rate(*axis, *v, at, in.ctx + ": rates_dps[" + std::to_string(i) + "]") && in.ok;
    in.node.rungs.push_back({*v, at, 0.0, in.st.settle.hold.count()});
  }
  // dwell_s and settle_s: one number for every rung, or one per entry of rates_dps.
  auto per_rung = [&](std::string_view key, const std::optional<Val<double>>& fallback,
                      bool required, auto&& set) {
    if (const toml::node* n = in.s.node(key); n && n->is_array()) {
      const auto& a = *n->as_array();
      if (a.size() != rates->size()) {
        in.rep.error(in.s.where_of(a),
                     in.ctx + ": '" + std::string(key) + "' has " + std::to_string(a.size()) +
                         " entries but rates_dps has " + std::to_string(rates->size()));
        in.ok = false;
        return;
      }
      for (std::size_t i = 0; i < a.size() && i < in.node.rungs.size(); ++i) {
        const auto v = as_number(in.rep, in.env.path, *a.get(i),
                                 in.ctx + ": " + std::string(key) + "[" + std::to_string(i) + "]");
        if (!v || *v < 0.0) {
          if (v)
            in.rep.error(ref(a.get(i)->source(), in.env.path),
                         in.ctx + ": '" + std::string(key) + "' must be >= 0");
          in.ok = false;
          continue;
        }
        set(in.node.rungs[i], *v);
      }
    } else if (auto r = in.resolved(key, fallback, required)) {
      if (r->v < 0.0) {
        in.rep.error(r->where, in.ctx + ": '" + std::string(key) + "' must be >= 0");
        in.ok = false;
      }
      for (auto& rung : in.node.rungs) set(rung, r->v);
    } else if (required) {
      in.ok = false;
    }
  };
  per_rung("dwell_s", in.env.defaults.dwell_s, true, [](Rung& r, double v) { r.dwell_s = v; });
  per_rung("settle_s", in.env.defaults.settle_s, false, [](Rung& r, double v) { r.hold_s = v; });
  if (auto m = in.s.boolean("mirror")) in.node.mirror = m->v;
  if (auto a = in.s.boolean("alternate")) {
    in.node.alternate = a->v;
    if (a->v && !in.node.mirror)
      in.rep.warning(a->where, in.ctx + ": 'alternate' has no effect without mirror = true");
  }
  if (auto r = in.s.number("rest_s")) {
    if (r->v < 0.0) {
      in.rep.error(r->where, in.ctx + ": 'rest_s' must be >= 0");
      in.ok = false;
    }
    in.node.rest_s = r->v;
  }
  return in.ok;
}

}  // namespace

const StepPart& ladder_part() {
  static const StepPart part{
      "ladder",
      {"label", "axis", "accel_dps2", "settle", "settle_s", "settle_timeout_s", "rates_dps",
       "dwell_s", "mirror", "alternate", "rest_s"},
      parse_ladder};
  return part;
}

}  // namespace fogrig::rig::plan::detail
