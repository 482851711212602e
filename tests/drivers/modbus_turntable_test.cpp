#include "fogrig/drivers/modbus_turntable.hpp"

#include <gtest/gtest.h>
#include <modbus/modbus.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "async_test_util.hpp"
#include "test_table.hpp"

namespace {

using namespace std::chrono_literals;
using fogrig::Deg;
using fogrig::DegPerSec;
using fogrig::DegPerSec2;
using fogrig::errc;
using fogrig::drivers::TableEvent;
using fogrig::drivers::Turntable;
using fogrig::test::Request;
using fogrig::test::run_until;
using fogrig::test::TestTable;
using fogrig::test::wait;
namespace tt = fogrig::protocols::turntable;
namespace drv = fogrig::drivers;
using Kind = TableEvent::Kind;

std::vector<std::uint16_t> f32(float v, tt::WordOrder o = tt::WordOrder::abcd) {
  std::array<std::uint16_t, 2> r{};
  tt::put_f32(r, v, o);
  return {r[0], r[1]};
}

struct Fixture : ::testing::Test {
  explicit Fixture(tt::WordOrder o = tt::WordOrder::abcd) : table(o) { opt.word_order = o; }

  std::unique_ptr<Turntable> make() {
    auto t =
        drv::make_modbus_turntable(io, drv::TurntableEndpoint::tcp("127.0.0.1", table.port()), opt);
    t->subscribe_events([this](const TableEvent& e) { events.push_back(e); });
    t->subscribe_telemetry([this](const drv::TableTelemetry&) { ++polls; });
    return t;
  }
  std::unique_ptr<Turntable> active() {
    auto t = make();
    EXPECT_FALSE(wait(io, [&](auto d) { t->async_configure(d); }));
    EXPECT_FALSE(wait(io, [&](auto d) { t->async_activate(d); }));
    return t;
  }
  bool saw(Kind k, int axis = -1) const {
    return std::any_of(events.begin(), events.end(), [&](const TableEvent& e) {
      return e.kind == k && (axis < 0 || e.axis == axis);
    });
  }
  const TableEvent* find(Kind k) const {
    for (const auto& e : events)
      if (e.kind == k) return &e;
    return nullptr;
  }

  boost::asio::io_context io;
  TestTable table;
  drv::TurntableOptions opt;
  std::vector<TableEvent> events;
  int polls = 0;
};

struct ModbusTurntable : Fixture {};
struct ModbusTurntableCdab : Fixture {
  ModbusTurntableCdab() : Fixture(tt::WordOrder::cdab) {}
};

TEST_F(ModbusTurntable, ConfigureReadsTheStateAndPollsEveryAxisAt50Hz) {
  table.edit_axis(2, [](tt::AxisTelemetry& t) {
    t.status = tt::axis_status::ENABLED | tt::axis_status::MOVING | tt::axis_status::AT_RATE;
    t.mode_actual = static_cast<std::uint16_t>(tt::Mode::rate);
    t.rate_dps = -12.5f;
    t.position_udeg = 123'456'789;
    t.revolutions = -2;
  });
  auto t = make();
  EXPECT_EQ(t->state(), Turntable::State::unconfigured);
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_configure(d); }));
  EXPECT_EQ(t->state(), Turntable::State::inactive);
  ASSERT_TRUE(run_until(io, [&] { return polls >= 5; }));
  const auto& a2 = t->telemetry().axis(2);
  EXPECT_TRUE(a2.moving());
  EXPECT_TRUE(a2.at_rate());
  EXPECT_EQ(a2.mode(), tt::Mode::rate);
  EXPECT_DOUBLE_EQ(a2.rate().value, -12.5);
  EXPECT_NEAR(a2.position().value, 123.456789, 1e-9);
  EXPECT_NEAR(a2.total_angle().value, -720 + 123.456789, 1e-9);
  EXPECT_DOUBLE_EQ(a2.factory_rate_max().value, 500.0);
  EXPECT_TRUE(t->telemetry().system.has(tt::sys_status::AMP_POWER_OK));
  EXPECT_TRUE(saw(Kind::at_rate, 2));

  // The connect reads the holding blocks first (the actual state), then each poll is one FC04
  // for the globals and one FC04 of 26 registers per axis (docs/protocols.md example 01 04 01 00 00 1A).
  const auto reqs = table.requests();
  ASSERT_GE(reqs.size(), 8u);
  EXPECT_EQ(reqs[0], (Request{0x03, 0x0000, 3, {}}));
  EXPECT_EQ(reqs[1], (Request{0x03, 0x0100, 30, {}}));
  EXPECT_EQ(reqs[4], (Request{0x04, 0x0000, 8, {}}));
  EXPECT_EQ(reqs[5], (Request{0x04, 0x0100, 26, {}}));
  EXPECT_EQ(reqs[6], (Request{0x04, 0x0200, 26, {}}));
  EXPECT_EQ(reqs[7], (Request{0x04, 0x0300, 26, {}}));
  EXPECT_TRUE(table.writes().empty()) << "configure must not write anything";
}

