// The generic register-map codec driven by drivers/descriptions/tables/fogrig-v1.toml against
// the hand-written turntable codec, over the map's whole surface: every command and setting
// write for many values in both word orders, every read of connect and poll, and the decoding
// of random register blocks; the byte-exact examples of docs/protocols.md §2. Then the server
// side (RegisterImage) and the other shipped maps.
#include "fogrig/protocols/described_table.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <limits>
#include <random>

#include "fogrig/devices/description.hpp"
#include "fogrig/protocols/modbus_adu.hpp"
#include "fogrig/protocols/turntable_codec.hpp"

namespace tt = fogrig::protocols::turntable;
namespace mb = fogrig::protocols::modbus;
namespace desc = fogrig::protocols::desc;
namespace dev = fogrig::devices;
using dev::CommandKind;
using dev::Role;
using Bytes = std::vector<std::uint8_t>;

namespace {

// fogrig-v1 with every 32-bit value in another word order (what `--word-order cdab` does).
std::shared_ptr<const dev::TableMap> v1(tt::WordOrder o) {
  auto m = std::make_shared<dev::TableMap>(*dev::shipped_table("fogrig-v1"));
  const auto wo = o == tt::WordOrder::abcd ? dev::WordOrder::abcd : dev::WordOrder::cdab;
  m->modbus.word_order = wo;
  for (auto& r : m->registers) r.word_order = wo;
  return m;
}

// The generic plan of a command that today's codec gives as one RegisterWrite.
void expect_one_write(const desc::Encoded& e, const tt::RegisterWrite& want, const std::string& what) {
  ASSERT_TRUE(e.ok()) << what << ": " << desc::to_string(e.error) << " " << e.detail;
  ASSERT_EQ(e.plan.writes.size(), 1u) << what;
  const auto& w = e.plan.writes[0];
  EXPECT_EQ(w.area, dev::Area::holding) << what;
  EXPECT_EQ(w.address, want.address) << what;
  EXPECT_EQ(w.values, want.values) << what;
  EXPECT_EQ(w.single, want.values.size() == 1) << what;
  // Byte for byte on the wire: today's driver sends FC06 for one register, FC16 otherwise.
  EXPECT_EQ(desc::pdu(w), mb::write_pdu(want)) << what;
}

int control(const desc::TableCodec& c, const char* name, bool per_axis) {
  const int i = c.map().find_control(name, per_axis);
  EXPECT_GE(i, 0) << name;
  return i;
}

}  // namespace

TEST(DescribedTableV1, ByteExactExamplesOfTheSpec) {
  const desc::TableCodec c(v1(tt::WordOrder::abcd));
  const auto polls = c.poll_reads();
  ASSERT_EQ(polls.size(), 4u);
  // RTU, read axis-1 telemetry (26 input registers from 0x0100); the same over TCP.
  EXPECT_EQ(mb::rtu_adu(1, desc::pdu(polls[1].read)), (Bytes{0x01, 0x04, 0x01, 0x00, 0x00, 0x1A, 0x70, 0x3D}));
  EXPECT_EQ(mb::tcp_adu(1, 1, desc::pdu(polls[1].read)),
            (Bytes{0x00, 0x01, 0x00, 0x00, 0x00, 0x06, 0x01, 0x04, 0x01, 0x00, 0x00, 0x1A}));
  // RTU, axis 1 MODE=RATE and DEMAND_RATE=10.0 (FC16, 5 registers from 0x0101).
  const auto e = c.command(CommandKind::rate, 1, desc::Arguments{}.set(Role::demand_rate, 10.0));
  ASSERT_TRUE(e.ok());
  ASSERT_EQ(e.plan.writes.size(), 1u);
  EXPECT_EQ(mb::rtu_adu(1, desc::pdu(e.plan.writes[0])),
            (Bytes{0x01, 0x10, 0x01, 0x01, 0x00, 0x05, 0x0A, 0x00, 0x03, 0x00, 0x00, 0x00, 0x00, 0x41,
                   0x20, 0x00, 0x00, 0xC1, 0x3F}));
  EXPECT_EQ(e.plan.go, control(c, "GO", true));
  EXPECT_TRUE(e.plan.go_edge);
  // HEARTBEAT = 7: FC06.
  const auto hb = c.command(CommandKind::heartbeat, 0, desc::Arguments{}.set(Role::heartbeat, 7));
  ASSERT_TRUE(hb.ok());
  EXPECT_EQ(desc::pdu(hb.plan.writes.at(0)), (Bytes{0x06, 0x00, 0x02, 0x00, 0x07}));
  // 10.0 -> 0x4120 0x0000 (ABCD).
  const auto& dr = c.map().registers[static_cast<std::size_t>(c.map().role_register(Role::demand_rate))];
  EXPECT_EQ(*c.encode_value(dr, 10.0), (std::vector<std::uint16_t>{0x4120, 0x0000}));
}

