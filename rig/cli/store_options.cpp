#include "cli_util.hpp"
#include "store_options.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <memory>

#include "cli.hpp"
#include "fogrig/rig/run_analysis.hpp"

namespace fogrig::cli {

namespace store = rig::store;

void add_db_option(CLI::App& sub, std::string& path) {
  path = kDefaultDb;
  sub.add_option("--db", path, "Run database (SQLite)")->capture_default_str();
}

store::MigrationProgress migration_progress(const std::string& path) {
  if (isatty(STDERR_FILENO) == 0) return {};
  // One line, redrawn at most 4 times a second: a day at 1 kHz is minutes of counting.
  auto last = std::make_shared<std::chrono::steady_clock::time_point>();
  const auto t0 = std::chrono::steady_clock::now();
  return [path, last, t0](std::int64_t done, std::int64_t total) {
    const auto now = std::chrono::steady_clock::now();
    if (done < total && now - *last < std::chrono::milliseconds(250)) return;
    *last = now;
    std::fprintf(stderr, "\rmigrating '%s': %3.0f %% (%.1f of %.1f M rows), %.0f s%s", path.c_str(),
                 total > 0 ? 100.0 * static_cast<double>(done) / total : 100.0,
                 static_cast<double>(done) / 1e6, static_cast<double>(total) / 1e6,
                 std::chrono::duration<double>(now - t0).count(), done >= total ? "\n" : "");
    std::fflush(stderr);
  };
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
        path, write ? store::RunStore::Open::existing : store::RunStore::Open::read_only,
        write ? migration_progress(path) : store::MigrationProgress{});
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
