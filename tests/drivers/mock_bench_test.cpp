// The real drivers and the manual tools against fogrig-mock (docs/mock.md): Modbus TCP, RTU on
// its pty, the FOG on its pty; reconnect after the mock drops the connection, FOG stall and
// unplug/replug, and the safety stop after an injected error, read back from the truth log.
// The mock is started per test with its READY line awaited and killed by pid at the end.
#include <gtest/gtest.h>
#include <modbus/modbus.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "async_test_util.hpp"
#include "fogrig/devices/description.hpp"
#include "fogrig/drivers/modbus_turntable.hpp"
#include "fogrig/drivers/serial_gyroscope.hpp"
#include "process.hpp"

namespace {

using namespace std::chrono_literals;
using fogrig::Deg;
using fogrig::DegPerSec;
using fogrig::DegPerSec2;
using fogrig::errc;
using fogrig::test::bin;
using fogrig::test::run_until;
using fogrig::test::wait;
namespace drv = fogrig::drivers;
namespace tt = fogrig::protocols::turntable;
using TKind = drv::TableEvent::Kind;
using GKind = drv::GyroEvent::Kind;

class Mock {
 public:
  explicit Mock(const std::vector<std::string>& links, std::vector<std::string> extra = {}) {
    std::vector<std::string> argv{bin("fogrig-mock"), "--truth", truth(), "--log-level", "warn"};
    for (const auto& l : links) {
      if (l == "tcp") argv.insert(argv.end(), {"--tcp", "127.0.0.1:0"});
      if (l == "rtu") argv.insert(argv.end(), {"--rtu-pty", dir_.file("rtu")});
      if (l == "fog") argv.insert(argv.end(), {"--fog-pty", dir_.file("fog")});
    }
    argv.insert(argv.end(), extra.begin(), extra.end());
    child_ = std::make_unique<fogrig::test::Child>(
        fogrig::test::Child::spawn(argv, dir_.file("mock.err"), /*pipe_stdin=*/true));
    const auto ready = child_->wait_for_line("READY", 20s);
    if (!ready) return;
    std::istringstream in(*ready);
    for (std::string f; in >> f;) {
      if (f.rfind("tcp=", 0) == 0) {
        const auto colon = f.rfind(':');
        port_ = static_cast<std::uint16_t>(std::stoi(f.substr(colon + 1)));
      }
    }
    ready_ = true;
  }
  [[nodiscard]] bool ready() const { return ready_; }
  [[nodiscard]] std::uint16_t port() const { return port_; }
  [[nodiscard]] std::string rtu() const { return dir_.file("rtu"); }
  [[nodiscard]] std::string fog() const { return dir_.file("fog"); }
  [[nodiscard]] std::string truth() const { return dir_.file("truth.csv"); }
  [[nodiscard]] std::string log() const { return fogrig::test::read_file(dir_.file("mock.err")); }
  /// One control command; true when answered "OK ...".
  bool control(const std::string& line) {
    child_->write_stdin(line + "\n");
    return child_->wait_for_line("OK " + line, 10s).has_value();
  }
  /// One counter of the mock's `stats` line (docs/mock.md); nullopt when absent.
  std::optional<double> stat(const std::string& key) {
    child_->write_stdin("stats\n");
    const auto line = child_->wait_for_line("STATS", 10s);
    if (!line) return std::nullopt;
    const auto kv = fogrig::test::parse_kv(*line);
    const auto it = kv.find(key);
    if (it == kv.end()) return std::nullopt;
    return it->second;
  }
  /// SIGTERM, and wait: the truth log is flushed when it returns 0.
  std::optional<int> stop() {
    child_->signal(SIGTERM);
    return child_->wait(20s);
  }