TEST_F(ModbusTurntable, MotionNeedsActive) {
  auto t = make();
  EXPECT_EQ(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{10}, std::nullopt, d); }),
            make_error_code(errc::not_active));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_configure(d); }));
  EXPECT_EQ(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{10}, std::nullopt, d); }),
            make_error_code(errc::not_active));
  EXPECT_EQ(wait(io, [&](auto d) { t->async_enable(1, true, d); }),
            make_error_code(errc::not_active));
  EXPECT_EQ(wait(io, [&](auto d) { t->async_set_rate(7, DegPerSec{10}, std::nullopt, d); }),
            std::make_error_code(std::errc::invalid_argument));
  EXPECT_TRUE(table.writes().empty());
}

TEST_F(ModbusTurntable, ActivateEnableAndSetRateWriteExactlyTheMap) {
  auto t = make();
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_configure(d); }));
  table.clear_log();
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_activate(d); }));
  EXPECT_EQ(t->state(), Turntable::State::active);
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(1, true, d); }));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{10}, DegPerSec2{5}, d); }));
  std::vector<Request> expected{
      {0x06, 0x0000, 1, {0x0001}},  // SYS_CONTROL REQUEST_REMOTE
      {0x06, 0x0100, 1, {0x0001}},  // AXIS_CONTROL ENABLE
  };
  // MODE=RATE, DEMAND_POSITION=0, DEMAND_RATE=10.0 (0x4120 0x0000), DEMAND_ACCEL=5.0 in one FC16.
  std::vector<std::uint16_t> demand{0x0003, 0, 0, 0x4120, 0x0000};
  const auto acc = f32(5.0f);
  demand.insert(demand.end(), acc.begin(), acc.end());
  expected.push_back({0x10, 0x0101, 7, demand});
  expected.push_back({0x06, 0x0100, 1, {0x0003}});  // ENABLE|GO
  expected.push_back({0x06, 0x0100, 1, {0x0001}});  // GO released, ENABLE kept
  EXPECT_EQ(table.writes(), expected);
  EXPECT_FLOAT_EQ(table.axis(1).rate_dps, 10.0f);
  EXPECT_TRUE(run_until(io, [&] { return saw(Kind::at_rate, 1); }));

  // Without an acceleration the demand is the 5 registers of the docs/protocols.md example.
  table.clear_log();
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{10}, std::nullopt, d); }));
  ASSERT_GE(table.writes().size(), 1u);
  EXPECT_EQ(table.writes()[0], (Request{0x10, 0x0101, 5, {0x0003, 0, 0, 0x4120, 0x0000}}));
}

TEST_F(ModbusTurntable, TableRejectionComesBackByName) {
  auto t = active();
  // Not enabled: the table refuses the GO.
  const auto ec = wait(io, [&](auto d) { t->async_set_rate(2, DegPerSec{10}, std::nullopt, d); });
  EXPECT_EQ(ec, fogrig::make_reject_error(tt::RejectCode::not_enabled));
  EXPECT_EQ(ec.message(), "REJECT NOT_ENABLED");
  EXPECT_EQ(fogrig::reject_code(ec), tt::RejectCode::not_enabled);
  ASSERT_TRUE(saw(Kind::reject, 2));
  EXPECT_EQ(find(Kind::reject)->reject, tt::RejectCode::not_enabled);
  // A second rejection while CMD_REJECTED is still set is reported again (no edge needed).
  events.clear();
  EXPECT_EQ(wait(io, [&](auto d) { t->async_set_rate(2, DegPerSec{10}, std::nullopt, d); }),
            fogrig::make_reject_error(tt::RejectCode::not_enabled));
  EXPECT_TRUE(saw(Kind::reject, 2));
  EXPECT_EQ(t->state(), Turntable::State::active) << "a rejection is an answer, not a driver error";
}

