#include "fogrig/rig/logical_run.hpp"

#include <algorithm>
#include <map>

namespace fogrig::rig::store {

namespace {

// Union-find over the resume_of links; the representative is the smallest run id.
std::map<RunId, RunId> groups(const std::vector<RunInfo>& all) {
  std::map<RunId, RunId> parent;
  for (const auto& r : all) parent.emplace(r.run_id, r.run_id);
  const auto find = [&](RunId x) {
    while (parent.at(x) != x) x = parent.at(x) = parent.at(parent.at(x));
    return x;
  };
  for (const auto& r : all) {
    if (!r.resume_of || !parent.contains(*r.resume_of)) continue;
    const RunId a = find(r.run_id), b = find(*r.resume_of);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  }
  for (auto& [id, p] : parent) p = find(id);
  return parent;
}

LogicalRun members(const std::vector<RunInfo>& all, const std::map<RunId, RunId>& g, RunId rep) {
  LogicalRun lr;
  const RunInfo* newest = nullptr;
  for (const auto& r : all) {
    if (g.at(r.run_id) != rep) continue;
    lr.runs.push_back(r.run_id);
    if (!newest || r.run_id > newest->run_id) newest = &r;
  }
  std::sort(lr.runs.begin(), lr.runs.end());
  lr.root = lr.runs.front();
  for (const auto& r : all)
    if (g.at(r.run_id) == rep && !r.resume_of) lr.root = r.run_id;
  lr.status = newest->status;
  return lr;
}

}  // namespace

LogicalRun logical_run(const std::vector<RunInfo>& all, RunId run) {
  const auto g = groups(all);
  const auto it = g.find(run);
  if (it == g.end()) return {run, {run}, RunStatus::running};
  return members(all, g, it->second);
}

std::vector<LogicalRun> logical_runs(const std::vector<RunInfo>& all,
                                     const std::vector<RunId>& runs) {
  const auto g = groups(all);
  std::vector<LogicalRun> out;
  std::vector<RunId> seen;
  for (const RunId r : runs) {
    const auto it = g.find(r);
    const RunId rep = it == g.end() ? r : it->second;
    if (std::find(seen.begin(), seen.end(), rep) != seen.end()) continue;
    seen.push_back(rep);
    out.push_back(it == g.end() ? LogicalRun{r, {r}, RunStatus::running} : members(all, g, rep));
  }
  std::sort(out.begin(), out.end(),
            [](const LogicalRun& a, const LogicalRun& b) { return a.root < b.root; });
  return out;
}

}  // namespace fogrig::rig::store
