#include "cli_util.hpp"
#include "store_options.hpp"

#include <algorithm>
#include <cstdio>

#include "cli.hpp"
#include "fogrig/rig/run_analysis.hpp"

namespace fogrig::cli {

namespace store = rig::store;

void add_db_option(CLI::App& sub, std::string& path) {
  path = kDefaultDb;
  sub.add_option("--db", path, "Run database (SQLite)")->capture_default_str();
}

namespace {
// "run:12" -> "12"; an error message for anything that is not a run reference.
CLI::Validator run_ref_transform() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        const auto id = rig::analysis::parse_run_ref(text);
        if (!id) return "'" + text + "' is not a run id (give N or run:N, see `fogrig runs`)";
        text = std::to_string(*id);
        return {};
      },
      "RUN", "run reference");
}
}  // namespace

CLI::Option* add_run_option(CLI::App& sub, const std::string& name, store::RunId& run,
                            const std::string& description) {
  return sub.add_option(name, run, description)->transform(run_ref_transform());
}

CLI::Option* add_run_option(CLI::App& sub, const std::string& name,
                            std::optional<store::RunId>& run, const std::string& description) {
  return sub.add_option(name, run, description)->transform(run_ref_transform());
}

std::unique_ptr<store::RunStore> open_store(const std::string& path, bool write) {
  try {
    return std::make_unique<store::RunStore>(
        path, write ? store::RunStore::Open::existing : store::RunStore::Open::read_only);
  } catch (const std::system_error& e) {
    if (e.code() == store::store_errc::missing_database)
      throw Failure(kExitUsage, "no run database at '" + path +
                                    "' (give one with --db PATH; `fogrig run` creates it)");
    if (e.code().category() == store::store_category()) throw Failure(kExitUsage, store_message(e));
    throw;
  } catch (const std::runtime_error& e) {  // SQLite::Exception: unreadable, locked, corrupt
    throw Failure(kExitUsage, "cannot open run database '" + path + "': " + e.what());
  }
}

void require_run(store::RunStore& s, store::RunId run) {
  if (!s.has_run(run))
    throw Failure(kExitUsage,
                  "no run " + std::to_string(run) + " in '" + s.path() + "' (see `fogrig runs`)");
}

std::string display_time(const std::string& iso) {
  // 2024-05-01T12:00:00.123Z -> 2024-05-01 12:00:00
  if (iso.size() < 19) return iso;
  std::string s = iso.substr(0, 19);
  s[10] = ' ';
  return s;
}

std::string seconds_text(std::int64_t ns) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f", static_cast<double>(ns) / 1e9);
  return buf;
}

}  // namespace fogrig::cli