 private:
  fogrig::test::TempDir dir_;
  std::unique_ptr<fogrig::test::Child> child_;
  std::uint16_t port_ = 0;
  bool ready_ = false;
};

struct MockTable : ::testing::Test {
  std::unique_ptr<drv::Turntable> connect(const drv::TurntableEndpoint& ep,
                                          drv::TurntableOptions o = {}) {
    auto t = drv::make_modbus_turntable(io, ep, o);
    t->subscribe_events([this](const drv::TableEvent& e) { events.push_back(e); });
    t->subscribe_telemetry([this](const drv::TableTelemetry&) { ++polls; });
    EXPECT_FALSE(wait(io, [&](auto d) { t->async_configure(d); }));
    EXPECT_FALSE(wait(io, [&](auto d) { t->async_activate(d); }));
    return t;
  }
  bool saw(TKind k, int axis = -1) const {
    for (const auto& e : events)
      if (e.kind == k && (axis < 0 || e.axis == axis)) return true;
    return false;
  }
  const drv::TableEvent* find(TKind k) const {
    for (const auto& e : events)
      if (e.kind == k) return &e;
    return nullptr;
  }
  boost::asio::io_context io;
  std::vector<drv::TableEvent> events;
  int polls = 0;
};

TEST_F(MockTable, CommandsTelemetryAndEventsOverTcp) {
  Mock mock({"tcp"}, {"--speed", "5"});
  ASSERT_TRUE(mock.ready()) << mock.log();
  auto t = connect(drv::TurntableEndpoint::tcp("127.0.0.1", mock.port()));
  EXPECT_DOUBLE_EQ(t->telemetry().axis(1).factory_rate_max().value, 1000.0);
  EXPECT_TRUE(t->telemetry().system.has(tt::sys_status::REMOTE));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(1, true, d); }));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{20}, DegPerSec2{100}, d); }));
  ASSERT_TRUE(run_until(
      io, [&] { return saw(TKind::at_rate, 1); }, 20s));
  EXPECT_NEAR(t->telemetry().axis(1).rate().value, 20.0, 0.01);
  // A table rejection by name: axis 2 is not enabled.
  EXPECT_EQ(
      wait(io, [&](auto d) { t->async_move_to(2, Deg{30}, DegPerSec{20}, DegPerSec2{50}, d); }),
      fogrig::make_reject_error(tt::RejectCode::not_enabled));
  EXPECT_TRUE(saw(TKind::reject, 2));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(2, true, d); }));
  ASSERT_FALSE(
      wait(io, [&](auto d) { t->async_move_to(2, Deg{30}, DegPerSec{20}, DegPerSec2{50}, d); }));
  ASSERT_TRUE(run_until(
      io, [&] { return saw(TKind::in_position, 2); }, 20s));
  EXPECT_NEAR(t->telemetry().axis(2).position().value, 30.0, 0.002);
  // The driver's own check against the factory limit of axis 3 (300 deg/s): nothing is sent.
  EXPECT_EQ(wait(io, [&](auto d) { t->async_set_rate(3, DegPerSec{350}, std::nullopt, d); }),
            fogrig::make_refusal(tt::RejectCode::rate_over_limit));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_stop_all(d); }));
  ASSERT_TRUE(run_until(
      io, [&] { return !t->telemetry().any_moving() && polls > 0; }, 20s));
}

TEST_F(MockTable, RtuOnTheMockPty) {
  Mock mock({"rtu"}, {"--speed", "5"});
  ASSERT_TRUE(mock.ready()) << mock.log();
  auto t = connect(drv::TurntableEndpoint::rtu(mock.rtu()));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(1, true, d); }));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{-5}, DegPerSec2{50}, d); }));
  ASSERT_TRUE(run_until(
      io, [&] { return saw(TKind::at_rate, 1); }, 20s));
  EXPECT_NEAR(t->telemetry().axis(1).rate().value, -5.0, 0.01);
}

// Issue 19: the driver on a described map against fogrig-mock serving the same description:
// the PLC table over RTU (coils for enable/go/stop, status word in holding registers, CDAB
// scaled int32, a 16-bit cycle counter, FC16 only), the two-axis table over TCP (unit 17,
// discrete-input flags, a level RUN bit, its own refusal codes by role).
TEST_F(MockTable, ThePlcTableDescriptionOverRtu) {
  Mock mock({"rtu"}, {"--speed", "5", "--table-device", "plc-1axis"});
  ASSERT_TRUE(mock.ready()) << mock.log();
  drv::TurntableOptions o;
  o.map = fogrig::devices::shipped_table("plc-1axis");
  auto ep = drv::TurntableEndpoint::rtu(mock.rtu());
  ep.unit_id = o.map->modbus.unit_id;
  auto t = connect(ep, o);
  EXPECT_DOUBLE_EQ(t->telemetry().axis(1).factory_rate_max().value, 200.0);  // its [limits]
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(1, true, d); }));
  EXPECT_TRUE(t->telemetry().axis(1).enabled());
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{-12.5}, DegPerSec2{50}, d); }));
  ASSERT_TRUE(run_until(
      io, [&] { return saw(TKind::at_rate, 1); }, 20s));
  EXPECT_NEAR(t->telemetry().axis(1).rate().value, -12.5, 0.002);  // 0.001 deg/s counts
  const auto ticket = t->last_command(1);
  ASSERT_TRUE(ticket.has_value());
  EXPECT_TRUE(drv::confirms(*ticket, t->telemetry().axis(1)));
  // Over the table's own limit: refused by the driver, nothing sent; axis 2 does not exist.
  EXPECT_EQ(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{250}, std::nullopt, d); }),
            fogrig::make_refusal(tt::RejectCode::rate_over_limit));
  EXPECT_EQ(wait(io, [&](auto d) { t->async_enable(2, true, d); }),
            std::make_error_code(std::errc::invalid_argument));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_stop(1, d); }));
  ASSERT_TRUE(run_until(
      io, [&] { return drv::confirms(*t->last_command(1), t->telemetry().axis(1)); }, 20s));
  EXPECT_NEAR(t->telemetry().axis(1).rate().value, 0.0, 1e-9);
}