TEST(DescribedTableV1, ConnectAndPollReadsAreTodays) {
  // docs/drivers.md: configure = FC03 0x0000 x3, FC03 axis holding blocks x30, FC04 0x0000 x8,
  // FC04 axis blocks x26; a poll = FC04 0x0000 x8, FC04 0x0100/0x0200/0x0300 x26.
  const desc::TableCodec c(v1(tt::WordOrder::abcd));
  std::vector<desc::Read> want{{dev::Area::holding, tt::hold::SYS_CONTROL, tt::hold::kGlobalCount}};
  for (int a = 1; a <= 3; ++a) want.push_back({dev::Area::holding, tt::axis_base(a), tt::hold::kAxisCount});
  want.push_back({dev::Area::input, tt::input::SYS_STATUS, tt::input::kGlobalCount});
  for (int a = 1; a <= 3; ++a) want.push_back({dev::Area::input, tt::axis_base(a), tt::input::kAxisCount});
  std::vector<desc::Read> got;
  for (const auto& b : c.connect_reads()) got.push_back(b.read);
  EXPECT_EQ(got, want);
  got.clear();
  for (const auto& b : c.poll_reads()) got.push_back(b.read);
  EXPECT_EQ(got, std::vector<desc::Read>(want.begin() + 4, want.end()));
  for (const auto& b : c.connect_reads()) EXPECT_EQ(desc::function_code(b.read), b.read.area == dev::Area::holding ? 3 : 4);
}

TEST(DescribedTableV1, EveryCommandWritesTodaysRegisters) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> any(-1000.0, 1000.0);
  std::uniform_real_distribution<double> pos(-2100.0, 2100.0);
  for (const auto o : {tt::WordOrder::abcd, tt::WordOrder::cdab}) {
    const desc::TableCodec c(v1(o));
    for (int trial = 0; trial < 300; ++trial) {
      const int axis = 1 + trial % 3;
      const double r = trial == 0 ? std::nan("") : any(rng), acc = std::fabs(any(rng)), p = pos(rng);
      const std::string what = "trial " + std::to_string(trial) + (o == tt::WordOrder::abcd ? " abcd" : " cdab");
      // rate, with and without an acceleration
      expect_one_write(c.command(CommandKind::rate, axis, desc::Arguments{}.set(Role::demand_rate, r)),
                       tt::rate_demand(axis, r, std::nullopt, o), what + " rate");
      expect_one_write(c.command(CommandKind::rate, axis,
                                 desc::Arguments{}.set(Role::demand_rate, r).set(Role::demand_accel, acc)),
                       tt::rate_demand(axis, r, acc, o), what + " rate+accel");
      // position and relative position (slew and accel)
      for (const auto& [kind, mode] : {std::pair{CommandKind::position, tt::Mode::position},
                                      std::pair{CommandKind::relative_position, tt::Mode::relative_position}}) {
        const auto e = c.command(kind, axis, desc::Arguments{}
                                                 .set(Role::demand_position, p)
                                                 .set(Role::demand_rate, acc / 3)
                                                 .set(Role::demand_accel, acc));
        const auto w = tt::position_demand(axis, mode, p, acc / 3, acc, o);
        ASSERT_TRUE(w.has_value());
        expect_one_write(e, *w, what + " position");
      }
      // sine
      const auto cycles = static_cast<std::uint32_t>(rng() % 100);
      expect_one_write(c.command(CommandKind::sine, axis,
                                 desc::Arguments{}
                                     .set(Role::sine_amplitude, acc / 10)
                                     .set(Role::sine_frequency, acc / 1000)
                                     .set(Role::sine_phase, r)
                                     .set(Role::sine_cycles, cycles)
                                     .set(Role::demand_accel, acc)),
                       tt::sine_demand(axis, acc / 10, acc / 1000, r, cycles, acc, o), what + " sine");
      // limits and tolerances
      const tt::AxisLimits lim{acc, acc * 2, std::fabs(p), -std::fabs(p), trial % 2 == 0};
      auto la = desc::Arguments{}
                    .set(Role::limit_rate, lim.rate_dps)
                    .set(Role::limit_accel, lim.accel_dps2)
                    .set(Role::limit_position_high, lim.position_high_deg)
                    .set(Role::limit_position_low, lim.position_low_deg);
      la.position_limits_active = lim.position_limits_active;
      expect_one_write(c.command(CommandKind::limits, axis, la), *tt::limits_write(axis, lim, o), what + " limits");
      const tt::AxisTolerances tol{acc / 1000, std::fabs(p) / 1000, static_cast<std::uint16_t>(rng() % 60000)};
      expect_one_write(c.command(CommandKind::tolerances, axis,
                                 desc::Arguments{}
                                     .set(Role::at_rate_tolerance, tol.at_rate_tol_dps)
                                     .set(Role::in_position_tolerance, tol.in_position_tol_deg)
                                     .set(Role::settle_time, tol.settle_ms / 1000.0)),
                       *tt::tolerances_write(axis, tol, o), what + " tolerances");
      if (HasFailure()) return;
    }
    for (int axis = 1; axis <= 3; ++axis) {
      expect_one_write(c.command(CommandKind::home, axis), tt::mode_write(axis, tt::Mode::home), "home");
      expect_one_write(c.command(CommandKind::profile, axis), tt::mode_write(axis, tt::Mode::profile), "profile");
      // Control bits over whatever level word the driver keeps.
      for (const std::uint16_t level : {0, 1, 0x1F}) {
        for (const auto& [name, bit] : {std::pair{"ENABLE", tt::axis_control::ENABLE},
                                       std::pair{"GO", tt::axis_control::GO},
                                       std::pair{"STOP", tt::axis_control::STOP},
                                       std::pair{"HOME", tt::axis_control::HOME},
                                       std::pair{"FAULT_RESET", tt::axis_control::FAULT_RESET}}) {
          const auto on = c.control_write(control(c, name, true), axis, level, true);
          const auto want = tt::axis_control_write(axis, static_cast<std::uint16_t>(level | bit));
          EXPECT_EQ(on.address, want.address);
          EXPECT_EQ(on.values, want.values);
          EXPECT_EQ(desc::pdu(on), mb::write_pdu(want));
          const auto off = c.control_write(control(c, name, true), axis, level, false);
          EXPECT_EQ(off.values, tt::axis_control_write(axis, static_cast<std::uint16_t>(level & ~bit)).values);
          EXPECT_EQ(c.control_read(control(c, name, true), axis),
                    (desc::Read{dev::Area::holding, tt::axis_base(axis), 1}));
        }
      }
      const auto stop = c.command(CommandKind::stop, axis);
      ASSERT_TRUE(stop.ok());
      EXPECT_TRUE(stop.plan.writes.empty());
      EXPECT_EQ(stop.plan.go, control(c, "STOP", true));
      const auto en = c.command(CommandKind::enable, axis);
      EXPECT_EQ(en.plan.go, control(c, "ENABLE", true));
      EXPECT_FALSE(en.plan.go_edge);
    }
    for (const auto& [name, bit] : {std::pair{"REQUEST_REMOTE", tt::sys_control::REQUEST_REMOTE},
                                   std::pair{"FAULT_RESET", tt::sys_control::FAULT_RESET},
                                   std::pair{"STOP_ALL", tt::sys_control::STOP_ALL},
                                   std::pair{"ESTOP", tt::sys_control::ESTOP}}) {
      const auto w = c.control_write(control(c, name, false), 0, tt::sys_control::REQUEST_REMOTE, true);
      EXPECT_EQ(w.address, tt::sys_control_write(0).address);
      EXPECT_EQ(w.values, tt::sys_control_write(tt::sys_control::REQUEST_REMOTE | bit).values);
    }
    expect_one_write(c.command(CommandKind::watchdog, 0, desc::Arguments{}.set(Role::watchdog, 0.5)),
                     tt::watchdog_write(500), "watchdog");
    for (const std::uint16_t n : {0, 1, 65535})
      expect_one_write(c.command(CommandKind::heartbeat, 0, desc::Arguments{}.set(Role::heartbeat, n)),
                       tt::heartbeat_write(n), "heartbeat");
  }
}

