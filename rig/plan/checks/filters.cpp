// The filter registry's view of a plan's [[filters]]: which types exist, and whether a filter's
// parameters are ones it takes, with values it accepts (docs/plans.md, "Filters").
#include <string>
#include <vector>

#include "../toml_reader.hpp"
#include "fogrig/filters/params.hpp"
#include "fogrig/filters/registry.hpp"
#include "fogrig/rig/plan_loader.hpp"

namespace fogrig::rig::plan {

using detail::num;

const std::vector<std::string>& default_filter_types() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v;
    for (const auto n : filters::filter_names()) v.emplace_back(n);
    return v;
  }();
  return names;
}

std::vector<ParamIssue> check_with_registry(const FilterSpec& f, double fs_hz) {
  std::vector<ParamIssue> issues;
  filters::FilterParams base;
  if (fs_hz > 0.0) base.fs_hz = fs_hz;
  std::vector<std::string> known;
  for (const auto& [k, v] : filters::params_to_map(base)) known.push_back(k);
  bool each_ok = true;
  for (const auto& [key, value] : f.params) {
    if (key == "fs_hz") {
      issues.push_back({key, "the runner sets fs_hz from devices.gyro.rate_hz (" + num(fs_hz) +
                                 " Hz); leave it out"});
      each_ok = false;
      continue;
    }
    try {
      (void)filters::params_from_map({{key, value}}, base);
    } catch (const filters::ParamError& e) {
      std::string msg = e.what();
      const std::string prefix = "parameter '" + e.key() + "': ";  // we name the key already
      if (msg.rfind(prefix, 0) == 0) msg.erase(0, prefix.size());
      const std::string hint = detail::did_you_mean(key, known);
      if (msg.rfind("unknown parameter", 0) == 0 && !hint.empty()) msg = "unknown parameter" + hint;
      issues.push_back({e.key() == key ? key : e.key(), msg});
      each_ok = false;
    }
  }
  if (each_ok) {
    try {
      (void)filters::params_from_map(f.params, base);
    } catch (const filters::ParamError& e) {
      issues.push_back({f.params.count(e.key()) ? e.key() : std::string{}, e.what()});
    }
  }
  return issues;
}

}  // namespace fogrig::rig::plan