TEST_F(MockTable, TheDualAxisTableDescriptionOverTcp) {
  Mock mock({"tcp"}, {"--speed", "5", "--table-device", "dual-axis"});
  ASSERT_TRUE(mock.ready()) << mock.log();
  drv::TurntableOptions o;
  o.map = fogrig::devices::shipped_table("dual-axis");
  auto ep = drv::TurntableEndpoint::tcp("127.0.0.1", mock.port());
  ep.unit_id = o.map->modbus.unit_id;
  auto t = connect(ep, o);
  EXPECT_TRUE(t->telemetry().system.has(tt::sys_status::REMOTE));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(1, true, d); }));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{30}, DegPerSec2{100}, d); }));
  ASSERT_TRUE(run_until(
      io, [&] { return saw(TKind::at_rate, 1); }, 20s));
  EXPECT_NEAR(t->telemetry().axis(1).rate().value, 30.0, 0.01);
  // A new demand while the level RUN is high is followed.
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{-10}, DegPerSec2{100}, d); }));
  ASSERT_TRUE(run_until(
      io, [&] { return drv::confirms(*t->last_command(1), t->telemetry().axis(1)); }, 20s));
  EXPECT_NEAR(t->telemetry().axis(1).rate().value, -10.0, 0.01);
  // The table's refusal, read by its own code (DISABLED = 2, role not_enabled).
  EXPECT_EQ(
      wait(io, [&](auto d) { t->async_move_to(2, Deg{30}, DegPerSec{20}, DegPerSec2{50}, d); }),
      fogrig::make_reject_error(tt::RejectCode::not_enabled));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(2, true, d); }));
  ASSERT_FALSE(
      wait(io, [&](auto d) { t->async_move_to(2, Deg{30}, DegPerSec{20}, DegPerSec2{50}, d); }));
  ASSERT_TRUE(run_until(
      io, [&] { return saw(TKind::in_position, 2); }, 20s));
  EXPECT_NEAR(t->telemetry().axis(2).total_angle().value, 30.0, 0.02);
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_stop_all(d); }));
  ASSERT_TRUE(run_until(
      io, [&] { return !t->telemetry().any_moving() && polls > 0; }, 20s));
}

TEST_F(MockTable, ReconnectsAfterTheMockDropsTheConnection) {
  Mock mock({"tcp"});
  ASSERT_TRUE(mock.ready()) << mock.log();
  drv::TurntableOptions o;
  o.reconnect_min = 20ms;
  auto t = connect(drv::TurntableEndpoint::tcp("127.0.0.1", mock.port()), o);
  ASSERT_TRUE(run_until(io, [&] { return polls >= 2; }));
  ASSERT_TRUE(mock.control("fault disconnect"));
  ASSERT_TRUE(run_until(io, [&] { return saw(TKind::link_down); }));
  EXPECT_FALSE(find(TKind::link_down)->unsafe);
  ASSERT_TRUE(run_until(io, [&] { return saw(TKind::link_up); }));
  const int before = polls;
  ASSERT_TRUE(run_until(io, [&] { return polls >= before + 3; }));
  EXPECT_EQ(t->state(), drv::Turntable::State::inactive) << "the rig must activate again";
}