// Every write vector of turntable_codec_test.cpp, through the described codec: the same
// registers, and the same bytes on the wire.
TEST(DescribedTableV1, EveryVectorOfTheTurntableCodecTestsGivesTheSameWrite) {
  using A = desc::Arguments;
  for (const auto o : {tt::WordOrder::abcd, tt::WordOrder::cdab}) {
    const desc::TableCodec c(v1(o));
    const std::string wo = o == tt::WordOrder::abcd ? " abcd" : " cdab";
    expect_one_write(c.command(CommandKind::rate, 1, A{}.set(Role::demand_rate, 10.0)),
                     tt::rate_demand(1, 10.0, std::nullopt, o), "rate 10" + wo);
    expect_one_write(c.command(CommandKind::rate, 3, A{}.set(Role::demand_rate, -10.0).set(Role::demand_accel, 20.0)),
                     tt::rate_demand(3, -10.0, 20.0, o), "rate -10 accel 20" + wo);
    expect_one_write(c.command(CommandKind::position, 2,
                               A{}.set(Role::demand_position, 90.0).set(Role::demand_rate, 5.0).set(Role::demand_accel, 10.0)),
                     *tt::position_demand(2, tt::Mode::position, 90.0, 5.0, 10.0, o), "position 90" + wo);
    expect_one_write(c.command(CommandKind::sine, 1,
                               A{}.set(Role::sine_amplitude, 5.0)
                                   .set(Role::sine_frequency, 0.5)
                                   .set(Role::sine_phase, 90.0)
                                   .set(Role::sine_cycles, 3)
                                   .set(Role::demand_accel, 50.0)),
                     tt::sine_demand(1, 5.0, 0.5, 90.0, 3, 50.0, o), "sine" + wo);
    auto la = A{}.set(Role::limit_rate, 300.0)
                  .set(Role::limit_accel, 500.0)
                  .set(Role::limit_position_high, 170.0)
                  .set(Role::limit_position_low, -170.0);
    la.position_limits_active = true;
    expect_one_write(c.command(CommandKind::limits, 1, la),
                     *tt::limits_write(1, {300.0, 500.0, 170.0, -170.0, true}, o), "limits" + wo);
    expect_one_write(c.command(CommandKind::tolerances, 1,
                               A{}.set(Role::at_rate_tolerance, 0.05)
                                   .set(Role::in_position_tolerance, 0.002)
                                   .set(Role::settle_time, 0.3)),
                     *tt::tolerances_write(1, {0.05, 0.002, 300}, o), "tolerances" + wo);
    expect_one_write(c.command(CommandKind::heartbeat, 0, A{}.set(Role::heartbeat, 7)), tt::heartbeat_write(7),
                     "heartbeat 7" + wo);
    expect_one_write(c.command(CommandKind::watchdog, 0, A{}.set(Role::watchdog, 0.5)), tt::watchdog_write(500),
                     "watchdog 500" + wo);
    // ENABLE|GO on axis 1; ESTOP on the table.
    const auto go = c.control_write(control(c, "GO", true), 1, tt::axis_control::ENABLE, true);
    EXPECT_EQ(desc::pdu(go), mb::write_pdu(tt::axis_control_write(1, tt::axis_control::ENABLE | tt::axis_control::GO)));
    const auto es = c.control_write(control(c, "ESTOP", false), 0, 0, true);
    EXPECT_EQ(desc::pdu(es), mb::write_pdu(tt::sys_control_write(tt::sys_control::ESTOP)));
  }
  // The telemetry vector of TelemetryRoundTripAndHelpers, decoded by both.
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
    const desc::TableCodec c(v1(o));
    auto reading = c.reading();
    const auto polls = c.poll_reads();
    ASSERT_EQ(polls.at(2).axis, 2);
    c.decode(polls.at(2), tt::encode(t, o), reading);  // axis 2's telemetry block
    const auto& m = c.map();
    EXPECT_EQ(*reading.value(m.find_register("RATE"), 2), t.rate_dps);
    EXPECT_EQ(*reading.value(m.find_register("POSITION"), 2), t.position_deg());
    EXPECT_EQ(*reading.raw(m.find_register("AXIS_SAMPLE_COUNTER"), 2), 0xDEADBEEFu);
    EXPECT_EQ(*c.total_angle_deg(reading, 2), t.total_angle_deg());
    EXPECT_EQ(reading.fault(2)->name, "OVERSPEED");
    EXPECT_EQ(reading.refusal(2)->name, "ACCEL_OVER_LIMIT");
    EXPECT_TRUE(reading.has(dev::FlagRole::at_rate, 2));
    EXPECT_FALSE(reading.has(dev::FlagRole::fault, 2));
  }
}

