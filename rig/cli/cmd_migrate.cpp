// `fogrig migrate`: brings a run database to this fogrig's schema (docs/schema.md, "Migrations").
// Readers never migrate (they read an older schema as it is); writers (`run`, `recover`,
// `refilter`) migrate when they open the file; this command does it on its own, e.g. before
// giving the file to readers that then see the kept counts of schema 3.
#include <chrono>
#include <cstdio>
#include <memory>
#include <string>

#include "cli.hpp"
#include "store_options.hpp"

namespace fogrig::cli {
namespace {

struct MigrateOptions {
  std::string db;
};

void run_migrate(const MigrateOptions& o) {
  int before = 0;
  {
    auto r = open_store(o.db);  // read-only: which schema the file has, before anything changes
    before = r->schema_version();
  }
  if (before >= rig::store::kSchemaVersion) {
    std::printf("'%s': schema %d, up to date\n", o.db.c_str(), before);
    return;
  }
  // Computing the kept counts of existing runs reads every row once: minutes for a day at 1 kHz.
  std::fprintf(stderr, "migrating '%s' from schema %d to %d ...\n", o.db.c_str(), before,
               rig::store::kSchemaVersion);
  const auto t0 = std::chrono::steady_clock::now();
  auto s = open_store(o.db, /*write=*/true);  // a writer's open migrates, one transaction a step
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("'%s': schema %d -> %d (%.1f s)\n", o.db.c_str(), before, s->schema_version(), secs);
}

}  // namespace

void add_migrate_command(CLI::App& app, Context&) {
  auto o = std::make_shared<MigrateOptions>();
  auto* sub = app.add_subcommand("migrate", "Bring a run database to this fogrig's schema");
  add_db_option(*sub, o->db);
  sub->footer(
      "Each step runs in one transaction: interrupted, the file stays at the last completed\n"
      "version and migrate is simply run again. Readers (runs, show, serve, the analyses)\n"
      "never migrate; writers (run, recover, refilter) do when they open the file.\n"
      "Exit status: 0, 2 for a missing, foreign or newer database.");
  sub->callback([o] { run_migrate(*o); });
}

}  // namespace fogrig::cli
