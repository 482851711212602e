// rig::Session (session.hpp): the setup `fogrig run` does around the runner, reused here with
// fake devices and with fogrig-mock: the overrides reach the devices, a resume continues where
// the aborted run stopped, runs of a dead writer are marked first, the monitor serves, the mock
// bench's endpoints are what the devices get and the mock is gone with the session, and bad
// input is refused before anything is created or started.
#include <SQLiteCpp/Database.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <filesystem>
#include <string>

#include "fake_bench_plan.hpp"
#include "fake_devices.hpp"
#include "fogrig/drivers/host_port.hpp"
#include "fogrig/rig/monitor.hpp"
#include "fogrig/rig/plan_loader.hpp"
#include "fogrig/rig/session.hpp"
#include "process.hpp"

namespace {

namespace rig = fogrig::rig;
namespace plan = fogrig::rig::plan;
namespace store = fogrig::rig::store;
namespace drv = fogrig::drivers;
using fogrig::test::FakeGyro;
using fogrig::test::FakeTable;
using fogrig::test::TempDir;

const std::string kPlan = R"(name = "session"
)" + fogrig::test::fake_bench_toml() + R"([interlocks]
table_fault = "abort"
[defaults]
axis = 1
accel_dps2 = 100.0
[[steps]]
kind = "rest"
dwell_s = 2.0
[[steps]]
kind = "ladder"
rates_dps = [10.0, 20.0]
dwell_s = 1.5
)";

plan::Plan load() {
  auto r = plan::parse_plan(kPlan, "session.toml");
  for (const auto& d : r.diagnostics) ADD_FAILURE() << plan::format(d);
  EXPECT_TRUE(r.ok());
  return *r.plan;
}

/// Captures what the session prints (a memstream per stream).
struct Captured {
  char* buf = nullptr;
  std::size_t size = 0;
  std::FILE* f = ::open_memstream(&buf, &size);
  ~Captured() {
    std::fclose(f);
    std::free(buf);
  }
  std::string text() {
    std::fflush(f);
    return std::string(buf, size);
  }
};

/// Fake devices made by the session, with what it asked for.
struct Fakes {
  FakeTable* table = nullptr;
  FakeGyro* gyro = nullptr;
  drv::TurntableEndpoint table_endpoint;
  drv::GyroEndpoint gyro_endpoint;
  drv::GyroOptions gyro_options;
  std::function<void(FakeGyro&)> setup;
  rig::SessionDevices devices() {
    rig::SessionDevices d;
    d.make_turntable = [this](boost::asio::io_context& io, const drv::TurntableEndpoint& ep,
                              const drv::TurntableOptions&) {
      table_endpoint = ep;
      auto t = std::make_unique<FakeTable>(io);
      table = t.get();
      return std::unique_ptr<drv::Turntable>(std::move(t));
    };
    d.make_gyroscope = [this](boost::asio::io_context& io, const drv::GyroEndpoint& ep,
                              const drv::GyroOptions& o) {
      gyro_endpoint = ep;
      gyro_options = o;
      auto g = std::make_unique<FakeGyro>(io, *table, 100.0);
      gyro = g.get();
      if (setup) setup(*g);
      return std::unique_ptr<drv::Gyroscope>(std::move(g));
    };
    return d;
  }
};

struct Overrides {
  Captured out, err;
  rig::SessionOverrides o;
  explicit Overrides(const TempDir& dir) {
    o.db_path = dir.file("runs.db");
    o.speed = 50.0;  // the fakes' device time runs 50x faster
    o.handle_signals = false;
    o.out = out.f;
    o.err = err.f;
  }
};