TEST(DescribedTableV1, RefusesWhatTodaysCodecRefuses) {
  const desc::TableCodec c(v1(tt::WordOrder::abcd));
  // A position beyond int32 micro-degrees (+/-2147 deg), or not a number.
  for (const double p : {2147.5, -1e9, std::nan(""), std::numeric_limits<double>::infinity()}) {
    EXPECT_FALSE(tt::position_demand(1, tt::Mode::position, p, 1.0, 1.0, tt::WordOrder::abcd).has_value());
    const auto e = c.command(CommandKind::position, 1, desc::Arguments{}.set(Role::demand_position, p));
    EXPECT_FALSE(e.ok()) << p;
    EXPECT_EQ(e.detail, "DEMAND_POSITION");
    EXPECT_EQ(e.error, std::isnan(p) || std::isinf(p) ? desc::EncodeError::not_finite
                                                      : desc::EncodeError::out_of_range);
  }
  EXPECT_FALSE(tt::limits_write(1, {1, 1, 3000, 0, true}, tt::WordOrder::abcd).has_value());
  EXPECT_FALSE(c.command(CommandKind::limits, 1, desc::Arguments{}.set(Role::limit_position_high, 3000.0)).ok());
  EXPECT_EQ(c.command(CommandKind::rate, 4, desc::Arguments{}.set(Role::demand_rate, 1.0)).error,
            desc::EncodeError::bad_axis);
}

