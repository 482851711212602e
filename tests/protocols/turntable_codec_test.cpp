#include "fogrig/protocols/turntable_codec.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "fogrig/protocols/modbus_adu.hpp"

namespace tt = fogrig::protocols::turntable;
namespace mb = fogrig::protocols::modbus;
using Bytes = std::vector<std::uint8_t>;

TEST(TurntableCodec, RtuReadAxis1TelemetryMatchesSpec) {
  const auto pdu = mb::read_registers_pdu(mb::Function::read_input_registers, tt::axis_base(1),
                                          tt::input::kAxisCount);
  EXPECT_EQ(mb::rtu_adu(tt::kUnitId, pdu), (Bytes{0x01, 0x04, 0x01, 0x00, 0x00, 0x1A, 0x70, 0x3D}));
}

TEST(TurntableCodec, TcpReadAxis1TelemetryMatchesSpec) {
  const auto pdu = mb::read_registers_pdu(mb::Function::read_input_registers, tt::axis_base(1),
                                          tt::input::kAxisCount);
  EXPECT_EQ(mb::tcp_adu(1, tt::kUnitId, pdu),
            (Bytes{0x00, 0x01, 0x00, 0x00, 0x00, 0x06, 0x01, 0x04, 0x01, 0x00, 0x00, 0x1A}));
}

TEST(TurntableCodec, RtuRateCommandMatchesSpec) {
  // Axis 1 MODE=RATE and DEMAND_RATE=10.0 deg/s (FC16, 5 registers from 0x0101).
  const auto w = tt::rate_demand(1, 10.0, std::nullopt, tt::WordOrder::abcd);
  EXPECT_EQ(w.address, 0x0101);
  EXPECT_EQ(w.values, (std::vector<std::uint16_t>{0x0003, 0x0000, 0x0000, 0x4120, 0x0000}));
  EXPECT_EQ(mb::rtu_adu(1, mb::write_pdu(w)),
            (Bytes{0x01, 0x10, 0x01, 0x01, 0x00, 0x05, 0x0A, 0x00, 0x03, 0x00, 0x00, 0x00, 0x00, 0x41,
                   0x20, 0x00, 0x00, 0xC1, 0x3F}));
}

TEST(TurntableCodec, RateCommandWithAccelAndCdab) {
  const auto w = tt::rate_demand(3, -10.0, 20.0, tt::WordOrder::cdab);
  EXPECT_EQ(w.address, 0x0301);
  // -10.0f = 0xC1200000, 20.0f = 0x41A00000, low word first in CDAB.
  EXPECT_EQ(w.values, (std::vector<std::uint16_t>{0x0003, 0, 0, 0x0000, 0xC120, 0x0000, 0x41A0}));
}

TEST(TurntableCodec, PositionAndSineCommands) {
  const auto p = tt::position_demand(2, tt::Mode::position, 90.0, 5.0, 10.0, tt::WordOrder::abcd);
  ASSERT_TRUE(p.has_value());
  EXPECT_EQ(p->address, 0x0201);
  ASSERT_EQ(p->values.size(), 7u);
  EXPECT_EQ(p->values[0], 1);
  EXPECT_EQ(p->values[1], 0x055D);  // 90e6 = 0x055D4A80
  EXPECT_EQ(p->values[2], 0x4A80);
  EXPECT_FALSE(tt::position_demand(2, tt::Mode::rate, 1.0, 1.0, 1.0, tt::WordOrder::abcd).has_value());
  EXPECT_FALSE(tt::position_demand(2, tt::Mode::position, 1e9, 1.0, 1.0, tt::WordOrder::abcd).has_value());

  const auto s = tt::sine_demand(1, 5.0, 0.5, 90.0, 3, 50.0, tt::WordOrder::abcd);
  EXPECT_EQ(s.address, 0x0101);
  ASSERT_EQ(s.values.size(), 15u);  // MODE .. SINE_CYCLES
  EXPECT_EQ(s.values[0], 4);
  EXPECT_EQ(s.values[14], 3);  // low word of SINE_CYCLES
}