TEST_F(ModbusTurntable, LimitCheckRefusesBeforeSending) {
  auto t = active();
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(1, true, d); }));
  table.clear_log();
  // User limit 300 deg/s (factory 500): 400 is refused by the driver, nothing is written.
  auto ec = wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{400}, std::nullopt, d); });
  EXPECT_EQ(ec, fogrig::make_refusal(tt::RejectCode::rate_over_limit));
  EXPECT_NE(ec.message().find("RATE_OVER_LIMIT"), std::string::npos);
  ec = wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{10}, DegPerSec2{600}, d); });
  EXPECT_EQ(ec, fogrig::make_refusal(tt::RejectCode::accel_over_limit));
  ec = wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{std::nan("")}, std::nullopt, d); });
  EXPECT_EQ(ec, fogrig::make_refusal(tt::RejectCode::not_finite));
  // Axis 3 has position limits +/-90 deg.
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(3, true, d); }));
  table.clear_log();
  ec = wait(io, [&](auto d) { t->async_move_to(3, Deg{120}, DegPerSec{10}, DegPerSec2{10}, d); });
  EXPECT_EQ(ec, fogrig::make_refusal(tt::RejectCode::position_out_of_limits));
  // Sine: 10 deg at 5 Hz peaks at 314 deg/s > 300.
  ec = wait(io, [&](auto d) {
    t->async_sine(1, drv::SineDemand{Deg{10}, 5.0, Deg{0}, 0, DegPerSec2{10}}, d);
  });
  EXPECT_EQ(ec, fogrig::make_refusal(tt::RejectCode::rate_over_limit));
  EXPECT_TRUE(table.writes().empty());
  // Limits above the factory's are refused too.
  ec = wait(io, [&](auto d) { t->async_set_limits(1, tt::AxisLimits{600, 100, 0, 0, false}, d); });
  EXPECT_EQ(ec, fogrig::make_refusal(tt::RejectCode::rate_over_limit));
  EXPECT_TRUE(table.writes().empty());
}

TEST_F(ModbusTurntable, PositionSineHomeStopAndResetCommands) {
  auto t = active();
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(3, true, d); }));
  table.clear_log();
  ASSERT_FALSE(
      wait(io, [&](auto d) { t->async_move_to(3, Deg{45.5}, DegPerSec{20}, DegPerSec2{40}, d); }));
  auto w = table.writes();
  ASSERT_EQ(w.size(), 3u);
  std::vector<std::uint16_t> demand{0x0001};
  std::array<std::uint16_t, 2> pos{};
  tt::put_i32(pos, 45'500'000, tt::WordOrder::abcd);
  demand.insert(demand.end(), pos.begin(), pos.end());
  for (float v : {20.0f, 40.0f}) {
    const auto r = f32(v);
    demand.insert(demand.end(), r.begin(), r.end());
  }
  EXPECT_EQ(w[0], (Request{0x10, 0x0301, 7, demand}));
  EXPECT_EQ(w[1], (Request{0x06, 0x0300, 1, {0x0003}}));
  EXPECT_EQ(table.axis(3).position_udeg, 45'500'000);
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::in_position, 3); }));

  // Relative: checked against the position read just before (45.5 + 50 > 90 is refused).
  EXPECT_EQ(
      wait(io, [&](auto d) { t->async_move_by(3, Deg{50}, DegPerSec{20}, DegPerSec2{40}, d); }),
      fogrig::make_refusal(tt::RejectCode::position_out_of_limits));
  table.clear_log();
  ASSERT_FALSE(
      wait(io, [&](auto d) { t->async_move_by(3, Deg{-10}, DegPerSec{20}, DegPerSec2{40}, d); }));
  EXPECT_EQ(table.writes()[0].values[0], 0x0002);  // RELATIVE_POSITION
  EXPECT_EQ(table.axis(3).position_udeg, 35'500'000);

  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(1, true, d); }));
  table.clear_log();
  ASSERT_FALSE(wait(io, [&](auto d) {
    t->async_sine(1, drv::SineDemand{Deg{2}, 1.5, Deg{90}, 4, DegPerSec2{50}}, d);
  }));
  w = table.writes();
  ASSERT_GE(w.size(), 1u);
  EXPECT_EQ(w[0].address, 0x0101);
  EXPECT_EQ(w[0].count, 15);  // MODE .. SINE_CYCLES
  EXPECT_EQ(w[0].values[0], 0x0004);
  EXPECT_EQ(table.holding(1).sine_frequency_hz, 1.5f);
  EXPECT_EQ(table.holding(1).sine_cycles, 4u);

  table.clear_log();
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_stop(1, d); }));
  EXPECT_EQ(table.writes(),
            (std::vector<Request>{{0x06, 0x0100, 1, {0x0005}}, {0x06, 0x0100, 1, {0x0001}}}));

  // Axis 2 not enabled: the table refuses the HOME's GO.
  EXPECT_EQ(wait(io, [&](auto d) { t->async_home(2, d); }),
            fogrig::make_reject_error(tt::RejectCode::not_enabled));
  table.clear_log();
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(2, true, d); }));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_home(2, d); }));
  EXPECT_EQ(table.writes()[1], (Request{0x06, 0x0201, 1, {0x0006}}));  // MODE=HOME
  EXPECT_TRUE(table.axis(2).status & tt::axis_status::HOMED);

  table.clear_log();
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_stop_all(d); }));
  EXPECT_EQ(table.writes(),
            (std::vector<Request>{{0x06, 0x0000, 1, {0x0005}}, {0x06, 0x0000, 1, {0x0001}}}));

  table.clear_log();
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_fault_reset(d); }));
  w = table.writes();
  ASSERT_EQ(w.size(), 8u);
  EXPECT_EQ(w[0], (Request{0x06, 0x0000, 1, {0x0003}}));  // REMOTE|FAULT_RESET
  EXPECT_EQ(w[2], (Request{0x06, 0x0100, 1, {0x0011}}));  // ENABLE|FAULT_RESET on axis 1
}