TEST(DescribedTableV1, DecodesRandomBlocksAsTodaysCodec) {
  std::mt19937 rng(11);
  for (const auto o : {tt::WordOrder::abcd, tt::WordOrder::cdab}) {
    const desc::TableCodec c(v1(o));
    const auto& m = c.map();
    auto reg = [&](const char* name) { return m.find_register(name); };
    for (int trial = 0; trial < 500; ++trial) {
      const int axis = 1 + trial % 3;
      tt::AxisTelemetryRegs tel;
      tt::AxisHoldingRegs hold;
      tt::SystemStatusRegs sys;
      for (auto& w : tel) w = static_cast<std::uint16_t>(rng());
      for (auto& w : hold) w = static_cast<std::uint16_t>(rng());
      for (auto& w : sys) w = static_cast<std::uint16_t>(rng());
      if (trial % 4 == 0) {  // realistic values too
        tt::AxisTelemetry t;
        t.status = static_cast<std::uint16_t>(rng());
        t.mode_actual = static_cast<std::uint16_t>(rng() % 7);
        t.position_udeg = static_cast<std::int32_t>(rng() % 360000000);
        t.revolutions = static_cast<std::int32_t>(rng() % 100) - 50;
        t.rate_dps = static_cast<float>(static_cast<int>(rng() % 2000) - 1000) / 7.0f;
        t.fault_code = static_cast<std::uint16_t>(rng() % 14);
        t.reject_code = static_cast<std::uint16_t>(rng() % 11);
        t.sample_counter = static_cast<std::uint32_t>(rng());
        tel = tt::encode(t, o);
      }
      auto reading = c.reading();
      for (const auto& b : c.connect_reads()) {
        if (b.axis != 0 && b.axis != axis) continue;
        const bool holding = b.read.area == dev::Area::holding;
        if (b.axis == 0)
          holding ? c.decode(b, std::span(hold).first(3), reading) : c.decode(b, sys, reading);
        else
          holding ? c.decode(b, hold, reading) : c.decode(b, tel, reading);
      }
      const auto t = tt::decode_axis_telemetry(tel, o);
      const auto h = tt::decode_axis_holding(hold, o);
      const auto s = tt::decode_system_status(sys, o);
      auto same = [&](const char* name, int ax, double want) {
        const auto got = reading.value(reg(name), ax);
        ASSERT_TRUE(got.has_value()) << name;
        if (std::isnan(want)) {
          EXPECT_TRUE(std::isnan(*got)) << name;
        } else {
          EXPECT_EQ(std::bit_cast<std::uint64_t>(*got), std::bit_cast<std::uint64_t>(want))
              << name << " " << *got << " vs " << want;
        }
      };
      same("STATUS", axis, t.status);
      same("MODE_ACTUAL", axis, t.mode_actual);
      same("POSITION", axis, t.position_deg());
      same("RATE", axis, t.rate_dps);
      same("ACCEL", axis, t.accel_dps2);
      same("FOLLOWING_ERROR", axis, t.following_error_deg);
      same("AXIS_SAMPLE_COUNTER", axis, t.sample_counter);
      same("TIMESTAMP_US", axis, t.timestamp_us / 1e6);
      same("MOTOR_CURRENT", axis, t.motor_current_a);
      same("TEMPERATURE", axis, t.temperature_c);
      same("FACTORY_RATE_MAX", axis, t.factory_rate_max_dps);
      same("FACTORY_ACCEL_MAX", axis, t.factory_accel_max_dps2);
      EXPECT_EQ(*c.total_angle_deg(reading, axis), t.total_angle_deg());
      EXPECT_EQ(*reading.raw(reg("AXIS_SAMPLE_COUNTER"), axis), t.sample_counter);
      // Flags: every STATUS bit by name; the names list as status_bits_to_string does.
      std::string names;
      for (const auto n : reading.flags_on(axis))  // append, not "|" + string: PR105329
        names.append(names.empty() ? "" : "|").append(n);
      EXPECT_EQ(names.empty() ? std::string("-") : names, tt::status_bits_to_string(t.status));
      EXPECT_EQ(reading.has(dev::FlagRole::at_rate, axis), t.has(tt::axis_status::AT_RATE));
      EXPECT_EQ(reading.has(dev::FlagRole::rejected, axis), t.has(tt::axis_status::CMD_REJECTED));
      // Codes to names, with the vendor code.
      const auto f = reading.fault(axis);
      ASSERT_TRUE(f.has_value());
      EXPECT_EQ(f->vendor_code, t.fault_code);
      if (t.fault_code <= 12) {
        EXPECT_EQ(f->name, tt::to_string(t.fault()));
      } else {
        EXPECT_EQ(f->name, "UNKNOWN(" + std::to_string(t.fault_code) + ")");
      }
      EXPECT_EQ(f->active, t.fault_code != 0);
      const auto r = reading.refusal(axis);
      EXPECT_EQ(r->vendor_code, t.reject_code);
      if (t.reject_code <= 9) {
        EXPECT_EQ(r->name, tt::to_string(t.reject()));
      }
      if (t.mode_actual < 7) {
        EXPECT_EQ(static_cast<int>(*reading.mode_actual(axis)), t.mode_actual);
      } else {
        EXPECT_FALSE(reading.mode_actual(axis).has_value());
      }
      // The holding block (user limits, tolerances, control word).
      same("AXIS_CONTROL", axis, h.control);
      same("MODE", axis, h.mode);
      same("DEMAND_POSITION", axis, tt::udeg_to_deg(h.demand_position_udeg));
      same("DEMAND_RATE", axis, h.demand_rate_dps);
      same("DEMAND_ACCEL", axis, h.demand_accel_dps2);
      same("SINE_CYCLES", axis, h.sine_cycles);
      same("LIMIT_RATE", axis, h.limit_rate_dps);
      same("LIMIT_POS_HIGH", axis, tt::udeg_to_deg(h.limit_pos_high_udeg));
      same("LIMIT_POS_LOW", axis, tt::udeg_to_deg(h.limit_pos_low_udeg));
      same("AT_RATE_TOL", axis, h.at_rate_tol_dps);
      same("IN_POS_TOL", axis, tt::udeg_to_deg(h.in_pos_tol_udeg));
      same("SETTLE_MS", axis, h.settle_ms / 1000.0);
      // The table's registers and flags.
      same("SYS_STATUS", 0, s.sys_status);
      same("UPTIME_S", 0, s.uptime_s);
      same("SAMPLE_COUNTER", 0, s.sample_counter);
      same("HEARTBEAT_ECHO", 0, s.heartbeat_echo);
      names.clear();
      for (const auto n : reading.flags_on(0))  // append, not "|" + string: PR105329
        names.append(names.empty() ? "" : "|").append(n);
      EXPECT_EQ(names.empty() ? std::string("-") : names, tt::sys_status_bits_to_string(s.sys_status));
      if (HasFailure()) return;
    }
  }
}