TEST(TurntableCodec, ControlAndLimitWrites) {
  EXPECT_EQ(tt::axis_control_write(1, tt::axis_control::ENABLE | tt::axis_control::GO),
            (tt::RegisterWrite{0x0100, {0x0003}}));
  EXPECT_EQ(tt::sys_control_write(tt::sys_control::ESTOP), (tt::RegisterWrite{0x0000, {0x0008}}));
  EXPECT_EQ(tt::heartbeat_write(7), (tt::RegisterWrite{0x0002, {7}}));
  EXPECT_EQ(tt::watchdog_write(500), (tt::RegisterWrite{0x0001, {500}}));
  EXPECT_EQ(mb::write_pdu(tt::heartbeat_write(7)), (Bytes{0x06, 0x00, 0x02, 0x00, 0x07}));

  const auto l = tt::limits_write(1, {300.0, 500.0, 170.0, -170.0, true}, tt::WordOrder::abcd);
  ASSERT_TRUE(l.has_value());
  EXPECT_EQ(l->address, 0x0110);
  EXPECT_EQ(l->values.size(), 9u);
  EXPECT_EQ(l->values[8], tt::limit_flags::POSITION_LIMITS_ACTIVE);
  const auto t = tt::tolerances_write(1, {0.05, 0.002, 300}, tt::WordOrder::abcd);
  ASSERT_TRUE(t.has_value());
  EXPECT_EQ(t->address, 0x0119);
  EXPECT_EQ(t->values, (std::vector<std::uint16_t>{0x3D4C, 0xCCCD, 0x0000, 0x07D0, 300}));
}

TEST(TurntableCodec, AxisHoldingRoundTrip) {
  tt::AxisHolding h;
  h.control = 0x0011;
  h.mode = 3;
  h.demand_position_udeg = -123456789;
  h.demand_rate_dps = 200.5f;
  h.demand_accel_dps2 = 50.0f;
  h.sine_amplitude_deg = 1.5f;
  h.sine_frequency_hz = 2.0f;
  h.sine_phase_deg = -30.0f;
  h.sine_cycles = 70000;
  h.limit_rate_dps = 300.0f;
  h.limit_accel_dps2 = 600.0f;
  h.limit_pos_high_udeg = 100000000;
  h.limit_pos_low_udeg = -100000000;
  h.limit_flags = 1;
  h.at_rate_tol_dps = 0.02f;
  h.in_pos_tol_udeg = 1000;
  h.settle_ms = 250;
  for (const auto o : {tt::WordOrder::abcd, tt::WordOrder::cdab}) {
    const auto regs = tt::encode(h, o);
    EXPECT_EQ(tt::decode_axis_holding(regs, o), h);
  }
}

TEST(TurntableCodec, TelemetryRoundTripAndHelpers) {
  tt::AxisTelemetry t;
  t.status = tt::axis_status::ENABLED | tt::axis_status::MOVING | tt::axis_status::AT_RATE;
  t.mode_actual = 3;
  t.position_udeg = 359999999;
  t.revolutions = -3;
  t.rate_dps = -99.75f;
  t.accel_dps2 = 0.5f;
  t.following_error_deg = 0.001f;
  t.fault_code = 3;
  t.reject_code = 4;
  t.sample_counter = 0xDEADBEEF;
  t.timestamp_us = 123456;
  t.motor_current_a = 1.25f;
  t.temperature_c = 31.5f;
  t.factory_rate_max_dps = 500.0f;
  t.factory_accel_max_dps2 = 1000.0f;
  for (const auto o : {tt::WordOrder::abcd, tt::WordOrder::cdab}) {
    const auto regs = tt::encode(t, o);
    EXPECT_EQ(regs.size(), 26u);
    EXPECT_EQ(tt::decode_axis_telemetry(regs, o), t);
  }
  EXPECT_TRUE(t.has(tt::axis_status::AT_RATE));
  EXPECT_FALSE(t.has(tt::axis_status::FAULT));
  EXPECT_EQ(t.fault(), tt::FaultCode::overspeed);
  EXPECT_EQ(t.reject(), tt::RejectCode::accel_over_limit);
  EXPECT_NEAR(t.total_angle_deg(), -3 * 360.0 + 359.999999, 1e-9);

  tt::SystemStatus s;
  s.sys_status = tt::sys_status::REMOTE | tt::sys_status::SIMULATION;
  s.heartbeat_echo = 41;
  s.uptime_s = 100000;
  s.sample_counter = 7;
  const auto regs = tt::encode(s, tt::WordOrder::abcd);
  EXPECT_EQ(regs[1], 0x0100);  // PROTOCOL_VERSION
  EXPECT_EQ(regs[2], 3);       // AXIS_COUNT
  EXPECT_EQ(tt::decode_system_status(regs, tt::WordOrder::abcd), s);
}

