// A run's session (session.hpp): the setup `fogrig run` does around the runner, in the order
// that refuses bad input before anything starts or moves.
#include <utility>  // before Asio: GCC 12 + C++20

#include "fogrig/rig/session.hpp"

#include <unistd.h>

#include <chrono>
#include <cmath>

#include "fogrig/drivers/input_checks.hpp"
#include "fogrig/rig/monitor.hpp"
#include "fogrig/rig/plan_loader.hpp"
#include "fogrig/rig/run_views.hpp"
#include "fogrig/rig/version.hpp"
#include "mock_bench.hpp"

namespace fogrig::rig {
namespace {

SessionError input_error(const std::string& message) {
  return {SessionError::Kind::input, message};
}

drivers::TurntableOptions table_options(const plan::TableLink& t) {
  drivers::TurntableOptions o;
  o.word_order = t.word_order;
  o.map = t.map;
  o.response_timeout = t.response_timeout;
  o.poll_period = std::chrono::milliseconds(
      t.poll_hz > 0 ? static_cast<long long>(std::llround(1000.0 / t.poll_hz)) : 0);
  return o;
}

drivers::GyroEndpoint gyro_endpoint(const plan::GyroLink& g) {
  drivers::GyroEndpoint ge;
  ge.port = g.port;
  ge.baud = g.baud;
  return ge;
}

drivers::GyroOptions gyro_options(const plan::GyroLink& g, const plan::Mounting& m,
                                  double speed) {
  drivers::GyroOptions go;
  go.format = g.format;  // null: the shipped kvh-format-a
  go.rate_channel = m.channel_index;
  go.link = g.link;
  go.configure = g.configure;
  go.stall_timeout = g.stall_timeout;
  // The frames must come at the plan's rate_hz (a delta-angle stream is scaled by it, dwells
  // count samples at it): measured at connect, the run refused before anything moves when not.
  go.rate_check = drivers::GyroOptions::RateCheck::refuse;
  // Device time: rates measured are divided by it, the stall timeout is wall = timeout / speed
  // (>= 50 ms), and a stall's lost frames are counted at rate x speed.
  go.device_speed = speed;
  return go;
}

}  // namespace

std::unique_ptr<Session> Session::open(plan::Plan p, const SessionOverrides& a,
                                       const SessionDevices& devices) {
  const std::string plan_file = a.plan_file.empty() ? p.path : a.plan_file;
  if (!a.campaign.empty()) p.campaign = a.campaign;
  if (!(a.speed > 0.0) || !std::isfinite(a.speed)) throw input_error("--speed must be > 0");
  if (a.mock && (!a.table_tcp.empty() || !a.gyro_port.empty()))
    throw input_error("--mock starts its own bench: drop --table / --gyro");
  if (!a.mock_config.empty()) {  // fogrig-mock reads it; refused here before anything starts
    try {
      ::close(input::open_regular(a.mock_config, input::kMaxTomlBytes));
    } catch (const input::DocumentError& e) {
      throw input_error(std::string("--mock-config: ") + e.what());
    }
  }

  std::unique_ptr<Session> s(new Session);
  s->out_ = a.out;
  // The live monitor binds first: a malformed, busy or unusable address is refused before the
  // database is created or the mock started, and before anything moves. It is fed on this
  // io_context (a LiveSink) but serves the web clients from its own thread and workers, so no
  // client can delay acquisition (its limits: docs/monitor.md, "Limits"); it accepts once
  // started, at the end.
  if (a.monitor) {
    MonitorOptions mo;
    mo.listen = *a.monitor;
    mo.db_path = a.db_path;
    try {
      s->monitor_ = std::make_unique<Monitor>(s->io_, mo);
    } catch (const std::exception& e) {
      throw input_error("--monitor " + *a.monitor + ": " + e.what());
    }
  }

  // Open the database (and find where a resume continues) before anything is started.
  try {
    s->store_ = std::make_unique<store::RunStore>(a.db_path, store::RunStore::Open::create,
                                                  a.migration_progress);
  } catch (const std::system_error& e) {
    throw input_error(analysis::store_message(e));
  } catch (const std::runtime_error& e) {
    throw input_error("cannot open run database '" + a.db_path + "': " + e.what());
  }
  auto& st = *s->store_;
  // Runs left `running` by a writer that died (SIGKILL, power cut) are marked first.
  for (const auto& i : st.recover().interrupted)
    std::fprintf(a.err, "note: run %lld was left running by a dead writer: marked interrupted\n",
                 static_cast<long long>(i.run_id));
  auto& ro = s->runner_options_;
  ro.speed = a.speed;
  ro.handle_signals = a.handle_signals;
  ro.software_version = fogrig::version();
  ro.git_revision = fogrig::git_revision();
  if (a.resume) {
    if (!st.has_run(*a.resume))
      throw input_error("no run " + std::to_string(*a.resume) + " in '" + st.path() +
                        "' (see `fogrig runs`)");
    try {
      ro.first_step = resume_step(st, *a.resume, p);
    } catch (const std::invalid_argument& e) {
      throw input_error(std::string("--resume: ") + e.what());
    }
    if (ro.first_step >= p.steps.size())
      throw input_error("--resume: run " + std::to_string(*a.resume) +
                        " completed every step; nothing to resume");
    ro.resume_of = *a.resume;
    if (st.run(*a.resume).plan_text != p.text)
      std::fprintf(a.err, "warning: %s differs from the plan run %lld recorded\n",
                   plan_file.c_str(), static_cast<long long>(*a.resume));
  }

  if (!a.table_device.empty()) {
    bool bad = false;
    for (const auto& d : plan::use_table_description(p, a.table_device)) {
      std::fprintf(a.err, "%s\n", plan::format(d).c_str());
      bad = bad || d.severity == plan::Severity::error;
    }
    if (bad) throw input_error("--table-device " + a.table_device + ": the plan does not fit it: nothing was moved");
  }

  // --gyro-device replaces the plan's gyro description (and re-resolves [mounting] channel).
  if (!a.gyro_device.empty()) {
    devices::SourceRef where;
    where.file = "--gyro-device";
    try {
      for (const auto& note : plan::apply_gyro_device(p, a.gyro_device, ".", where))
        std::fprintf(a.err, "note: %s\n", note.c_str());
    } catch (const plan::GyroDeviceError& e) {
      throw input_error(e.what());
    }
  }

  // The bench: fogrig-mock (stopped by the destructor whatever happens) or the plan's devices.
  plan::EndpointOverrides ov;
  if (a.mock) {
    MockBench::Options mo;
    mo.gyro_device = p.devices.gyro.device_file;
    mo.gyro_rate_hz = p.devices.gyro.link.rate_hz;
    mo.executable = a.mock_executable;
    mo.speed = a.speed;
    mo.config = a.mock_config;
    mo.truth = a.mock_truth;
    mo.table_device = plan::table_description_argument(p);
    s->mock_ = std::make_unique<MockBench>(mo);
    ov.table_tcp = s->mock_->table_tcp();
    ov.gyro_port = s->mock_->fog_pty();
    std::fprintf(a.out, "mock bench: fogrig-mock pid %d, table %s, gyro %s, speed x%g\n",
                 static_cast<int>(s->mock_->pid()), s->mock_->table_tcp().c_str(),
                 s->mock_->fog_pty().c_str(), a.speed);
  }
  if (!a.table_tcp.empty()) ov.table_tcp = a.table_tcp;
  if (!a.gyro_port.empty()) ov.gyro_port = a.gyro_port;
  try {
    plan::apply_overrides(p, ov);
  } catch (const std::invalid_argument& e) {
    throw input_error(e.what());
  }
  bool bad_devices = false;
  for (const auto& d : plan::check_devices(p)) {
    std::fprintf(a.err, "%s\n", plan::format(d).c_str());
    bad_devices = bad_devices || d.severity == plan::Severity::error;
  }
  if (bad_devices) throw input_error("the devices do not fit the plan: nothing was moved");

  s->plan_ = std::move(p);
  const auto& dev = s->plan_.devices;
  s->table_ = devices.make_turntable(s->io_, table_endpoint(dev.table), table_options(dev.table));
  s->gyro_ =
      devices.make_gyroscope(s->io_, gyro_endpoint(dev.gyro), gyro_options(dev.gyro, s->plan_.mounting, a.speed));

  if (s->monitor_) {
    s->monitor_->start();
    std::fprintf(a.out, "monitor: %s\n", s->monitor_->url().c_str());
    std::fflush(a.out);
  }
  return s;
}

RunOutcome Session::run(std::vector<LiveSink*> sinks, const std::function<void()>& ready) {
  if (ran_) throw std::logic_error("Session::run: a session runs its plan once");
  ran_ = true;
  RunnerOptions ro = runner_options_;
  ro.sinks = std::move(sinks);
  if (monitor_) ro.sinks.push_back(monitor_.get());
  std::optional<RunOutcome> outcome;
  {
    Runner runner(io_, plan_, *table_, *gyro_, *store_, ro);
    if (ready) ready();
    outcome = runner.run();
    if (monitor_) monitor_->stop();
  }
  // Let the drivers' last handlers run, then drop them before the mock goes.
  io_.restart();
  io_.poll();
  gyro_.reset();
  table_.reset();
  if (mock_) mock_->stop();
  return *outcome;
}

Session::~Session() = default;

std::string Session::mock_table_tcp() const {
  return mock_ ? mock_->table_tcp() : std::string();
}

std::string Session::mock_fog_pty() const {
  return mock_ ? mock_->fog_pty() : std::string();
}

}  // namespace fogrig::rig