TEST_F(ModbusTurntable, SetRateHonoursFactoryLimitsWhenNoUserLimit) {
  auto t = active();
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(1, true, d); }));
  // Raise the user limit to the factory's: 450 deg/s then passes the check and the table accepts.
  ASSERT_FALSE(wait(io, [&](auto d) {
    t->async_set_limits(1, tt::AxisLimits{500, 800, 0, 0, false}, d);
  }));
  EXPECT_FLOAT_EQ(table.holding(1).limit_rate_dps, 500.0f);
  EXPECT_FALSE(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{450}, std::nullopt, d); }));
  ASSERT_FALSE(wait(io, [&](auto d) {
    t->async_set_tolerances(1, tt::AxisTolerances{0.05, 0.002, 150}, d);
  }));
  EXPECT_EQ(table.holding(1).settle_ms, 150);
  EXPECT_EQ(table.holding(1).in_pos_tol_udeg, 2000);
}

TEST_F(ModbusTurntable, EstopLatchesAndFaultResetClearsIt) {
  auto t = active();
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(1, true, d); }));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_estop(d); }));
  EXPECT_TRUE(table.saw_estop());
  EXPECT_EQ(t->state(), Turntable::State::inactive);
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::fault, 1); }));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_activate(d); }));
  // Enabling a faulted axis fails with the fault's name.
  const auto ec = wait(io, [&](auto d) { t->async_enable(1, true, d); });
  EXPECT_EQ(ec, fogrig::make_fault_error(tt::FaultCode::estop));
  EXPECT_EQ(ec.message(), "FAULT ESTOP");
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_fault_reset(d); }));
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::fault_cleared, 1); }));
  // ENABLE is raised again with an edge (written low first).
  table.clear_log();
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(1, true, d); }));
  EXPECT_EQ(table.writes(),
            (std::vector<Request>{{0x06, 0x0100, 1, {0x0000}}, {0x06, 0x0100, 1, {0x0001}}}));
}

TEST_F(ModbusTurntable, WatchdogGetsHeartbeats) {
  auto t = active();
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_set_watchdog(200ms, d); }));
  EXPECT_EQ(table.holding(1).control, 0);  // nothing else touched
  ASSERT_TRUE(run_until(io, [&] { return table.heartbeat() >= 3; }));
  // The heartbeat is echoed by the table and read back in the telemetry.
  ASSERT_TRUE(run_until(io, [&] { return t->telemetry().system.heartbeat_echo >= 3; }));
}

TEST_F(ModbusTurntableCdab, WordOrderCdabSwapsEvery32BitValue) {
  table.edit_axis(1, [](tt::AxisTelemetry& a) {
    a.rate_dps = 3.25f;
    a.position_udeg = 1'000'001;
  });
  auto t = active();
  ASSERT_TRUE(run_until(io, [&] { return polls >= 1; }));
  EXPECT_DOUBLE_EQ(t->telemetry().axis(1).rate().value, 3.25);
  EXPECT_EQ(t->telemetry().axis(1).raw.position_udeg, 1'000'001);
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(1, true, d); }));
  table.clear_log();
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{10}, std::nullopt, d); }));
  EXPECT_EQ(table.writes()[0], (Request{0x10, 0x0101, 5, {0x0003, 0, 0, 0x0000, 0x4120}}));
  EXPECT_FLOAT_EQ(table.axis(1).rate_dps, 10.0f);
}

// The timeouts of these tests also bound the requests that must succeed (configure, activate,
// enable; writes are never retried), so they leave room for a loaded host's scheduling: the
// table under test never answers the requests that are to time out, whatever the timeout.
TEST_F(ModbusTurntable, SilentSlaveTimesOutAndTheLinkIsReopened) {
  opt.response_timeout = 500ms;
  opt.read_retries = 1;
  opt.reconnect_min = 20ms;
  auto t = active();
  table.set_silent(true);
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::link_down); }));
  EXPECT_EQ(find(Kind::link_down)->error, make_error_code(errc::timeout));
  EXPECT_FALSE(find(Kind::link_down)->unsafe);
  EXPECT_EQ(t->state(), Turntable::State::inactive) << "a link loss drops Active";
  EXPECT_EQ(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{1}, std::nullopt, d); }),
            make_error_code(errc::disconnected));
  table.set_silent(false);
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::link_up); }));
  const int before = polls;
  ASSERT_TRUE(run_until(io, [&] { return polls >= before + 3; }));
  EXPECT_GE(table.connections(), 2);
}