TEST(DescribedTableV1, ImageFollowsTheMapsAddressRules) {
  // The address rules of register map v1 (docs/protocols.md §2 and fogrig-mock's slave):
  // every address in the map readable, writes only to holding registers, never half a value.
  desc::RegisterImage img(v1(tt::WordOrder::abcd));
  auto req = [](std::uint8_t fc, std::uint16_t a, std::uint16_t n) {
    desc::ServerRequest r;
    r.function = fc;
    r.address = a;
    r.count = n;
    r.values.assign(fc == 3 || fc == 4 || fc == 1 || fc == 2 ? 0 : n, 0);
    return r;
  };
  auto check = [&](const desc::ServerRequest& r) {
    const auto e = img.check(r);
    return e ? static_cast<int>(*e) : 0;
  };
  for (std::uint32_t a = 0; a < 0x0400; ++a) {
    const auto addr = static_cast<std::uint16_t>(a);
    const bool hold = tt::locate(tt::Table::holding, addr).has_value();
    const bool in = tt::locate(tt::Table::input, addr).has_value();
    EXPECT_EQ(check(req(3, addr, 1)), hold ? 0 : 2) << a;
    EXPECT_EQ(check(req(4, addr, 1)), in ? 0 : 2) << a;
    const auto loc = tt::locate(tt::Table::holding, addr);
    const int write1 = !loc ? 2 : (loc->reg->width == 1 ? 0 : 3);
    EXPECT_EQ(check(req(6, addr, 1)), write1) << a;
  }
  EXPECT_EQ(check(req(4, 0x0100, 26)), 0);
  EXPECT_EQ(check(req(4, 0x0100, 27)), 2);
  EXPECT_EQ(check(req(16, 0x0104, 2)), 0);
  EXPECT_EQ(check(req(16, 0x0105, 2)), 3);  // the second half of DEMAND_RATE + a half
  EXPECT_EQ(check(req(1, 0, 1)), 1);        // no coils in map v1: a function it does not have
  EXPECT_EQ(check(req(0x2B, 0, 1)), 1);
  // Typed access by role; the encoding a client reads is the hand-written one.
  ASSERT_TRUE(img.set(Role::rate, 2, 12.5));
  ASSERT_TRUE(img.set(Role::position, 2, 90.0));
  ASSERT_TRUE(img.set_flag(dev::FlagRole::at_rate, 2, true));
  img.set_fault(2, 3);
  tt::AxisTelemetry t;
  t.rate_dps = 12.5f;
  t.position_udeg = 90000000;
  t.status = tt::axis_status::AT_RATE;
  t.fault_code = 3;
  const auto words = img.read(dev::Area::input, 0x0200, 26);
  const auto want = tt::encode(t, tt::WordOrder::abcd);
  EXPECT_EQ(words, std::vector<std::uint16_t>(want.begin(), want.end()));
  EXPECT_EQ(img.read(dev::Area::input, 0x0001, 2), (std::vector<std::uint16_t>{0x0100, 3}));  // constants
  // A client's write: what changed, and the control bits as levels.
  desc::ServerRequest w;
  w.function = 6;
  w.address = 0x0100;
  w.count = 1;
  w.values = {tt::axis_control::ENABLE | tt::axis_control::GO};
  std::vector<desc::RegisterImage::Change> changes;
  img.execute(w, &changes);
  ASSERT_EQ(changes.size(), 1u);
  EXPECT_EQ(changes[0].reg, img.map().find_register("AXIS_CONTROL"));
  EXPECT_EQ(changes[0].axis, 1);
  EXPECT_EQ(changes[0].after, 3u);
  EXPECT_TRUE(img.control(img.map().find_control("GO", true), 1));
  EXPECT_FALSE(img.control(img.map().find_control("STOP", true), 1));
  img.execute(w, &changes);
  EXPECT_TRUE(changes.empty());  // the same value again changes nothing
  // The response PDUs a server sends.
  EXPECT_EQ(desc::response_pdu(w, {}), mb::write_single_response_pdu(0x0100, 3));
  const auto rd = req(4, 0x0200, 26);
  EXPECT_EQ(desc::response_pdu(rd, img.execute(rd)), mb::read_response_pdu(mb::Function::read_input_registers, words));
}

TEST(DescribedTableV1, ServerRequestParsingAgreesWithTheRegisterFunctions) {
  for (const auto& pdu : {mb::read_registers_pdu(mb::Function::read_input_registers, 0x100, 26),
                          mb::read_registers_pdu(mb::Function::read_holding_registers, 0, 126),
                          mb::write_single_pdu(2, 7), mb::write_multiple_pdu(0x101, std::vector<std::uint16_t>{1, 2, 3}),
                          Bytes{0x10, 0x01, 0x01, 0x00, 0x02, 0x03, 0, 0, 0}, Bytes{0x2B}, Bytes{}}) {
    const auto a = mb::parse_request(pdu);
    const auto b = desc::parse_server_request(pdu);
    ASSERT_EQ(a.index(), b.index());
    if (const auto* e = std::get_if<mb::Exception>(&a)) {
      EXPECT_EQ(*e, std::get<mb::Exception>(b));
    } else {
      const auto& x = std::get<mb::Request>(a);
      const auto& y = std::get<desc::ServerRequest>(b);
      EXPECT_EQ(static_cast<std::uint8_t>(x.function), y.function);
      EXPECT_EQ(x.address, y.address);
      EXPECT_EQ(x.count, y.count);
      EXPECT_EQ(x.values, y.values);
    }
  }
}

TEST(DescribedTableV1, PollScheduleHonoursPollPeriods) {
  const desc::TableCodec c(dev::shipped_table("dual-axis"));
  desc::PollSchedule s(c);
  using namespace std::chrono_literals;
  const std::chrono::steady_clock::time_point t0{};
  EXPECT_EQ(s.due(t0).size(), 5u);        // the table block, then telemetry + flags per axis
  EXPECT_EQ(s.due(t0 + 20ms).size(), 4u);  // the table block waits for its 100 ms
  EXPECT_EQ(s.due(t0 + 100ms).size(), 5u);
}

// ---- the other shipped maps -----------------------------------------------------------------

