// `fogrig run PLAN`: check the plan, connect the bench (or start fogrig-mock with --mock), run
// every step with the interlocks, record into the run store with live filtering, show progress.
#include <unistd.h>

#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <utility>  // before Asio: GCC 12 + C++20
#include <vector>

#include "cli.hpp"
#include "context.hpp"
#include "fogrig/rig/plan_loader.hpp"
#include "fogrig/rig/plan_timeline.hpp"
#include "fogrig/rig/progress_sink.hpp"
#include "fogrig/rig/session.hpp"
#include "store_options.hpp"

namespace fogrig::cli {
namespace {

namespace plan = rig::plan;
namespace store = rig::store;

struct RunArgs {
  std::string file;
  std::string db;
  bool mock = false;
  double speed = 1.0;
  std::string campaign;
  std::optional<std::string> monitor;  ///< --monitor [ADDR]; the web monitor's address
  std::optional<store::RunId> resume;
  std::string table_tcp;    ///< --table HOST:PORT
  std::string gyro_port;    ///< --gyro PATH
  std::string table_device;  ///< --table-device SPEC
  std::string gyro_device;  ///< --gyro-device FILE
  std::string mock_config;  ///< --mock-config FILE
  std::string mock_truth;   ///< --mock-truth FILE
  bool quiet = false;
};

/// The address the monitor listens on when --monitor is given without one.
constexpr const char* kDefaultMonitorAddr = "127.0.0.1:8080";

plan::Plan load_checked(const RunArgs& a) {
  plan::LoadResult r;
  try {
    r = plan::load_plan_file(a.file);
  } catch (const std::system_error& e) {
    throw Failure(kExitUsage, e.what());
  }
  for (const auto& d : r.diagnostics) std::fprintf(stderr, "%s\n", plan::format(d).c_str());
  if (!r.ok()) {
    const auto n = r.error_count();
    throw Failure(kExitUsage, a.file + " is not a valid plan (" + std::to_string(n) + " error" +
                                  (n == 1 ? "" : "s") + "): nothing was started or moved");
  }
  return std::move(*r.plan);
}

void run_plan(RunArgs a, Context& ctx) {
  if (a.monitor && a.monitor->empty()) a.monitor = kDefaultMonitorAddr;  // bare --monitor
  plan::Plan p = load_checked(a);
  // The setup (monitor, database, recovery, resume, mock, endpoints, devices) is the library's
  // (rig::Session); a refusal there is a usage error (exit 2), a mock that does not start exit 1.
  rig::SessionOverrides so;
  so.plan_file = a.file;
  so.db_path = a.db;
  so.campaign = a.campaign;
  so.speed = a.speed;
  so.mock = a.mock;
  so.mock_config = a.mock_config;
  so.mock_truth = a.mock_truth;
  so.table_tcp = a.table_tcp;
  so.gyro_port = a.gyro_port;
  so.table_device = a.table_device;
  so.gyro_device = a.gyro_device;
  so.monitor = a.monitor;
  so.resume = a.resume;
  so.migration_progress = migration_progress(a.db);
  std::unique_ptr<rig::Session> session;
  try {
    session = rig::Session::open(std::move(p), so, ctx);
  } catch (const rig::SessionError& e) {
    throw Failure(e.kind() == rig::SessionError::Kind::input ? kExitUsage : kExitFailure,
                  e.what());
  }
  const auto& sp = session->plan();
  const auto& ro = session->runner_options();

  const bool tty = ::isatty(STDOUT_FILENO) == 1;
  rig::ProgressSink progress(stdout, tty && !a.quiet);

  const auto tl = plan::compute_timeline(sp);
  // The progress sink prints "run ID: plan ..." as soon as the run exists; before, once the
  // runner is made, what is about to run. Device time (the experiment's); wall time differs
  // only with --speed.
  const auto announce = [&] {
    const auto expected = tl.remaining(ro.first_step, Seconds{0.0});
    std::string steps;
    if (ro.first_step > 0)
      steps = " (steps " + std::to_string(ro.first_step + 1) + "-" +
              std::to_string(sp.steps.size()) + " of " + std::to_string(sp.steps.size()) + ")";
    std::string wall;
    if (a.speed != 1.0)
      wall = ", ~" + plan::format_duration(expected / a.speed) + " wall time at x" +
             plan::format_number(a.speed);
    std::printf("database %s, plan %s, expected %s of device time%s%s\n", a.db.c_str(),
                a.file.c_str(), plan::format_duration(expected).c_str(), steps.c_str(),
                wall.c_str());
  };
  const auto outcome = session->run({&progress}, announce);

  const auto& o = outcome;
  std::printf(
      "summary: run %lld %s%s%s\n  samples stored %llu, frames lost %llu, steps completed "
      "%llu/%zu, "
      "wall time %.1f s, table stop %s\n",
      static_cast<long long>(o.run_id), store::to_string(o.status), o.reason.empty() ? "" : ": ",
      o.reason.c_str(), static_cast<unsigned long long>(o.samples_stored),
      static_cast<unsigned long long>(o.frames_lost),
      static_cast<unsigned long long>(o.steps_completed), sp.steps.size() - ro.first_step, o.wall_s,
      o.table_stopped_verified ? "verified"
      : o.table_connected      ? "NOT verified (see the events)"
                               : "not needed (never connected)");
  std::printf("  not stored: %llu samples, %llu other rows; gaps %llu, stalls without loss %llu\n",
              static_cast<unsigned long long>(o.samples_not_stored),
              static_cast<unsigned long long>(o.rows_not_stored),
              static_cast<unsigned long long>(o.gaps),
              static_cast<unsigned long long>(o.stalls_without_loss));
  if (!o.status_written)
    std::printf(
        "  the run's final status could not be written (see the reason); it stays `running` "
        "until `fogrig recover --db %s` marks it interrupted\n",
        a.db.c_str());
  std::printf("  look at it: fogrig show %lld --db %s\n", static_cast<long long>(o.run_id),
              a.db.c_str());
  std::fflush(stdout);
  if (o.status != store::RunStatus::completed)
    throw Failure(kExitFailure,
                  "run " + std::to_string(o.run_id) + " " + store::to_string(o.status) + ": " +
                      o.reason +
                      (o.last_completed_step || ro.first_step > 0
                           ? " (continue with --resume " + std::to_string(o.run_id) + ")"
                           : ""));
}

}  // namespace

void add_run_command(CLI::App& app, Context& ctx) {
  auto a = std::make_shared<RunArgs>();
  auto* sub = app.add_subcommand("run", "Run an experiment plan on the bench and record it");
  sub->add_option("PLAN", a->file, "Plan file (TOML), e.g. experiments/demo.toml")->required();
  add_db_option(*sub, a->db);
  sub->add_flag("--mock", a->mock,
                "Start fogrig-mock (next to fogrig) and run against it; it is stopped at the end");
  sub->add_option("--speed", a->speed,
                  "Device speed: fogrig-mock's simulated-time factor (passed to it with --mock; "
                  "0.001 .. 100000, as fogrig-mock takes it)")
      ->check(number_in(1e-3, 1e5))
      ->capture_default_str();
  sub->add_option("--campaign", a->campaign, "Campaign name (default: the plan's)");
  sub->add_option("--monitor", a->monitor, "Serve the live monitor on ADDR (HOST:PORT)")
      ->expected(0, 1)
      ->default_str(kDefaultMonitorAddr);
  add_run_option(*sub, "--resume", a->resume,
                 "Continue aborted run RUN from the step after its last completed one (a new "
                 "run linked to it by resume_of)");
  sub->add_option("--table", a->table_tcp, "Table at HOST:PORT (Modbus TCP) instead of the plan's");
  sub->add_option("--gyro", a->gyro_port, "Gyro serial port / pty instead of the plan's");
  sub->add_option("--table-device", a->table_device,
                  "Table map description (a shipped name or a file; docs/devices.md) instead of "
                  "the plan's [table] device");
  sub->add_option("--gyro-device", a->gyro_device,
                  "Gyro frame description (a shipped name or a file; docs/devices.md) instead of "
                  "the plan's; --mock serves it too");
  sub->add_option("--mock-config", a->mock_config, "With --mock: fogrig-mock --config FILE");
  sub->add_option("--mock-truth", a->mock_truth, "With --mock: fogrig-mock --truth FILE");
  sub->add_flag("-q,--quiet", a->quiet, "No in-place progress line (plain log lines)");
  sub->footer(
      "The plan is checked first; an invalid plan is refused (exit 2) before anything moves.\n"
      "Ctrl-C / SIGTERM abort: the table is stopped and the run marked aborted.\n"
      "Exit status: 0 completed, 1 aborted or failed, 2 bad plan or arguments.");
  sub->callback([a, &ctx] { run_plan(*a, ctx); });
}

}  // namespace fogrig::cli