TEST_F(ModbusTurntable, AReadThatTimesOutOnceIsRetried) {
  opt.response_timeout = 1000ms;  // generous: a slow but answered read must not count as a timeout
  opt.read_retries = 1;
  auto t = make();
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_configure(d); }));
  ASSERT_TRUE(run_until(io, [&] { return polls >= 1; }));
  table.ignore_next(1, 0x04);  // one poll read goes unanswered
  const int before = polls;
  ASSERT_TRUE(run_until(io, [&] { return polls >= before + 3; }));
  EXPECT_FALSE(saw(Kind::driver_error));
  EXPECT_FALSE(saw(Kind::link_down));
  EXPECT_EQ(table.connections(), 1);
}

TEST_F(ModbusTurntable, AGoWhoseReplyIsLostIsNotResentAndTheTableIsStopped) {
  opt.response_timeout = 500ms;
  opt.read_retries = 2;
  opt.reconnect_min = 20ms;
  auto t = active();
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(1, true, d); }));
  table.clear_log();
  table.ignore_next(1, 0x10);  // the demand's FC16 arrives, is applied, its reply is lost
  const auto ec = wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{20}, std::nullopt, d); });
  EXPECT_EQ(ec, make_error_code(errc::timeout));
  int demands = 0;
  for (const auto& w : table.writes()) demands += w.function == 0x10 && w.address == 0x0101;
  EXPECT_EQ(demands, 1) << "a write that can move the table is sent once";
  // Its effect is unknown, so the driver treats the table as moving: controlled stop.
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::safety_stop); }));
  ASSERT_TRUE(run_until(io, [&] { return table.saw_stop_all(); }));
  EXPECT_EQ(t->state(), Turntable::State::inactive);
}

TEST_F(ModbusTurntable, ExceptionReplyIsADriverErrorNotALinkLoss) {
  auto t = active();
  ASSERT_TRUE(run_until(io, [&] { return polls >= 1; }));
  table.set_read_exception(0x04);  // server device failure
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::driver_error); }));
  EXPECT_EQ(find(Kind::driver_error)->error, make_error_code(errc::modbus_exception));
  EXPECT_FALSE(saw(Kind::link_down));
  EXPECT_FALSE(saw(Kind::safety_stop)) << "nothing was moving";
  table.set_read_exception(0);
}

TEST_F(ModbusTurntable, DriverErrorWhileMovingStopsAllAxes) {
  auto t = active();
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(1, true, d); }));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{100}, std::nullopt, d); }));
  ASSERT_TRUE(run_until(io, [&] { return t->telemetry().axis(1).moving(); }));
  table.set_read_exception(0x04);
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::safety_stop); }));
  table.set_read_exception(0);
  const auto* e = find(Kind::safety_stop);
  // The STOP_ALL write went through, but the read that should confirm it failed: e-stop.
  EXPECT_TRUE(table.saw_stop_all());
  EXPECT_FALSE(e->confirmed);
  EXPECT_TRUE(e->estop_sent);
  EXPECT_TRUE(table.saw_estop());
  EXPECT_FLOAT_EQ(table.axis(1).rate_dps, 0.0f);
  EXPECT_EQ(t->state(), Turntable::State::inactive);
}

TEST_F(ModbusTurntable, SafetyStopIsConfirmedWhenTheTableAnswers) {
  auto t = active();
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(1, true, d); }));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{100}, std::nullopt, d); }));
  ASSERT_TRUE(run_until(io, [&] { return t->telemetry().axis(1).moving(); }));
  // One failing read (an exception reply is not retried), then the table answers again.
  table.fail_next_reads(0x04, 1);
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::safety_stop); }));
  EXPECT_TRUE(find(Kind::safety_stop)->confirmed);
  EXPECT_FALSE(find(Kind::safety_stop)->estop_sent);
  EXPECT_FALSE(table.saw_estop());
  EXPECT_EQ(find(Kind::safety_stop)->error, make_error_code(errc::modbus_exception));
  EXPECT_TRUE(table.saw_stop_all());
  EXPECT_FLOAT_EQ(table.axis(1).rate_dps, 0.0f);
}

TEST_F(ModbusTurntable, LinkLostWhileMovingIsUnsafeAndStateIsReadOnReconnect) {
  opt.response_timeout = 500ms;
  opt.reconnect_min = 20ms;
  auto t = active();
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(1, true, d); }));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{50}, std::nullopt, d); }));
  ASSERT_TRUE(run_until(io, [&] { return t->telemetry().axis(1).moving(); }));
  table.set_refuse(true);
  table.drop_client();
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::link_down); }));
  EXPECT_TRUE(find(Kind::link_down)->unsafe);
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::safety_stop); }));
  const auto* s = find(Kind::safety_stop);
  EXPECT_FALSE(s->confirmed);
  // The table kept moving meanwhile (our stop never arrived); on reconnect the driver reads the
  // state first, sees it moving and stops it.
  const auto requests_before = table.requests().size();
  table.set_refuse(false);
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::link_up); }));
  const auto reqs = table.requests();
  ASSERT_GT(reqs.size(), requests_before);
  EXPECT_EQ(reqs[requests_before].function, 0x03)
      << "first request after reconnect reads the state";
  ASSERT_TRUE(run_until(io, [&] { return table.saw_stop_all(); }));
  ASSERT_TRUE(run_until(io, [&] { return !t->telemetry().axis(1).moving(); }));
  EXPECT_EQ(t->state(), Turntable::State::inactive);
}