TEST(DescribedTable, PlcTableCountsCdabAndCoils) {
  const desc::TableCodec c(dev::shipped_table("plc-1axis"));
  // 12.345 deg/s as int32 counts of 0.001 deg/s in CDAB: 12345 = 0x00003039 -> 0x3039 0x0000;
  // MODE and DEMAND_VEL are apart: two FC16 requests (the PLC takes no FC06).
  const auto e = c.command(CommandKind::rate, 1,
                           desc::Arguments{}.set(Role::demand_rate, 12.345).set(Role::demand_accel, 50.0));
  ASSERT_TRUE(e.ok()) << e.detail;
  ASSERT_EQ(e.plan.writes.size(), 2u);
  EXPECT_EQ(e.plan.writes[0], (desc::Write{dev::Area::holding, 0x0010, {1}, false}));
  EXPECT_EQ(e.plan.writes[1], (desc::Write{dev::Area::holding, 0x0014, {0x3039, 0x0000, 0x1388, 0x0000}, false}));
  EXPECT_EQ(desc::pdu(e.plan.writes[0]), (Bytes{0x10, 0x00, 0x10, 0x00, 0x01, 0x02, 0x00, 0x01}));
  // -45.5 deg position: -455000 counts = 0xFFF90EA8 -> CDAB 0x0EA8 0xFFF9.
  const auto p = c.command(CommandKind::position, 1, desc::Arguments{}.set(Role::demand_position, -45.5));
  ASSERT_TRUE(p.ok());
  ASSERT_EQ(p.plan.writes.size(), 2u);  // 0x0011 is not in the map: MODE apart from the demands
  EXPECT_EQ(p.plan.writes[0], (desc::Write{dev::Area::holding, 0x0010, {2}, false}));
  EXPECT_EQ(p.plan.writes[1], (desc::Write{dev::Area::holding, 0x0012, {0x0EA8, 0xFFF9, 0, 0, 0, 0}, false}));
  // Coils: GO is FC15 of one coil (single_write = false); FC01 reads it back.
  const int go = c.map().find_control("GO", true);
  EXPECT_EQ(e.plan.go, go);
  const auto w = c.control_write(go, 1, 0, true);
  EXPECT_EQ(desc::pdu(w), (Bytes{0x0F, 0x00, 0x01, 0x00, 0x01, 0x01, 0x01}));
  EXPECT_EQ(desc::pdu(c.control_read(go, 1)), (Bytes{0x01, 0x00, 0x01, 0x00, 0x01}));
  // Status word in holding registers (read-only), inverted e-stop bit, fault word bits.
  desc::RegisterImage img(c.map_ptr());
  img.set(Role::position, 1, 123.4567);
  img.set(Role::rate, 1, -0.5);
  img.set_flag(dev::FlagRole::estop, 1, false);  // ESTOP_OK set
  img.set_flag(dev::FlagRole::at_rate, 1, true);
  img.set_raw(c.map().role_register(Role::fault_code), 1, 0b10010);
  const auto words = img.read(dev::Area::holding, 0, 9);
  EXPECT_EQ(words[0], 0x0044);  // AT_SPEED | ESTOP_OK
  EXPECT_EQ(words[4], static_cast<std::uint16_t>(1234567 & 0xFFFF));
  EXPECT_EQ(words[5], static_cast<std::uint16_t>(1234567 >> 16));
  auto reading = c.reading();
  c.decode(c.poll_reads().at(0), words, reading);
  EXPECT_NEAR(*reading.value(Role::position, 1), 123.4567, 1e-12);
  EXPECT_DOUBLE_EQ(*reading.value(Role::rate, 1), -0.5);
  EXPECT_FALSE(reading.has(dev::FlagRole::estop, 1));
  const auto f = reading.fault(1);
  EXPECT_TRUE(f->active);
  EXPECT_EQ(f->name, "OVERTEMP");  // the lowest bit set
  EXPECT_EQ(f->role, static_cast<int>(dev::FaultRole::over_temperature));
  EXPECT_EQ(f->vendor_code, 0b10010);
  // The status word is read-only, the coils writable.
  desc::ServerRequest wr;
  wr.function = 16;
  wr.address = 0;
  wr.count = 1;
  wr.values = {0};
  EXPECT_EQ(img.check(wr), mb::Exception::illegal_data_address);
  wr.function = 15;
  wr.address = 1;
  wr.values = {1};
  EXPECT_FALSE(img.check(wr).has_value());
  // A read of a block the map reads whole is answered, its gaps as 0 (setpoints: 0x10..0x25,
  // nothing described at 0x18..0x1F); past the block and outside the registers it is not.
  desc::ServerRequest rd;
  rd.function = 3;
  rd.address = 0x10;
  rd.count = 22;
  EXPECT_FALSE(img.check(rd).has_value());
  EXPECT_EQ(img.read(dev::Area::holding, 0x18, 1), std::vector<std::uint16_t>{0});
  rd.address = 0x18;
  rd.count = 15;  // 0x18..0x26: 0x26 is neither a register nor in a block
  EXPECT_EQ(img.check(rd), mb::Exception::illegal_data_address);
  // A write into a gap is still refused.
  wr.function = 16;
  wr.address = 0x18;
  wr.count = 1;
  wr.values = {0};
  EXPECT_EQ(img.check(wr), mb::Exception::illegal_data_address);
  const auto pdu = desc::pdu(desc::Write{dev::Area::coil, 0, {1, 0, 1, 1}, false});
  const auto parsed = desc::parse_server_request(pdu);
  ASSERT_TRUE(std::holds_alternative<desc::ServerRequest>(parsed));
  EXPECT_EQ(std::get<desc::ServerRequest>(parsed).values, (std::vector<std::uint16_t>{1, 0, 1, 1}));
  EXPECT_EQ(c.command(CommandKind::sine, 1).error, desc::EncodeError::no_such_command);
}

