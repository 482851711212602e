// `fogrig run PLAN`: check the plan, connect the bench (or start fogrig-mock with --mock), run
// every step with the interlocks, record into the run store with live filtering, show progress.
#include <unistd.h>

#include <boost/asio/io_context.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <utility>  // before Asio: GCC 12 + C++20
#include <vector>

#include "cli.hpp"
#include "context.hpp"
#include "fogrig/drivers/input_checks.hpp"
#include "fogrig/rig/monitor.hpp"
#include "fogrig/rig/plan_loader.hpp"
#include "fogrig/rig/plan_timeline.hpp"
#include "fogrig/rig/progress_sink.hpp"
#include "fogrig/rig/runner.hpp"
#include "fogrig/rig/version.hpp"
#include "mock_bench.hpp"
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

drivers::TurntableOptions table_options(const plan::TableLink& t) {
  drivers::TurntableOptions o;
  o.word_order = t.word_order;
  o.response_timeout = t.response_timeout;
  o.poll_period = std::chrono::milliseconds(
      t.poll_hz > 0 ? static_cast<long long>(std::llround(1000.0 / t.poll_hz)) : 0);
  return o;
}

void run_plan(RunArgs a, Context& ctx) {
  if (a.monitor && a.monitor->empty()) a.monitor = kDefaultMonitorAddr;  // bare --monitor
  plan::Plan p = load_checked(a);
  if (!a.campaign.empty()) p.campaign = a.campaign;
  if (!(a.speed > 0.0) || !std::isfinite(a.speed)) throw Failure(kExitUsage, "--speed must be > 0");
  if (a.mock && (!a.table_tcp.empty() || !a.gyro_port.empty()))
    throw Failure(kExitUsage, "--mock starts its own bench: drop --table / --gyro");
  if (!a.mock_config.empty()) {  // fogrig-mock reads it; refused here before anything starts
    try {
      ::close(input::open_regular(a.mock_config, input::kMaxTomlBytes));
    } catch (const input::DocumentError& e) {
      throw Failure(kExitUsage, std::string("--mock-config: ") + e.what());
    }
  }

  // The live monitor (`--monitor [ADDR]`) binds first: a malformed, busy or unusable address is
  // refused before the database is created or the mock started, and before anything moves. It
  // is fed on this io_context (a LiveSink) but serves the web clients from its own thread and
  // workers, so no client can delay acquisition (its limits: docs/monitor.md, "Limits"); it
  // accepts once started, below.
  boost::asio::io_context io;
  std::unique_ptr<rig::Monitor> monitor;
  if (a.monitor) {
    rig::MonitorOptions mo;
    mo.listen = *a.monitor;
    mo.db_path = a.db;
    try {
      monitor = std::make_unique<rig::Monitor>(io, mo);
    } catch (const std::exception& e) {
      throw Failure(kExitUsage, "--monitor " + *a.monitor + ": " + e.what());
    }
  }

  // Open the database (and find where a resume continues) before anything is started.
  std::unique_ptr<store::RunStore> st;
  try {
    st = std::make_unique<store::RunStore>(a.db, store::RunStore::Open::create,
                                           migration_progress(a.db));
  } catch (const std::system_error& e) {
    throw Failure(kExitUsage, store_message(e));
  } catch (const std::runtime_error& e) {
    throw Failure(kExitUsage, "cannot open run database '" + a.db + "': " + e.what());
  }
  // Runs left `running` by a writer that died (SIGKILL, power cut) are marked first.
  for (const auto& i : st->recover().interrupted)
    std::fprintf(stderr, "note: run %lld was left running by a dead writer: marked interrupted\n",
                 static_cast<long long>(i.run_id));
  rig::RunnerOptions ro;
  ro.speed = a.speed;
  ro.software_version = fogrig::version();
  ro.git_revision = fogrig::git_revision();
  if (a.resume) {
    require_run(*st, *a.resume);
    try {
      ro.first_step = rig::resume_step(*st, *a.resume, p);
    } catch (const std::invalid_argument& e) {
      throw Failure(kExitUsage, std::string("--resume: ") + e.what());
    }
    if (ro.first_step >= p.steps.size())
      throw Failure(kExitUsage, "--resume: run " + std::to_string(*a.resume) +
                                    " completed every step; nothing to resume");
    ro.resume_of = *a.resume;
    if (st->run(*a.resume).plan_text != p.text)
      std::fprintf(stderr, "warning: %s differs from the plan run %lld recorded\n", a.file.c_str(),
                   static_cast<long long>(*a.resume));
  }

  // The bench: fogrig-mock (stopped by its destructor whatever happens) or the plan's devices.
  std::unique_ptr<MockBench> mock;
  plan::EndpointOverrides ov;
  if (a.mock) {
    MockBench::Options mo;
    mo.speed = a.speed;
    mo.config = a.mock_config;
    mo.truth = a.mock_truth;
    mock = std::make_unique<MockBench>(mo);
    ov.table_tcp = mock->table_tcp();
    ov.gyro_port = mock->fog_pty();
    std::printf("mock bench: fogrig-mock pid %d, table %s, gyro %s, speed x%g\n",
                static_cast<int>(mock->pid()), mock->table_tcp().c_str(), mock->fog_pty().c_str(),
                a.speed);
  }
  if (!a.table_tcp.empty()) ov.table_tcp = a.table_tcp;
  if (!a.gyro_port.empty()) ov.gyro_port = a.gyro_port;
  try {
    plan::apply_overrides(p, ov);
  } catch (const std::invalid_argument& e) {
    throw Failure(kExitUsage, e.what());
  }
  bool bad_devices = false;
  for (const auto& d : plan::check_devices(p)) {
    std::fprintf(stderr, "%s\n", plan::format(d).c_str());
    bad_devices = bad_devices || d.severity == plan::Severity::error;
  }
  if (bad_devices) throw Failure(kExitUsage, "the devices do not fit the plan: nothing was moved");

  auto table =
      ctx.make_turntable(io, rig::table_endpoint(p.devices.table), table_options(p.devices.table));
  drivers::GyroEndpoint ge;
  ge.port = p.devices.gyro.port;
  ge.baud = p.devices.gyro.baud;
  drivers::GyroOptions go;
  go.link = p.devices.gyro.link;
  go.configure = p.devices.gyro.configure;
  go.stall_timeout = p.devices.gyro.stall_timeout;
  // The frames must come at the plan's rate_hz (a delta-angle stream is scaled by it, dwells
  // count samples at it): measured at connect, the run refused before anything moves when not.
  go.rate_check = drivers::GyroOptions::RateCheck::refuse;
  // Device time: rates measured are divided by it, the stall timeout is wall = timeout / speed
  // (>= 50 ms), and a stall's lost frames are counted at rate x speed.
  go.device_speed = a.speed;
  auto gyro = ctx.make_gyroscope(io, ge, go);

  const bool tty = ::isatty(STDOUT_FILENO) == 1;
  rig::ProgressSink progress(stdout, tty && !a.quiet);
  ro.sinks.push_back(&progress);

  if (monitor) {
    monitor->start();
    std::printf("monitor: %s\n", monitor->url().c_str());
    std::fflush(stdout);
    ro.sinks.push_back(monitor.get());
  }

  const auto tl = plan::compute_timeline(p);
  std::optional<rig::RunOutcome> outcome;
  {
    rig::Runner runner(io, p, *table, *gyro, *st, ro);
    // The progress sink prints "run ID: plan ..." as soon as the run exists.
    // Device time (the experiment's); wall time differs only with --speed.
    const auto expected = tl.remaining(ro.first_step, Seconds{0.0});
    std::string steps;
    if (ro.first_step > 0)
      steps = " (steps " + std::to_string(ro.first_step + 1) + "-" +
              std::to_string(p.steps.size()) + " of " + std::to_string(p.steps.size()) + ")";
    std::string wall;
    if (a.speed != 1.0)
      wall = ", ~" + plan::format_duration(expected / a.speed) + " wall time at x" +
             plan::format_number(a.speed);
    std::printf("database %s, plan %s, expected %s of device time%s%s\n", a.db.c_str(),
                a.file.c_str(), plan::format_duration(expected).c_str(), steps.c_str(),
                wall.c_str());
    outcome = runner.run();
    if (monitor) monitor->stop();
  }
  // Let the drivers' last handlers run, then drop them before the mock goes.
  io.restart();
  io.poll();
  gyro.reset();
  table.reset();
  if (mock) mock->stop();

  const auto& o = *outcome;
  std::printf(
      "summary: run %lld %s%s%s\n  samples stored %llu, frames lost %llu, steps completed "
      "%llu/%zu, "
      "wall time %.1f s, table stop %s\n",
      static_cast<long long>(o.run_id), store::to_string(o.status), o.reason.empty() ? "" : ": ",
      o.reason.c_str(), static_cast<unsigned long long>(o.samples_stored),
      static_cast<unsigned long long>(o.frames_lost),
      static_cast<unsigned long long>(o.steps_completed), p.steps.size() - ro.first_step, o.wall_s,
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