TEST_F(ModbusTurntable, ConfigureFailsCleanlyWithoutAServer) {
  drv::TurntableOptions o;
  o.response_timeout = 100ms;
  // A port nobody listens on: the test table's listener is closed when it goes.
  std::uint16_t dead_port = 0;
  {
    TestTable tmp;
    dead_port = tmp.port();
  }
  auto t = drv::make_modbus_turntable(io, drv::TurntableEndpoint::tcp("127.0.0.1", dead_port), o);
  const auto ec = wait(io, [&](auto d) { t->async_configure(d); });
  EXPECT_EQ(ec, std::make_error_code(std::errc::connection_refused));
  EXPECT_EQ(t->state(), Turntable::State::unconfigured);
}

TEST_F(ModbusTurntable, DestroyingWithWorkInFlightDropsHandlers) {
  auto t = active();
  bool called = false;
  t->async_set_rate(1, DegPerSec{1}, std::nullopt, [&](std::error_code) { called = true; });
  t.reset();  // joins the worker; the queued completion must not touch the dead object
  fogrig::test::run_for(io, 50ms);
  EXPECT_FALSE(called);
}

TEST(ModbusTurntableRtu, CommandsAndTelemetryOverRtuOnAPty) {
  // The same driver over Modbus RTU (115200 8E1, slave 1): the test table serves the pty master
  // with libmodbus's RTU engine, the driver opens the slave end by name.
  TestTable table(tt::WordOrder::abcd, TestTable::Transport::rtu);
  boost::asio::io_context io;
  auto t = drv::make_modbus_turntable(io, drv::TurntableEndpoint::rtu(table.rtu_device()));
  int polls = 0;
  t->subscribe_telemetry([&](const drv::TableTelemetry&) { ++polls; });
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_configure(d); }));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_activate(d); }));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_enable(1, true, d); }));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{10}, std::nullopt, d); }));
  EXPECT_EQ(table.writes()[2], (Request{0x10, 0x0101, 5, {0x0003, 0, 0, 0x4120, 0x0000}}));
  EXPECT_FLOAT_EQ(table.axis(1).rate_dps, 10.0f);
  ASSERT_TRUE(run_until(io, [&] { return polls >= 3 && t->telemetry().axis(1).at_rate(); }));
  EXPECT_DOUBLE_EQ(t->telemetry().axis(1).rate().value, 10.0);
  EXPECT_EQ(wait(io, [&](auto d) { t->async_set_rate(2, DegPerSec{10}, std::nullopt, d); }),
            fogrig::make_reject_error(tt::RejectCode::not_enabled));
}

TEST(TurntableEndpoint, ParsesHostPort) {
  const auto e = drv::TurntableEndpoint::parse_tcp("127.0.0.1:1502");
  ASSERT_TRUE(e);
  EXPECT_EQ(e->host, "127.0.0.1");
  EXPECT_EQ(e->port, 1502);
  EXPECT_EQ(drv::TurntableEndpoint::parse_tcp("[::1]:502")->host, "::1");
  EXPECT_FALSE(drv::TurntableEndpoint::parse_tcp("localhost"));
  EXPECT_FALSE(drv::TurntableEndpoint::parse_tcp("host:"));
  EXPECT_FALSE(drv::TurntableEndpoint::parse_tcp("host:99999"));
  EXPECT_FALSE(drv::TurntableEndpoint::parse_tcp("host:12a"));
}

// Issue 16: endpoints printed as "rtu:/dev/x@1152008E1"; for people they read as the device,
// the baud and the frame format apart.
TEST(TurntableEndpoint, DescribesItselfForPeople) {
  auto r = drv::TurntableEndpoint::rtu("/dev/ttyUSB0");
  r.baud = 115200;
  r.parity = 'E';
  r.stop_bits = 1;
  EXPECT_EQ(r.describe(), "rtu:/dev/ttyUSB0 115200 8E1");
  r.baud = 19200;
  r.parity = 'N';
  r.stop_bits = 2;
  EXPECT_EQ(r.describe(), "rtu:/dev/ttyUSB0 19200 8N2");
  EXPECT_EQ(drv::TurntableEndpoint::tcp("127.0.0.1", 1502).describe(), "tcp://127.0.0.1:1502");
}