TEST(DescribedTable, DualAxisLayoutLevelRunAndConfirmation) {
  const desc::TableCodec c(dev::shipped_table("dual-axis"));
  const auto& m = c.map();
  // Axis 2's blocks at their own bases.
  std::vector<desc::Read> reads;
  for (const auto& b : c.poll_reads()) reads.push_back(b.read);
  EXPECT_EQ(reads, (std::vector<desc::Read>{{dev::Area::input, 0x0000, 4},
                                            {dev::Area::input, 0x2000, 13},
                                            {dev::Area::discrete, 0x0000, 6},
                                            {dev::Area::input, 0x2040, 13},
                                            {dev::Area::discrete, 0x0010, 6}}));
  // A rate: MODE (VEL = 2) and SPEED (f32 CDAB) in one FC16, RUN raised as a level.
  const auto e = c.command(CommandKind::rate, 2, desc::Arguments{}.set(Role::demand_rate, -10.0));
  ASSERT_TRUE(e.ok());
  ASSERT_EQ(e.plan.writes.size(), 2u);  // MODE at 0x1101, SPEED at 0x1106: not contiguous
  EXPECT_EQ(e.plan.writes[0], (desc::Write{dev::Area::holding, 0x1101, {2}, true}));
  EXPECT_EQ(e.plan.writes[1], (desc::Write{dev::Area::holding, 0x1106, {0x0000, 0xC120}, false}));
  EXPECT_FALSE(e.plan.go_edge);
  // Stop: MODE = IDLE, RUN lowered.
  const auto s = c.command(CommandKind::stop, 2);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s.plan.writes.at(0), (desc::Write{dev::Area::holding, 0x1101, {0}, true}));
  EXPECT_EQ(s.plan.release, std::vector<int>{m.find_control("RUN", true)});
  // f64 target; phase in radians; the watchdog in 100 ms steps.
  const auto p = c.command(CommandKind::position, 1, desc::Arguments{}.set(Role::demand_position, 1.5));
  EXPECT_EQ(p.plan.writes.at(0).values, (std::vector<std::uint16_t>{3, 0x3FF8, 0, 0, 0, 0, 0, 0, 0}));
  const auto sn = c.command(CommandKind::sine, 1, desc::Arguments{}.set(Role::sine_phase, 180.0).set(Role::sine_amplitude, 1).set(Role::sine_frequency, 1));
  ASSERT_TRUE(sn.ok());
  const auto& phase = m.registers[static_cast<std::size_t>(m.role_register(Role::sine_phase))];
  EXPECT_EQ(*c.encode_value(phase, 180.0),
            (std::vector<std::uint16_t>{static_cast<std::uint16_t>(std::bit_cast<std::uint32_t>(3.14159265f) >> 16),
                                        static_cast<std::uint16_t>(std::bit_cast<std::uint32_t>(3.14159265f))}));
  const auto wd = c.command(CommandKind::watchdog, 0, desc::Arguments{}.set(Role::watchdog, 2.0));
  EXPECT_EQ(wd.plan.writes.at(0).values, std::vector<std::uint16_t>{20});
  // Confirmation: the u32 counter moved, AT_SPEED (a discrete input), mode VEL, rate within 3 x tol.
  desc::RegisterImage img(c.map_ptr());
  img.set(Role::counter, 2, 41);
  img.set(Role::rate, 2, -10.02);
  img.set(Role::mode_actual, 2, 2);
  img.set_flag(dev::FlagRole::at_rate, 2, true);
  desc::Ticket t;
  t.axis = 2;
  t.goal = desc::Ticket::Goal::at_rate;
  t.rate_dps = -10.0;
  t.at_rate_tol_dps = 0.01;
  t.counter = 41;
  EXPECT_FALSE(c.confirms(t, img.reading()));  // no controller update since the GO
  img.set(Role::counter, 2, 42);
  EXPECT_TRUE(c.confirms(t, img.reading()));  // 0.02 <= 3 x 0.01
  img.set(Role::rate, 2, -10.04);
  EXPECT_FALSE(c.confirms(t, img.reading()));
  img.set(Role::rate, 2, -10.0);
  img.set_flag(dev::FlagRole::fault, 2, true);
  EXPECT_FALSE(c.confirms(t, img.reading()));
  // Flags inverted: POWER_FAIL clear means power ok.
  EXPECT_TRUE(img.reading().has(dev::FlagRole::power_ok, 0));
  // Codes with explicit roles.
  img.set_fault(1, 0x12);
  EXPECT_EQ(img.reading().fault(1)->role, static_cast<int>(dev::FaultRole::following_error));
  EXPECT_EQ(img.reading().fault(1)->name, "TRACKING");
  EXPECT_EQ(m.capabilities[1].position_deg, (std::pair<double, double>{-90.0, 90.0}));
  EXPECT_FALSE(m.capabilities[0].position_deg.has_value());
}