TEST(TurntableCodec, DemandCheck) {
  tt::AxisHolding h;
  h.limit_rate_dps = 100.0f;
  h.limit_accel_dps2 = 0.0f;  // unset: the factory limit applies
  h.limit_pos_low_udeg = -90000000;
  h.limit_pos_high_udeg = 90000000;
  h.limit_flags = tt::limit_flags::POSITION_LIMITS_ACTIVE;
  const auto lim = tt::effective_limits(h, 500.0, 200.0);
  EXPECT_DOUBLE_EQ(lim.rate_max_dps, 100.0);
  EXPECT_DOUBLE_EQ(lim.accel_max_dps2, 200.0);
  EXPECT_TRUE(lim.position_limits_active);
  // A user limit above the factory limit is capped.
  h.limit_rate_dps = 900.0f;
  EXPECT_DOUBLE_EQ(tt::effective_limits(h, 500.0, 200.0).rate_max_dps, 500.0);

  auto demand = [&](tt::Mode m, float rate, float accel) {
    tt::AxisHolding d = h;
    d.mode = static_cast<std::uint16_t>(m);
    d.demand_rate_dps = rate;
    d.demand_accel_dps2 = accel;
    return d;
  };
  EXPECT_EQ(tt::check_demand(demand(tt::Mode::rate, 99.0f, 10.0f), lim, 0.0), tt::RejectCode::ok);
  EXPECT_EQ(tt::check_demand(demand(tt::Mode::rate, -101.0f, 10.0f), lim, 0.0), tt::RejectCode::rate_over_limit);
  EXPECT_EQ(tt::check_demand(demand(tt::Mode::rate, 50.0f, 250.0f), lim, 0.0), tt::RejectCode::accel_over_limit);
  EXPECT_EQ(tt::check_demand(demand(tt::Mode::rate, std::numeric_limits<float>::quiet_NaN(), 1.0f), lim, 0.0),
            tt::RejectCode::not_finite);
  auto bad = demand(tt::Mode::rate, 1.0f, 1.0f);
  bad.mode = 9;
  EXPECT_EQ(tt::check_demand(bad, lim, 0.0), tt::RejectCode::bad_mode);

  auto pos = demand(tt::Mode::position, 10.0f, 10.0f);
  pos.demand_position_udeg = 95000000;
  EXPECT_EQ(tt::check_demand(pos, lim, 0.0), tt::RejectCode::position_out_of_limits);
  pos.demand_position_udeg = 85000000;
  EXPECT_EQ(tt::check_demand(pos, lim, 0.0), tt::RejectCode::ok);
  auto rel = demand(tt::Mode::relative_position, 10.0f, 10.0f);
  rel.demand_position_udeg = 20000000;
  EXPECT_EQ(tt::check_demand(rel, lim, 80.0), tt::RejectCode::position_out_of_limits);
  EXPECT_EQ(tt::check_demand(rel, lim, 60.0), tt::RejectCode::ok);

  auto sine = demand(tt::Mode::sine, 0.0f, 10.0f);
  sine.sine_amplitude_deg = 10.0f;
  sine.sine_frequency_hz = 2.0f;  // peak rate 125.7 deg/s > 100
  EXPECT_EQ(tt::check_demand(sine, lim, 0.0), tt::RejectCode::rate_over_limit);
  sine.sine_frequency_hz = 0.5f;  // 31.4 deg/s, 98.7 deg/s^2
  EXPECT_EQ(tt::check_demand(sine, lim, 0.0), tt::RejectCode::ok);

  // Magnitudes are never negative (issue 14): a negative DEMAND_ACCEL is not "0 = the limit".
  EXPECT_EQ(tt::check_demand(demand(tt::Mode::rate, 50.0f, -10.0f), lim, 0.0),
            tt::RejectCode::accel_over_limit);
  EXPECT_EQ(tt::check_demand(demand(tt::Mode::rate, -50.0f, 0.0f), lim, 0.0), tt::RejectCode::ok);
  auto slew = demand(tt::Mode::position, -10.0f, 10.0f);
  slew.demand_position_udeg = 0;
  EXPECT_EQ(tt::check_demand(slew, lim, 0.0), tt::RejectCode::rate_over_limit);
  sine.sine_frequency_hz = 0.0f;
  EXPECT_EQ(tt::check_demand(sine, lim, 0.0), tt::RejectCode::bad_mode);
  sine.sine_frequency_hz = 0.5f;
  sine.demand_accel_dps2 = -1.0f;
  EXPECT_EQ(tt::check_demand(sine, lim, 0.0), tt::RejectCode::accel_over_limit);
}
