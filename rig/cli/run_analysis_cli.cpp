#include "run_analysis_cli.hpp"

#include <cstdio>
#include <filesystem>

#include "cli.hpp"

namespace fogrig::cli {

void with_analysis_errors(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const rig::analysis::AnalysisError& e) {
    throw Failure(
        e.kind() == rig::analysis::AnalysisError::Kind::bad_request ? kExitUsage : kExitFailure,
        e.what());
  }
}

std::optional<rig::store::RunId> run_ref_unless_file(const std::string& input) {
  std::error_code ec;
  if (std::filesystem::exists(input, ec)) return std::nullopt;
  return rig::analysis::parse_run_ref(input);
}

rig::store::RunId require_run_ref(const std::string& input) {
  const auto r = rig::analysis::parse_run_ref(input);
  if (!r) throw Failure(kExitUsage, "'" + input + "' is not a run id (give N or run:N)");
  return *r;
}

std::string cell(const nlohmann::ordered_json& v) {
  if (!v.is_number()) return "-";
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", v.get<double>());
  return b;
}

}  // namespace fogrig::cli