TEST(TurntableErrors, VerdictsHaveNamesAndKinds) {
  const auto r = fogrig::make_reject_error(tt::RejectCode::fault_active);
  EXPECT_EQ(r.message(), "REJECT FAULT_ACTIVE");
  EXPECT_EQ(fogrig::table_verdict(r), fogrig::TableVerdict::rejected);
  const auto f = fogrig::make_fault_error(tt::FaultCode::overspeed);
  EXPECT_EQ(f.message(), "FAULT OVERSPEED");
  EXPECT_EQ(fogrig::fault_code(f), tt::FaultCode::overspeed);
  EXPECT_FALSE(fogrig::reject_code(f));
  EXPECT_NE(fogrig::make_refusal(tt::RejectCode::ok),
            fogrig::make_reject_error(tt::RejectCode::ok));
  EXPECT_FALSE(fogrig::table_verdict(make_error_code(errc::timeout)));
}

// ---- another client has touched the table (issue 15 §1) -------------------------------------

// Another Modbus client (an mbpoll session) writes registers and goes: what it leaves behind.
void other_client_writes(std::uint16_t port, const std::vector<Request>& writes) {
  modbus_t* c = modbus_new_tcp("127.0.0.1", port);
  ASSERT_NE(c, nullptr);
  modbus_set_slave(c, 1);
  ASSERT_EQ(modbus_connect(c), 0) << modbus_strerror(errno);
  for (const auto& w : writes) {
    const int rc = w.function == 0x06
                       ? modbus_write_register(c, w.address, w.values[0])
                       : modbus_write_registers(c, w.address, static_cast<int>(w.values.size()),
                                                w.values.data());
    EXPECT_NE(rc, -1) << modbus_strerror(errno);
  }
  modbus_close(c);
  modbus_free(c);
}

// The README's mbpoll session: remote, ENABLE, MODE=RATE at 5 deg/s, ENABLE|GO -- left high.
std::vector<Request> mbpoll_session(float rate_dps) {
  const auto r = f32(rate_dps);
  return {{0x06, 0x0000, 1, {0x0001}},
          {0x06, 0x0100, 1, {0x0000}},
          {0x06, 0x0100, 1, {0x0001}},
          {0x10, 0x0101, 5, {0x0003, 0, 0, r[0], r[1]}},
          {0x06, 0x0100, 1, {0x0003}}};
}

TEST_F(ModbusTurntable, GoLeftHighByAnotherClientIsLoweredFirstSoTheCommandIsAnEdge) {
  other_client_writes(table.port(), mbpoll_session(5.0f));
  ASSERT_FLOAT_EQ(table.axis(1).rate_dps, 5.0f);
  ASSERT_EQ(table.holding(1).control, 0x0003) << "GO left high";
  auto t = active();
  table.clear_log();
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{20}, DegPerSec2{100}, d); }));
  EXPECT_FLOAT_EQ(table.axis(1).rate_dps, 20.0f) << "the GO was no rising edge";
  const auto w = table.writes();
  ASSERT_EQ(w.size(), 4u);
  EXPECT_EQ(w[1], (Request{0x06, 0x0100, 1, {0x0001}}));  // GO lowered first
  EXPECT_EQ(w[2], (Request{0x06, 0x0100, 1, {0x0003}}));  // then raised: the edge
  EXPECT_EQ(w[3], (Request{0x06, 0x0100, 1, {0x0001}}));  // released
  // The next command finds GO low (our release) and writes no extra lowering.
  table.clear_log();
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{-3}, std::nullopt, d); }));
  EXPECT_EQ(table.writes().size(), 3u);
  EXPECT_FLOAT_EQ(table.axis(1).rate_dps, -3.0f);
}

TEST_F(ModbusTurntable, StopAndStopAllLeftHighAreLoweredFirst) {
  const auto turning = [](tt::AxisTelemetry& a) {
    a.rate_dps = 8.0f;
    a.status |= tt::axis_status::MOVING;
  };
  // STOP left high on axis 1 by another client; the axis turns (a GO the panel gave since).
  other_client_writes(table.port(), {{0x06, 0x0100, 1, {0x0001}}, {0x06, 0x0100, 1, {0x0005}}});
  table.edit_axis(1, turning);
  {
    auto t = make();
    ASSERT_FALSE(wait(io, [&](auto d) { t->async_configure(d); }));
    ASSERT_FALSE(wait(io, [&](auto d) { t->async_stop(1, d); }));
    EXPECT_FLOAT_EQ(table.axis(1).rate_dps, 0.0f) << "the STOP was no rising edge";
  }
  // STOP_ALL left high: the safety stop must still be an edge.
  other_client_writes(table.port(), {{0x06, 0x0000, 1, {0x0005}}});
  table.edit_axis(1, turning);
  auto t = make();
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_configure(d); }));
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_stop_all(d); }));
  EXPECT_FLOAT_EQ(table.axis(1).rate_dps, 0.0f) << "the STOP_ALL was no rising edge";
  for (int axis = 1; axis <= 3; ++axis) {
    const auto ticket = t->last_command(axis);
    ASSERT_TRUE(ticket) << axis;
    EXPECT_EQ(ticket->goal, drv::MotionTicket::Goal::at_rest);
  }
}