TEST_F(MockTable, SafetyStopAfterAnInjectedErrorShowsInTheTruthLog) {
  Mock mock({"tcp"}, {"--speed", "2"});
  ASSERT_TRUE(mock.ready()) << mock.log();
  auto t = connect(drv::TurntableEndpoint::tcp("127.0.0.1", mock.port()));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(1, true, d); }));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{50}, DegPerSec2{200}, d); }));
  ASSERT_TRUE(run_until(
      io, [&] { return saw(TKind::at_rate, 1); }, 20s));
  // The next request (a telemetry poll) is answered with exception 04 (device failure).
  ASSERT_TRUE(mock.control("fault exception 4 1"));
  ASSERT_TRUE(run_until(
      io, [&] { return saw(TKind::safety_stop); }, 20s));
  EXPECT_TRUE(find(TKind::safety_stop)->confirmed) << drv::describe(*find(TKind::safety_stop));
  EXPECT_EQ(find(TKind::safety_stop)->error, make_error_code(errc::modbus_exception));
  EXPECT_EQ(t->state(), drv::Turntable::State::inactive);
  ASSERT_TRUE(run_until(
      io, [&] { return !t->telemetry().axis(1).moving(); }, 20s));
  t.reset();
  ASSERT_EQ(mock.stop(), 0);
  // The truth: axis 1 ran at 50 deg/s, then came to rest.
  std::ifstream in(mock.truth());
  std::string line;
  std::getline(in, line);
  ASSERT_EQ(line.rfind("t_s,sample,seq,axis1_deg,axis1_dps", 0), 0u) << line;
  double max_dps = 0, last_dps = 1e9;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) f.push_back(c);
    ASSERT_GE(f.size(), 5u);
    last_dps = std::stod(f[4]);
    max_dps = std::max(max_dps, last_dps);
  }
  EXPECT_NEAR(max_dps, 50.0, 0.5);
  EXPECT_NEAR(last_dps, 0.0, 1e-3);
}

struct MockFog : ::testing::Test {
  boost::asio::io_context io;
  std::vector<drv::GyroReading> samples;
  std::vector<drv::GyroEvent> events;
  const drv::GyroEvent* find(GKind k) const {
    for (const auto& e : events)
      if (e.kind == k) return &e;
    return nullptr;
  }
};

TEST_F(MockFog, StreamsStallsAndSurvivesUnplug) {
  Mock mock({"fog"});
  ASSERT_TRUE(mock.ready()) << mock.log();
  drv::GyroOptions o;
  o.link.rate_hz = 1000;
  o.stall_timeout = 50ms;
  o.reconnect_min = 10ms;
  o.reconnect_max = 50ms;
  auto g = drv::make_serial_gyroscope(io, drv::GyroEndpoint{mock.fog()}, o);
  g->subscribe_samples([&](const drv::GyroReading& r) { samples.push_back(r); });
  g->subscribe_events([&](const drv::GyroEvent& e) { events.push_back(e); });
  ASSERT_FALSE(wait(io, [&](auto d) { g->async_configure(d); }));
  ASSERT_FALSE(wait(io, [&](auto d) { g->async_activate(d); }));
  ASSERT_TRUE(run_until(io, [&] { return samples.size() >= 500; }));
  // Stall: 100 ms without output; the sequence runs on, so the stall's frames show as missed.
  // (A loaded host can also cause short stalls with nothing missed: look for the injected one.)
  const auto injected_stall = [&]() -> const drv::GyroEvent* {
    for (const auto& e : events)
      if (e.kind == GKind::stall_cleared && e.frames_missed > 0) return &e;
    return nullptr;
  };
  const auto stalled_before = mock.stat("fog_stalled");
  ASSERT_TRUE(stalled_before);
  ASSERT_TRUE(mock.control("fault fog_stall 100"));
  ASSERT_TRUE(run_until(io, [&] { return injected_stall() != nullptr; }));
  ASSERT_NE(find(GKind::stall), nullptr);
  // The frames the mock held back, by its own count: ~100 for 100 ms at 1 kHz, more when its
  // streamer thread woke late at the edges of the stall (a loaded host); the driver must see
  // exactly those as missed.
  const auto stalled_after = mock.stat("fog_stalled");
  ASSERT_TRUE(stalled_after);
  const auto held_back = static_cast<std::uint64_t>(*stalled_after - *stalled_before);
  EXPECT_GE(held_back, 50u);
  EXPECT_LT(held_back, 128u);
  EXPECT_EQ(injected_stall()->frames_missed, held_back);
  // Unplug for 300 ms: LINK_DOWN, the pty comes back behind the same link, GAP, and samples again.
  const auto before = samples.size();
  ASSERT_TRUE(mock.control("fault fog_disconnect 300"));
  ASSERT_TRUE(
      run_until(io, [&] { return find(GKind::gap) != nullptr && samples.size() >= before + 500; }));
  ASSERT_NE(find(GKind::link_down), nullptr);
  ASSERT_NE(find(GKind::link_up), nullptr);
  // At least the 300 ms outage at 1 kHz, plus the time to see it and reopen; the count is snapped
  // to the device's sequence, so it matches the frames the mock made meanwhile.
  EXPECT_GE(find(GKind::gap)->frames_missed, 295u);
  EXPECT_LE(find(GKind::gap)->frames_missed, 1000u);
  for (std::size_t i = 1; i < samples.size(); ++i)
    ASSERT_GT(samples[i].device_time, samples[i - 1].device_time) << i;
  const auto c = g->counters();
  EXPECT_EQ(c.parser.crc_errors, 0u);
  EXPECT_EQ(c.unplugs, 1u);
  EXPECT_EQ(c.reconnects, 1u);
}

