#pragma once
/// A run's session: everything `fogrig run` sets up around the runner (runner.hpp), in the order
/// that keeps a refusal harmless, and takes down in the reverse order:
///
///   the live monitor binds (its address is refused before anything else exists) -> the run
///   database is opened or created -> runs left `running` by a dead writer are marked
///   interrupted -> a resume finds its first step -> fogrig-mock starts (with `mock`) -> the
///   endpoints are mapped (the mock's, or the overrides', onto the plan's devices) and the
///   devices re-checked -> the table and the gyro are made -> the monitor starts serving
///
/// then run() runs the plan once and stops the monitor, drops the devices and stops the mock.
/// A Session is what a test needs to run a plan as `fogrig run` does, with fake devices or the
/// mock (tests/rig/session_test.cpp).
///
/// Messages: the notes and warnings `fogrig run` prints (a run marked interrupted, a resume of a
/// changed plan, the device checks) go to `err`, the bench lines ("mock bench: ...",
/// "monitor: URL") to `out`, as they happen. Errors are SessionError, whose message names the
/// `fogrig run` option a field stands for (--monitor, --resume, --mock, ...).
///
/// Threading: open, run and destroy on one thread; the devices' handlers, the runner and the
/// monitor's LiveSink side run on the session's io_context, which run() runs.
#include <utility>  // before Asio: GCC 12 + C++20

#include <boost/asio/io_context.hpp>
#include <cstdio>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "fogrig/drivers/endpoints.hpp"
#include "fogrig/drivers/gyroscope.hpp"
#include "fogrig/drivers/turntable.hpp"
#include "fogrig/rig/live_feed.hpp"
#include "fogrig/rig/plan.hpp"
#include "fogrig/rig/run_store.hpp"
#include "fogrig/rig/runner.hpp"

namespace fogrig::rig {

class Monitor;
class MockBench;

/// What a command line (or a test) changes about a plan's run; each field is the `fogrig run`
/// option named beside it. The defaults run the plan as it is, on its devices.
struct SessionOverrides {
  std::string plan_file;              ///< the plan's file, for messages ("" = the plan's path)
  std::string db_path = "fogrig.db";  ///< --db
  std::string campaign;               ///< --campaign ("" = the plan's)
  double speed = 1.0;                 ///< --speed: the devices' simulated-time factor
  bool mock = false;                  ///< --mock: start fogrig-mock and run against it
  std::string mock_executable;        ///< "" = fogrig-mock next to this executable
  std::string mock_config;            ///< --mock-config FILE
  std::string mock_truth;             ///< --mock-truth FILE
  std::string table_tcp;              ///< --table HOST:PORT ("" = the plan's)
  std::string gyro_port;              ///< --gyro PATH ("" = the plan's)
  std::string table_device;           ///< --table-device SPEC ("" = the plan's description)
  std::string gyro_device;            ///< --gyro-device FILE ("" = the plan's; relative to the cwd)
  std::optional<std::string> monitor;  ///< --monitor ADDR (HOST:PORT); none: no monitor
  std::optional<store::RunId> resume;  ///< --resume RUN
  bool handle_signals = true;          ///< SIGINT / SIGTERM abort the run (tests: off)
  /// Progress of a schema migration when the database is an older layout (the CLI draws it on
  /// a terminal; none: silent).
  store::MigrationProgress migration_progress;
  std::FILE* out = stdout;             ///< the bench lines
  std::FILE* err = stderr;             ///< notes, warnings, device diagnostics
};

/// The device makers: only the executable links the real drivers (rig/app/main.cpp); tests
/// hand in fakes. Each makes an Unconfigured device whose handlers run on `io`.
struct SessionDevices {
  std::function<std::unique_ptr<drivers::Turntable>(boost::asio::io_context& io,
                                                    const drivers::TurntableEndpoint& endpoint,
                                                    const drivers::TurntableOptions& options)>
      make_turntable;
  std::function<std::unique_ptr<drivers::Gyroscope>(boost::asio::io_context& io,
                                                    const drivers::GyroEndpoint& endpoint,
                                                    const drivers::GyroOptions& options)>
      make_gyroscope;
};

/// A session that could not be set up. `input`: the overrides, the database or the devices do
/// not fit (nothing was started or moved; `fogrig run` exits 2); `bench`: the mock bench could
/// not be started (exit 1). What the device makers throw passes through unchanged.
class SessionError : public std::runtime_error {
 public:
  enum class Kind : std::uint8_t { input, bench };
  SessionError(Kind kind, const std::string& message)
      : std::runtime_error(message), kind_(kind) {}
  [[nodiscard]] Kind kind() const noexcept { return kind_; }

 private:
  Kind kind_;
};

class Session {
 public:
  /// Sets the session up (the order above). `plan` is a valid plan (plan_loader ok()).
  [[nodiscard]] static std::unique_ptr<Session> open(plan::Plan plan,
                                                     const SessionOverrides& overrides,
                                                     const SessionDevices& devices);
  /// Stops the monitor, drops the devices, stops the mock (whatever happened).
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  /// Runs the plan once: a Runner over the session's devices and database, feeding `sinks`
  /// (then the monitor); `ready` is called once the runner exists, before it starts (where
  /// `fogrig run` prints what it is about to do). Then the monitor stops and the devices and
  /// the mock go. Throws std::logic_error when called twice.
  RunOutcome run(std::vector<LiveSink*> sinks, const std::function<void()>& ready = {});

  /// The plan as it runs: the overrides applied (campaign, endpoints).
  [[nodiscard]] const plan::Plan& plan() const noexcept { return plan_; }
  /// What the runner gets: first_step and resume_of of a resume, speed, versions.
  [[nodiscard]] const RunnerOptions& runner_options() const noexcept { return runner_options_; }
  [[nodiscard]] store::RunStore& store() noexcept { return *store_; }
  /// The live monitor (nullptr without `monitor`).
  [[nodiscard]] Monitor* monitor() noexcept { return monitor_.get(); }
  /// The mock bench's table (HOST:PORT) and gyro pty ("" without `mock`).
  [[nodiscard]] std::string mock_table_tcp() const;
  [[nodiscard]] std::string mock_fog_pty() const;
  [[nodiscard]] boost::asio::io_context& io() noexcept { return io_; }

 private:
  Session() = default;

  // Declared in the order they are made: destroyed in reverse (devices, mock, database,
  // monitor), as `fogrig run` always did.
  boost::asio::io_context io_;
  std::unique_ptr<Monitor> monitor_;
  std::unique_ptr<store::RunStore> store_;
  std::unique_ptr<MockBench> mock_;
  plan::Plan plan_;
  RunnerOptions runner_options_;
  std::unique_ptr<drivers::Turntable> table_;
  std::unique_ptr<drivers::Gyroscope> gyro_;
  std::FILE* out_ = stdout;
  bool ran_ = false;
};

}  // namespace fogrig::rig
