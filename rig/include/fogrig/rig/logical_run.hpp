#pragma once
/// One logical run: a run and its resumptions. `fogrig run --resume RUN` records the rest of the
/// plan as a new run linked by `runs.resume_of`; the runs so linked (in either direction,
/// transitively) are one experiment, which the campaign statistics, `fogrig show` and the report
/// treat as one (docs/schema.md, "runs").
#include <vector>

#include "fogrig/rig/store_types.hpp"

namespace fogrig::rig::store {

struct LogicalRun {
  RunId root = 0;           ///< the member that resumes no other member (the first run)
  std::vector<RunId> runs;  ///< every member, in run-id order (root first)
  RunStatus status = RunStatus::running;  ///< the status of the newest member
  [[nodiscard]] bool single() const noexcept { return runs.size() <= 1; }
};

/// The logical run `run` belongs to, from the list of every run of the database
/// (RunStore::list_runs()). A run that is not in `all` is a logical run of its own.
[[nodiscard]] LogicalRun logical_run(const std::vector<RunInfo>& all, RunId run);

/// `runs` grouped into logical runs (each group's members taken from `all`, so a resumption
/// outside `runs` still belongs to its group), in the order of their roots.
[[nodiscard]] std::vector<LogicalRun> logical_runs(const std::vector<RunInfo>& all,
                                                   const std::vector<RunId>& runs);

}  // namespace fogrig::rig::store