TEST(MockTools, TableStatusAndGyroStream) {
  Mock mock({"tcp", "fog"});
  ASSERT_TRUE(mock.ready()) << mock.log();
  const auto tcp = "127.0.0.1:" + std::to_string(mock.port());
  auto r = fogrig::test::run({bin("fogrig"), "table", "enable", "--axis", "1", "--tcp", tcp}, 60s);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = fogrig::test::run({bin("fogrig"), "table", "rate", "--axis", "1", "30", "--accel", "300",
                         "--wait", "--tcp", tcp},
                        60s);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = fogrig::test::run({bin("fogrig"), "table", "status", "--tcp", tcp}, 60s);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("axis 1: mode=RATE rate_dps=30.00"), std::string::npos) << r.out;
  r = fogrig::test::run({bin("fogrig"), "table", "rate", "--axis", "3", "10", "--tcp", tcp}, 60s);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("REJECT NOT_ENABLED"), std::string::npos) << r.err;
  r = fogrig::test::run(
      {bin("fogrig"), "gyro", "stream", "--port", mock.fog(), "--samples", "2000"}, 60s);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("frames=2000 crc_errors=0 resync_bytes=0 seq_gaps=0 missed=0 invalid=0"),
            std::string::npos)
      << r.err;
  r = fogrig::test::run({bin("fogrig"), "table", "stop", "--all", "--tcp", tcp}, 60s);
  ASSERT_EQ(r.exit_code, 0) << r.err;
}

