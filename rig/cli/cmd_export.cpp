// `fogrig export RUN [--csv DIR]`: a run's rows as CSV files, one per table.
#include <cstdio>
#include <memory>
#include <string>

#include "cli.hpp"
#include "store_options.hpp"

namespace fogrig::cli {
namespace {

namespace store = rig::store;

struct ExportOptions {
  std::string db;
  store::RunId run = 0;
  std::string dir;
  bool force = false;
};

void run_export(const ExportOptions& o) {
  auto s = open_store(o.db);
  require_run(*s, o.run);
  const std::string dir = o.dir.empty() ? "run-" + std::to_string(o.run) : o.dir;
  std::vector<store::ExportedFile> files;
  try {
    files = s->export_csv(o.run, dir, o.force);
  } catch (const std::system_error& e) {
    throw Failure(kExitUsage, store_message(e));
  } catch (const std::runtime_error& e) {  // SQLite: a corrupt or unreadable database
    throw Failure(kExitFailure, "cannot export run " + std::to_string(o.run) + " of '" + o.db +
                                    "': " + e.what() + "; nothing was written");
  }
  for (const auto& f : files)
    std::printf("%s: %lld rows\n", f.path.c_str(), static_cast<long long>(f.rows));
}

}  // namespace

void add_export_command(CLI::App& app, Context&) {
  auto o = std::make_shared<ExportOptions>();
  auto* sub = app.add_subcommand("export", "Export a run as CSV files, one per table");
  add_run_option(*sub, "RUN", o->run, "Run id: N or run:N (see `fogrig runs`)")->required();
  add_db_option(*sub, o->db);
  sub->add_option("--csv", o->dir,
                  "Directory for the CSV files (default: run-RUN, created if missing)");
  sub->add_flag("--force", o->force, "Overwrite CSV files already in the directory");
  sub->footer(
      "Writes runs.csv, run_filters.csv, segments.csv, samples.csv, filtered_samples.csv,\n"
      "table_telemetry.csv, events.csv and analysis_results.csv with the run's rows; the columns\n"
      "are the tables' (docs/schema.md), NULL is an empty field. Existing files are never\n"
      "overwritten without --force. All or nothing: the files are written into a temporary folder\n"
      "and moved into place when complete. Exit status: 0; 1 when the database cannot be read\n"
      "(e.g. corrupt: nothing is written); 2 for a missing database, an unknown run or an\n"
      "unusable directory.");
  sub->callback([o] { run_export(*o); });
}

}  // namespace fogrig::cli