TEST_F(ModbusTurntable, TicketsConfirmOnlyThisCommandsDemandAfterItsGo) {
  other_client_writes(table.port(), mbpoll_session(5.0f));
  auto t = active();
  EXPECT_FALSE(t->last_command(1)) << "no command of ours yet";
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{20}, std::nullopt, d); }));
  const auto ticket = t->last_command(1);
  ASSERT_TRUE(ticket);
  EXPECT_EQ(ticket->goal, drv::MotionTicket::Goal::at_rate);
  EXPECT_DOUBLE_EQ(ticket->rate_dps, 20.0);
  EXPECT_EQ(drv::describe(*ticket), "AT_RATE 20 deg/s");
  // The read-back itself ran after the GO: it confirms.
  EXPECT_TRUE(drv::confirms(*ticket, t->telemetry().axis(1)));
  // What the axis showed before (AT_RATE at 5 deg/s), even with a newer counter: no.
  auto stale = t->telemetry().axis(1);
  stale.raw.rate_dps = 5.0f;
  EXPECT_FALSE(drv::confirms(*ticket, stale));
  // AT_RATE at 20 deg/s but from an update before the GO: no.
  auto early = t->telemetry().axis(1);
  early.raw.sample_counter = ticket->counter;
  EXPECT_FALSE(drv::confirms(*ticket, early));
  auto faulted = t->telemetry().axis(1);
  faulted.raw.status |= tt::axis_status::FAULT;
  EXPECT_FALSE(drv::confirms(*ticket, faulted));
  // A move: IN_POSITION at the demanded target only (axis 1 has no position limits: modulo 360).
  ASSERT_FALSE(wait(io, [&](auto d) { t->async_stop(1, d); }));
  EXPECT_EQ(t->last_command(1)->goal, drv::MotionTicket::Goal::at_rest);
  ASSERT_FALSE(
      wait(io, [&](auto d) { t->async_move_to(1, Deg{45}, DegPerSec{10}, DegPerSec2{5}, d); }));
  const auto move = *t->last_command(1);
  EXPECT_EQ(move.goal, drv::MotionTicket::Goal::in_position);
  EXPECT_DOUBLE_EQ(move.target_deg, 45.0);
  EXPECT_TRUE(drv::confirms(move, t->telemetry().axis(1)));
  auto wrapped = t->telemetry().axis(1);
  wrapped.raw.position_udeg = 45'000'000 + 360'000'000;  // one turn on: the same place
  wrapped.raw.revolutions = 0;
  EXPECT_TRUE(drv::confirms(move, wrapped));
  auto elsewhere = t->telemetry().axis(1);
  elsewhere.raw.position_udeg = 0;  // IN_POSITION still set, at the old target
  EXPECT_FALSE(drv::confirms(move, elsewhere));
  // A relative step adds to the target the axis holds.
  ASSERT_FALSE(
      wait(io, [&](auto d) { t->async_move_by(1, Deg{-10}, DegPerSec{10}, DegPerSec2{5}, d); }));
  EXPECT_DOUBLE_EQ(t->last_command(1)->target_deg, 35.0);
  EXPECT_TRUE(drv::confirms(*t->last_command(1), t->telemetry().axis(1)));
  // A refused command leaves no ticket to wait for.
  EXPECT_TRUE(wait(io, [&](auto d) { t->async_set_rate(1, DegPerSec{400}, std::nullopt, d); }));
  EXPECT_FALSE(t->last_command(1));
}

// REJECT_CODE / CMD_REJECTED are sticky in the controller: a connect that finds them set is no
// event (the next `fogrig table status` must not print a REJECT it did not cause).
TEST_F(ModbusTurntable, AStickyRejectFoundAtConnectIsNoEvent) {
  table.edit_axis(2, [](tt::AxisTelemetry& a) {
    a.status |= tt::axis_status::CMD_REJECTED;
    a.reject_code = static_cast<std::uint16_t>(tt::RejectCode::not_enabled);
  });
  auto t = active();
  ASSERT_TRUE(run_until(io, [&] { return polls >= 3; }));
  EXPECT_FALSE(saw(Kind::reject)) << "an old verdict reported as this connection's";
  EXPECT_EQ(t->telemetry().axis(2).reject(), tt::RejectCode::not_enabled);  // still readable
  // This connection's own refused command is reported.
  EXPECT_EQ(wait(io, [&](auto d) { t->async_set_rate(2, DegPerSec{10}, std::nullopt, d); }),
            fogrig::make_reject_error(tt::RejectCode::not_enabled));
  EXPECT_TRUE(saw(Kind::reject, 2));
}

}  // namespace