// `fogrig table ... --table-device`: the tools on a described table (the two-axis one, unit 17,
// discrete-input flags): one line per axis it has, its refusal codes by name, an axis it lacks
// refused before anything is sent, --word-order noted as ignored.
TEST(MockTools, TableCommandsOnADescribedTable) {
  Mock mock({"tcp"}, {"--table-device", "dual-axis"});
  ASSERT_TRUE(mock.ready()) << mock.log();
  const auto tcp = "127.0.0.1:" + std::to_string(mock.port());
  const auto table = [&](std::vector<std::string> args) {
    args.insert(args.begin(), {bin("fogrig"), "table"});
    args.insert(args.end(), {"--tcp", tcp, "--table-device", "dual-axis"});
    return fogrig::test::run(args, 60s);
  };
  auto r = table({"rate", "--axis", "2", "10"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("REJECT NOT_ENABLED"), std::string::npos) << r.err;
  r = table({"enable", "--axis", "2"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = table({"rate", "--axis", "2", "-15", "--accel", "100", "--wait"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("axis 2: AT_RATE -15"), std::string::npos) << r.out;
  r = table({"status", "--word-order", "cdab"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("axis 2: mode=RATE rate_dps=-15.00"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("axis 3:"), std::string::npos) << r.out;
  EXPECT_NE(r.err.find("--word-order is ignored"), std::string::npos) << r.err;
  r = table({"rate", "--axis", "3", "10"});
  EXPECT_NE(r.exit_code, 0);
  r = table({"stop", "--all", "--wait"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("axis 2: at rest"), std::string::npos) << r.out;
  // Without the description the table answers nothing at unit 1.
  r = fogrig::test::run({bin("fogrig"), "table", "status", "--tcp", tcp, "--timeout-ms", "100"}, 60s);
  EXPECT_NE(r.exit_code, 0);
}

// Issue 19: the mock's FOG speaking a described frame (--gyro-device), read by `fogrig gyro
// stream --gyro-device` (the baud from the description, the rate checked from the frames), and
// configured through the description's own commands (imu-3ch: "SET rate 500" -> "OK rate 500").
TEST(MockTools, GyroStreamOfDescribedFrames) {
  {
    Mock mock({"fog"}, {"--gyro-device", "fog-le16", "--gyro-rate", "400"});
    ASSERT_TRUE(mock.ready()) << mock.log();
    const auto r = fogrig::test::run({bin("fogrig"), "gyro", "stream", "--port", mock.fog(),
                                      "--gyro-device", "fog-le16", "--rate-hz", "400",
                                      "--samples", "800", "--csv", "-"},
                                     60s);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.err.find("frames=800 crc_errors=0 resync_bytes=0 seq_gaps=0 missed=0 invalid=0"),
              std::string::npos)
        << r.err;
    EXPECT_NE(r.err.find("data rate 400 Hz checked"), std::string::npos) << r.err;
    // status as sent: fog-le16's GYRO_OK bit (bit 0) set
    EXPECT_NE(r.out.find(",1,"), std::string::npos) << r.out.substr(0, 300);
  }
  {
    Mock mock({"fog"}, {"--gyro-device", "imu-3ch"});  // streams at its default 200 Hz
    ASSERT_TRUE(mock.ready()) << mock.log();
    const auto r = fogrig::test::run({bin("fogrig"), "gyro", "stream", "--port", mock.fog(),
                                      "--gyro-device", "imu-3ch", "--rate-hz", "500",
                                      "--configure", "--samples", "500"},
                                     60s);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.err.find("CONFIGURED: rate,500 output,rad"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("data rate 500 Hz checked"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("crc_errors=0 resync_bytes=0 seq_gaps=0 missed=0 invalid=0"),
              std::string::npos)
        << r.err;
  }
}

// ---- another client on the table, a gyro at an unexpected rate (issue 15 §1-2) --------------

// The "other client" of the README's mbpoll session, on raw libmodbus: it writes and reads what
// it likes and leaves the registers as it wrote them.
class OtherClient {
 public:
  explicit OtherClient(std::uint16_t port, int unit_id = 1)
      : c_(modbus_new_tcp("127.0.0.1", port)) {
    if (c_ == nullptr) return;
    modbus_set_slave(c_, unit_id);
    modbus_set_response_timeout(c_, 2, 0);
    ok_ = modbus_connect(c_) == 0;
  }
  ~OtherClient() {
    if (c_ == nullptr) return;
    modbus_close(c_);
    modbus_free(c_);
  }
  [[nodiscard]] bool ok() const { return ok_; }
  bool write(std::uint16_t addr, std::uint16_t v) {
    return modbus_write_register(c_, addr, v) == 1;
  }
  bool write_f32(std::uint16_t addr, float v) {
    std::array<std::uint16_t, 2> r{};
    tt::put_f32(r, v, tt::WordOrder::abcd);
    return modbus_write_registers(c_, addr, 2, r.data()) == 2;
  }
  std::optional<std::uint16_t> holding(std::uint16_t addr) {
    std::uint16_t v = 0;
    if (modbus_read_registers(c_, addr, 1, &v) != 1) return std::nullopt;
    return v;
  }
  /// Axis RATE (input 0x0106 + 0x100 (n - 1)), as mbpoll -t 3:float -B reads it.
  std::optional<float> rate(int axis) {
    std::array<std::uint16_t, 2> r{};
    if (modbus_read_input_registers(c_, tt::axis_base(axis) + tt::input::RATE, 2, r.data()) != 2)
      return std::nullopt;
    return tt::get_f32(r, tt::WordOrder::abcd);
  }

 private:
  modbus_t* c_;
  bool ok_ = false;
};

// Review of issue 19 (M1, M2): dual-axis's RUN is a level GO (the axis follows its demands while it
// is high). Left high after a stop-all, a refused command or a safety stop, the next single write
// of MODE (the first write of the next rate command) set the axis moving at a refused demand.
// AX_CMD is holding 0x1000 + 0x100 (axis - 1), RUN its bit 0 (drivers/descriptions/tables/dual-axis.toml).
TEST_F(MockTable, TheDualAxisRunBitIsLowAfterEveryStopAndRefusal) {
  Mock mock({"tcp"}, {"--speed", "5", "--table-device", "dual-axis"});
  ASSERT_TRUE(mock.ready()) << mock.log();
  drv::TurntableOptions o;
  o.map = fogrig::devices::shipped_table("dual-axis");
  auto ep = drv::TurntableEndpoint::tcp("127.0.0.1", mock.port());
  ep.unit_id = o.map->modbus.unit_id;
  auto t = connect(ep, o);
  OtherClient m(mock.port(), o.map->modbus.unit_id);
  ASSERT_TRUE(m.ok());
  const auto run = [&](int axis) -> std::optional<bool> {
    const auto w = m.holding(static_cast<std::uint16_t>(0x1000 + 0x100 * (axis - 1)));
    if (!w) return std::nullopt;
    return (*w & 1u) != 0;
  };
  const auto spin = [&](double dps) {
    ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(1, true, d); }));
    ASSERT_FALSE(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{dps}, DegPerSec2{100}, d); }));
    ASSERT_TRUE(run_until(
        io, [&] { return drv::confirms(*t->last_command(1), t->telemetry().axis(1)); }, 20s));
    ASSERT_EQ(run(1), std::optional<bool>(true));
  };
  spin(20);
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_stop_all(d); }));
  EXPECT_EQ(run(1), std::optional<bool>(false)) << "RUN left high after stop_all";
  // A refused command (axis 2 not enabled) does not leave RUN high on axis 2.
  EXPECT_EQ(wait(io, [&](auto d) { t->async_set_rate(2, DegPerSec{10}, DegPerSec2{100}, d); }),
            fogrig::make_reject_error(tt::RejectCode::not_enabled));
  EXPECT_EQ(run(2), std::optional<bool>(false)) << "RUN left high after a refusal";
  // Enabling it later does not start it at the refused demand.
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(2, true, d); }));
  const int after_enable = polls;
  ASSERT_TRUE(run_until(io, [&] { return polls >= after_enable + 5; }, 20s));
  EXPECT_FALSE(t->telemetry().axis(2).moving());
  EXPECT_NEAR(t->telemetry().axis(2).rate().value, 0.0, 1e-9);
  // The safety stop after an error (the next request answered with exception 04).
  spin(20);
  ASSERT_TRUE(mock.control("fault exception 4 1"));
  ASSERT_TRUE(run_until(io, [&] { return saw(TKind::safety_stop); }, 20s));
  EXPECT_EQ(run(1), std::optional<bool>(false)) << "RUN left high after the safety stop";
  // The e-stop.
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_activate(d); }));
  spin(20);
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_estop(d); }));
  EXPECT_EQ(run(1), std::optional<bool>(false)) << "RUN left high after the e-stop";
}

