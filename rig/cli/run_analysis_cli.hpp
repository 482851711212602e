#pragma once
/// What the commands on stored runs (allan RUN, calibrate RUN, segments, refilter) share:
/// opening the database and turning the analysis library's errors into exit codes.
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "fogrig/rig/run_analysis.hpp"

namespace fogrig::cli {

/// Runs `fn`; an AnalysisError becomes a Failure: exit 2 for a bad request (unknown run,
/// filter, segment, bad option), 1 for data that cannot give the result (too few segments).
void with_analysis_errors(const std::function<void()>& fn);

/// INPUT as a run reference ("12" or "run:12") when it is not an existing file; else empty.
std::optional<rig::store::RunId> run_ref_unless_file(const std::string& input);

/// A run reference or a usage Failure naming the argument.
rig::store::RunId require_run_ref(const std::string& input);

/// A number for a table cell: "%.4g", "-" for null.
std::string cell(const nlohmann::ordered_json& v);

}  // namespace fogrig::cli