TEST(Session, RunsAPlanOnTheDevicesTheOverridesName) {
  TempDir dir;
  Overrides ov(dir);
  ov.o.campaign = "c2";
  ov.o.table_tcp = "[::1]:1602";
  ov.o.gyro_port = "/dev/other-gyro";
  ov.o.monitor = "127.0.0.1:0";
  Fakes f;
  auto s = rig::Session::open(load(), ov.o, f.devices());
  EXPECT_EQ(f.table_endpoint.host, "::1");
  EXPECT_EQ(f.table_endpoint.port, 1602);
  EXPECT_EQ(f.gyro_endpoint.port, "/dev/other-gyro");
  EXPECT_EQ(f.gyro_options.rate_check, drv::GyroOptions::RateCheck::refuse);
  EXPECT_EQ(f.gyro_options.device_speed, 50.0);
  EXPECT_EQ(s->plan().campaign, "c2");
  EXPECT_EQ(s->plan().devices.table.host, "::1");
  ASSERT_NE(s->monitor(), nullptr);
  EXPECT_EQ(ov.out.text(), "monitor: " + s->monitor()->url() + "\n");
  EXPECT_TRUE(std::filesystem::exists(ov.o.db_path));

  bool ready = false;
  const auto o = s->run({}, [&] { ready = true; });
  EXPECT_TRUE(ready);
  ASSERT_EQ(o.status, store::RunStatus::completed) << o.reason;
  EXPECT_EQ(s->store().run(o.run_id).campaign, "c2");
  EXPECT_EQ(s->store().segments(o.run_id).size(), s->plan().steps.size());
  EXPECT_THROW((void)s->run({}), std::logic_error);
  EXPECT_EQ(ov.err.text(), "");
}

TEST(Session, ResumesAnAbortedRunAndMarksRunsOfADeadWriterFirst) {
  TempDir dir;
  store::RunId first = 0;
  std::size_t last_completed = 0;
  {
    Overrides ov(dir);
    Fakes f;
    f.setup = [&](FakeGyro& g) {
      g.before_frame = [&f](std::uint64_t n) {
        if (n == 420) f.table->inject_fault(1);
      };
    };
    auto s = rig::Session::open(load(), ov.o, f.devices());
    const auto o = s->run({});
    ASSERT_EQ(o.status, store::RunStatus::aborted);
    ASSERT_TRUE(o.last_completed_step);
    first = o.run_id;
    last_completed = *o.last_completed_step;
  }
  // A run left `running` by a writer that is gone (a child that has exited).
  store::RunId orphan = 0;
  {
    store::RunStore st(dir.file("runs.db"), store::RunStore::Open::existing);
    store::NewRun nr;
    nr.plan_name = "session";
    orphan = st.create_run(nr);
  }
  const pid_t dead = ::fork();
  if (dead == 0) ::_exit(0);
  ASSERT_GT(dead, 0);
  ::waitpid(dead, nullptr, 0);
  {
    SQLite::Database db(dir.file("runs.db"), SQLite::OPEN_READWRITE);
    db.exec("UPDATE runs SET writer_pid = " + std::to_string(dead) +
            " WHERE run_id = " + std::to_string(orphan));
  }

  Overrides ov(dir);
  ov.o.resume = first;
  Fakes f;
  auto s = rig::Session::open(load(), ov.o, f.devices());
  EXPECT_EQ(ov.err.text(), "note: run " + std::to_string(orphan) +
                               " was left running by a dead writer: marked interrupted\n");
  EXPECT_EQ(s->store().run(orphan).status, store::RunStatus::interrupted);
  EXPECT_EQ(s->runner_options().first_step, last_completed + 1);
  EXPECT_EQ(s->runner_options().resume_of, first);
  const auto o = s->run({});
  ASSERT_EQ(o.status, store::RunStatus::completed) << o.reason;
  EXPECT_EQ(s->store().run(o.run_id).resume_of, first);
  EXPECT_EQ(s->store().segments(o.run_id).front().step_index,
            static_cast<std::int64_t>(last_completed + 1));
}

/// The SessionError `open` throws (its kind and message), or a failure.
std::pair<rig::SessionError::Kind, std::string> refusal(const rig::SessionOverrides& o) {
  Fakes f;
  try {
    (void)rig::Session::open(load(), o, f.devices());
  } catch (const rig::SessionError& e) {
    EXPECT_EQ(f.table, nullptr) << "no device is made before a refusal";
    return {e.kind(), e.what()};
  }
  ADD_FAILURE() << "not refused";
  return {};
}