fogrig::test::RunResult table_cli(const std::string& tcp, std::vector<std::string> args) {
  std::vector<std::string> argv{bin("fogrig"), "table"};
  argv.insert(argv.end(), args.begin(), args.end());
  argv.insert(argv.end(), {"--tcp", tcp});
  return fogrig::test::run(argv, 120s);
}

// The README's session leaves axis 1 AXIS_CONTROL = ENABLE|GO at 5 deg/s. `table rate ... --wait`
// used to exit 0 with the table still at 5 deg/s (its GO was no edge; the old AT_RATE passed).
TEST(MockTools, AfterAnotherClientLeftGoHighTheCommandsStillTakeEffect) {
  Mock mock({"tcp"}, {"--speed", "5"});
  ASSERT_TRUE(mock.ready()) << mock.log();
  const auto tcp = "127.0.0.1:" + std::to_string(mock.port());
  {
    OtherClient m(mock.port());
    ASSERT_TRUE(m.ok());
    ASSERT_TRUE(m.write(0x0000, 1));  // SYS_CONTROL: request remote
    ASSERT_TRUE(m.write(0x0100, 0));  // axis 1 AXIS_CONTROL: raise ENABLE
    ASSERT_TRUE(m.write(0x0100, 1));
    ASSERT_TRUE(m.write(0x0101, 3));  // MODE = RATE
    ASSERT_TRUE(m.write_f32(0x0104, 5.0f));
    ASSERT_TRUE(m.write(0x0100, 3));  // ENABLE | GO, left high
    // The table gets there (a read loop bounded by the mock's own pace, no sleeps).
    bool at5 = false;
    for (int i = 0; i < 20000 && !at5; ++i) at5 = std::abs(m.rate(1).value_or(0.0f) - 5.0f) < 1e-3;
    ASSERT_TRUE(at5);
    ASSERT_EQ(m.holding(0x0100), 3);
  }
  auto r = table_cli(tcp, {"rate", "--axis", "1", "20", "--accel", "100", "--wait"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("axis 1: AT_RATE 20.00"), std::string::npos) << r.out;
  {
    OtherClient m(mock.port());
    ASSERT_TRUE(m.ok());
    EXPECT_NEAR(m.rate(1).value_or(0.0f), 20.0f, 0.01f) << "the table stayed at the old rate";
  }
  // A move while it turns in RATE is refused by the table; the message says what to do.
  r = table_cli(tcp, {"move", "--axis", "1", "90", "--wait"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("REJECT MODE_CHANGE_WHILE_MOVING"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("fogrig table stop --axis 1 --wait"), std::string::npos) << r.err;
  r = table_cli(tcp, {"stop", "--axis", "1", "--wait"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("axis 1: at rest"), std::string::npos) << r.out;
  {
    OtherClient m(mock.port());
    EXPECT_LT(std::abs(m.rate(1).value_or(1.0f)), 1e-3f);
  }
  // At rest: the next move is accepted and confirmed at its own target.
  r = table_cli(tcp, {"move", "--axis", "1", "90", "--slew", "30", "--accel", "60", "--wait"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("axis 1: IN_POSITION 90.0"), std::string::npos) << r.out;
  r = table_cli(tcp, {"stop", "--all", "--wait"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("axis 3: at rest"), std::string::npos) << r.out;
}

// REJECT_CODE is sticky in the controller: after one refused command every later `fogrig table`
// (even `status`) printed the old REJECT again.
TEST(MockTools, ARefusalIsReportedOnceWithWhatToRun) {
  Mock mock({"tcp"});
  ASSERT_TRUE(mock.ready()) << mock.log();
  const auto tcp = "127.0.0.1:" + std::to_string(mock.port());
  auto r = table_cli(tcp, {"rate", "--axis", "2", "10"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("REJECT NOT_ENABLED"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("run `fogrig table enable --axis 2` first"), std::string::npos) << r.err;
  r = table_cli(tcp, {"status"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err.find("REJECT"), std::string::npos) << r.err;
  // The register still holds the controller's last verdict, and status shows it as such.
  EXPECT_NE(r.out.find("axis 2: mode=OFF"), std::string::npos) << r.out;
  r = table_cli(tcp, {"enable", "--axis", "1"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err.find("REJECT"), std::string::npos) << r.err;
  r = table_cli(tcp, {"enable", "--axis", "2"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = table_cli(tcp, {"rate", "--axis", "2", "10", "--wait"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err.find("REJECT"), std::string::npos) << r.err;
  r = table_cli(tcp, {"stop", "--all", "--wait"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
}

// The case: a 100 Hz gyro (fogrig-mock at --speed 10) on a 10 deg/s table, read without
// --rate-hz (1000, delta), read 100.0 deg/s.
TEST(MockTools, AGyroAt100HzIsRefusedAtTheDefaultRateOrAdoptedWithAuto) {
  fogrig::test::TempDir dir;
  fogrig::test::write_file(dir.file("mock.toml"),
                           "[table.axis1]\nripple_ppm = 0.0\n[fog]\npreset = \"ideal\"\n"
                           "data_rate_hz = 100\n");
  Mock mock({"tcp", "fog"}, {"--speed", "10", "--config", dir.file("mock.toml")});
  ASSERT_TRUE(mock.ready()) << mock.log();
  const auto tcp = "127.0.0.1:" + std::to_string(mock.port());
  ASSERT_EQ(table_cli(tcp, {"enable", "--axis", "1"}).exit_code, 0);
  const auto at10 = table_cli(tcp, {"rate", "--axis", "1", "10", "--accel", "100", "--wait"});
  ASSERT_EQ(at10.exit_code, 0) << at10.err;
  auto r = fogrig::test::run({bin("fogrig"), "gyro", "stream", "--port", mock.fog(), "--speed",
                              "10", "--samples", "50", "--csv", "-"},
                             60s);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("sends frames at 100.0 Hz"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("1000 Hz assumed"), std::string::npos) << r.err;
  r = fogrig::test::run({bin("fogrig"), "gyro", "stream", "--port", mock.fog(), "--speed", "10",
                         "--rate-hz", "auto", "--samples", "50", "--csv", "-"},
                        60s);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("data rate 100 Hz adopted"), std::string::npos) << r.err;
  std::istringstream in(r.out);
  std::string line;
  std::getline(in, line);
  double sum = 0;
  int rows = 0;
  while (std::getline(in, line)) {
    int seq = 0, status = 0;
    double temp = 0, rate = 0, t = 0;
    ASSERT_EQ(std::sscanf(line.c_str(), "%d,%d,%lf,%lf,%lf", &seq, &status, &temp, &rate, &t), 5);
    sum += rate;
    ++rows;
  }
  ASSERT_EQ(rows, 50);
  EXPECT_NEAR(sum / rows, 10.0, 0.01) << "(Earth's rate is 0.003 deg/s of it)";
  ASSERT_EQ(table_cli(tcp, {"stop", "--all", "--wait"}).exit_code, 0);
}

}  // namespace