TEST(Session, RefusesBadInputBeforeAnythingIsCreatedOrStarted) {
  TempDir dir;
  const auto input = rig::SessionError::Kind::input;
  {
    Overrides ov(dir);
    ov.o.monitor = "127.0.0.1";
    const auto [kind, what] = refusal(ov.o);
    EXPECT_EQ(kind, input);
    EXPECT_NE(what.find("--monitor 127.0.0.1: --listen: '127.0.0.1' has no port"),
              std::string::npos)
        << what;
    EXPECT_FALSE(std::filesystem::exists(ov.o.db_path)) << "the monitor is checked first";
  }
  {
    Overrides ov(dir);
    ov.o.speed = 0.0;
    EXPECT_EQ(refusal(ov.o), std::make_pair(input, std::string("--speed must be > 0")));
    ov.o.speed = 1.0;
    ov.o.mock = true;
    ov.o.gyro_port = "/dev/x";
    EXPECT_EQ(refusal(ov.o), std::make_pair(input, std::string("--mock starts its own bench: "
                                                                "drop --table / --gyro")));
  }
  {
    Overrides ov(dir);
    ov.o.mock_config = dir.file("missing.toml");
    const auto [kind, what] = refusal(ov.o);
    EXPECT_EQ(kind, input);
    EXPECT_EQ(what.rfind("--mock-config: ", 0), 0U) << what;
  }
  {
    Overrides ov(dir);
    ov.o.resume = 7;
    EXPECT_EQ(refusal(ov.o).second, "no run 7 in '" + ov.o.db_path + "' (see `fogrig runs`)");
  }
  {
    Overrides ov(dir);
    ov.o.table_tcp = "fe80::1";
    EXPECT_EQ(refusal(ov.o).second,
              "bad table endpoint: 'fe80::1' is an IPv6 address without a port (want "
              "[fe80::1]:PORT)");
  }
}

TEST(Session, TheMockBenchIsWhatTheDevicesGetAndGoesWithTheSession) {
  TempDir dir;
  Overrides ov(dir);
  ov.o.mock = true;
  ov.o.mock_executable = fogrig::test::bin("fogrig-mock");
  Fakes f;
  pid_t pid = 0;
  {
    auto s = rig::Session::open(load(), ov.o, f.devices());
    const auto hp = drv::parse_host_port(s->mock_table_tcp());
    EXPECT_EQ(f.table_endpoint.host, hp.host);
    EXPECT_EQ(f.table_endpoint.port, *hp.port);
    EXPECT_EQ(f.gyro_endpoint.port, s->mock_fog_pty());
    EXPECT_TRUE(std::filesystem::exists(s->mock_fog_pty()));
    const auto out = ov.out.text();
    ASSERT_EQ(out.rfind("mock bench: fogrig-mock pid ", 0), 0U) << out;
    pid = static_cast<pid_t>(
        std::stol(out.substr(std::string("mock bench: fogrig-mock pid ").size())));
    EXPECT_NE(out.find(", table " + s->mock_table_tcp() + ", gyro " + s->mock_fog_pty() +
                       ", speed x50\n"),
              std::string::npos)
        << out;
    ASSERT_GT(pid, 0);
    EXPECT_EQ(::kill(pid, 0), 0) << "the mock runs while the session is open";
  }
  errno = 0;
  EXPECT_EQ(::kill(pid, 0), -1);
  EXPECT_EQ(errno, ESRCH) << "the mock was stopped and reaped with the session";

  ov.o.mock_executable = dir.file("no-such-mock");
  const auto [kind, what] = refusal(ov.o);
  EXPECT_EQ(kind, rig::SessionError::Kind::bench);
  EXPECT_EQ(what.rfind("--mock: cannot run " + dir.file("no-such-mock"), 0), 0U) << what;
}

}  // namespace
