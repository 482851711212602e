// "A new table map needs a TOML file and no code": a two-axis table fogrig has never seen,
// described here in the test, served by an independent peer (pymodbus, tests/devices/table_peer.py,
// which knows the map from its own layout only). The description-driven codec's reads, decoded,
// give the values the peer shows; its commands, sent through libmodbus, are what the peer decodes.
#include <gtest/gtest.h>
#include <modbus.h>

#include <cerrno>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "fogrig/devices/description.hpp"
#include "fogrig/protocols/described_table.hpp"
#include "process.hpp"

namespace dev = fogrig::devices;
namespace desc = fogrig::protocols::desc;
using namespace std::chrono_literals;

namespace {

const char* kPython = "/usr/bin/python3";  // Debian's, where python3-pymodbus lives

// Written from the layout in tests/devices/table_peer.py's docstring, with docs/devices.md.
const char* kDescription = R"(# ACME RT-2, described in the test
[device]
kind = "modbus-table"
name = "acme-rt2"
summary = "a two-axis table fogrig has no code for: DCBA floats in rad/s and rpm, coils, discrete inputs"
axes = 2

[modbus]
unit_id = 5
word_order = "dcba"

[axis]
base = { holding = [0x0400, 0x0440], input = [0x0800, 0x0840], coil = [0, 8], discrete = [0, 8] }

[axis.registers]
MODE      = { area = "holding", offset = 0, role = "mode" }
SPEED_SET = { area = "holding", offset = 1, type = "f32", role = "demand_rate", unit = "rad/s" }
ACCEL_SET = { area = "holding", offset = 3, type = "f32", role = "demand_accel", unit = "rad/s^2" }
POS_SET   = { area = "holding", offset = 5, type = "i32", role = "demand_position", unit = "mdeg" }
STATE     = { area = "input", offset = 0 }
ACT_SPEED = { area = "input", offset = 1, type = "f32", role = "rate", unit = "rpm" }
ACT_POS   = { area = "input", offset = 3, type = "i32", role = "position", unit = "mdeg" }
CYCLE     = { area = "input", offset = 5, role = "counter" }
ERR       = { area = "input", offset = 6, role = "fault_code" }
C_ENABLE  = { area = "coil", offset = 0 }
C_START   = { area = "coil", offset = 1 }
C_HALT    = { area = "coil", offset = 2 }
DI_AT_SPEED = { area = "discrete", offset = 0 }
DI_IN_POS   = { area = "discrete", offset = 1 }

[axis.flags]
MOVING   = { register = "STATE", bit = 1, role = "moving" }
FAULT    = { register = "STATE", bit = 5, role = "fault" }
AT_SPEED = { register = "DI_AT_SPEED", role = "at_rate" }
IN_POS   = { register = "DI_IN_POS", role = "in_position" }

[axis.controls]
ENABLE = { register = "C_ENABLE", kind = "level" }
START  = { register = "C_START", kind = "edge" }
HALT   = { register = "C_HALT", kind = "edge" }

[[axis.blocks]]
name = "telemetry"
area = "input"
offset = 0
count = 7

[[axis.blocks]]
name = "flags"
area = "discrete"
offset = 0
count = 2

[axis.modes]
IDLE  = { code = 0, role = "off" }
SPEED = { code = 5, role = "rate" }
MOVE  = { code = 7, role = "position" }

[axis.faults]
NONE = 0
OVERSPEED_TRIP = { code = 0x21, role = "overspeed" }
DRIVE = 0x40

[axis.commands]
rate     = { writes = ["MODE", "SPEED_SET"], optional = ["ACCEL_SET"], go = "START" }
position = { writes = ["MODE", "POS_SET"], go = "START" }
stop     = { go = "HALT" }
enable   = { go = "ENABLE" }

[confirm]
counter = "CYCLE"
)";

std::vector<std::string> lines_of(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> out;
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

struct Ctx {
  modbus_t* ctx = nullptr;
  ~Ctx() {
    if (ctx) {
      modbus_close(ctx);
      modbus_free(ctx);
    }
  }
};

// One codec read through libmodbus: registers as words, bits as 0/1 words.
std::vector<std::uint16_t> read(modbus_t* c, const desc::Read& r) {
  std::vector<std::uint16_t> w(r.count);
  int n = -1;
  if (r.area == dev::Area::holding || r.area == dev::Area::input) {
    n = r.area == dev::Area::holding ? modbus_read_registers(c, r.address, r.count, w.data())
                                     : modbus_read_input_registers(c, r.address, r.count, w.data());
  } else {
    std::vector<std::uint8_t> bits(r.count);
    n = r.area == dev::Area::coil ? modbus_read_bits(c, r.address, r.count, bits.data())
                                  : modbus_read_input_bits(c, r.address, r.count, bits.data());
    for (std::size_t i = 0; i < bits.size(); ++i) w[i] = bits[i];
  }
  EXPECT_EQ(n, r.count) << modbus_strerror(errno);
  return w;
}

void write(modbus_t* c, const desc::Write& w) {
  int n = -1;
  const int count = static_cast<int>(w.values.size());
  if (w.area == dev::Area::holding) {
    n = w.single ? modbus_write_register(c, w.address, w.values[0])
                 : modbus_write_registers(c, w.address, count, w.values.data());
  } else {
    ASSERT_EQ(w.area, dev::Area::coil);
    std::vector<std::uint8_t> bits(w.values.begin(), w.values.end());
    n = w.single ? modbus_write_bit(c, w.address, bits[0])
                 : modbus_write_bits(c, w.address, count, bits.data());
  }
  EXPECT_EQ(n, w.single ? 1 : count) << modbus_strerror(errno);
}

}  // namespace

TEST(TablePeer, ATableDescribedInTheTestIsReadAndCommandedThroughAnIndependentPeer) {
  ASSERT_TRUE(std::filesystem::exists(kPython)) << kPython << " is needed (python3-pymodbus)";
  fogrig::test::TempDir dir;
  {
    std::ofstream f(dir.file("acme.toml"));
    f << kDescription;
  }
  const auto loaded = dev::load_description_file(dir.file("acme.toml"));
  for (const auto& d : loaded.diagnostics) ADD_FAILURE() << dev::format_diagnostic(d, "acme.toml");
  ASSERT_TRUE(loaded.ok());
  ASSERT_TRUE(loaded.description->table);
  const desc::TableCodec codec(loaded.description->table);

  const std::string log = dir.file("writes.log");
  auto child = fogrig::test::Child::spawn(
      {kPython, std::string(FOGRIG_SOURCE_DIR) + "/tests/devices/table_peer.py", "--log", log},
      dir.file("stderr.txt"));  // killed by pid when the test ends
  const auto ready = child.wait_for_line("READY port=", 20s);
  ASSERT_TRUE(ready) << fogrig::test::read_file(dir.file("stderr.txt"));
  const int port = std::stoi(ready->substr(11));

  Ctx c;
  c.ctx = modbus_new_tcp("127.0.0.1", port);
  ASSERT_NE(c.ctx, nullptr);
  ASSERT_EQ(modbus_set_slave(c.ctx, codec.map().modbus.unit_id), 0);
  modbus_set_response_timeout(c.ctx, 2, 0);  // a Python server on a loaded machine
  ASSERT_EQ(modbus_connect(c.ctx), 0) << modbus_strerror(errno);

  // Connect: every block of both axes, decoded into engineering values.
  auto reading = codec.reading();
  const auto reads = codec.connect_reads();
  ASSERT_EQ(reads.size(), 4u);  // telemetry and flags, axis by axis
  for (const auto& b : reads) codec.decode(b, read(c.ctx, b.read), reading);
  EXPECT_FLOAT_EQ(static_cast<float>(*reading.value(dev::Role::rate, 2)), 9.0f);  // 1.5 rpm
  EXPECT_NEAR(*reading.value(dev::Role::position, 2), -12.345, 1e-12);
  EXPECT_EQ(*reading.raw(dev::Role::counter, 2), 77u);
  EXPECT_TRUE(reading.has(dev::FlagRole::moving, 2));
  EXPECT_TRUE(reading.has(dev::FlagRole::at_rate, 2));
  EXPECT_FALSE(reading.has(dev::FlagRole::in_position, 2));
  EXPECT_FALSE(reading.has(dev::FlagRole::fault, 2));
  const auto f = reading.fault(2);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->name, "OVERSPEED_TRIP");
  EXPECT_EQ(f->role, static_cast<int>(dev::FaultRole::overspeed));
  EXPECT_EQ(f->vendor_code, 0x21);
  EXPECT_EQ(*reading.value(dev::Role::rate, 1), 0.0);
  EXPECT_FALSE(reading.has(dev::FlagRole::moving, 1));

  // Commands on axis 2: enable (a level coil), a rate with an acceleration, a move, a stop.
  auto send = [&](const desc::Encoded& e) {
    ASSERT_TRUE(e.ok()) << desc::to_string(e.error) << " " << e.detail;
    for (const auto& w : e.plan.writes) write(c.ctx, w);
    if (e.plan.go >= 0) {
      write(c.ctx, codec.control_write(e.plan.go, 2, 0, true));
      if (e.plan.go_edge) write(c.ctx, codec.control_write(e.plan.go, 2, 0, false));
    }
  };
  send(codec.command(dev::CommandKind::enable, 2));
  send(codec.command(dev::CommandKind::rate, 2,
                     desc::Arguments{}.set(dev::Role::demand_rate, 90.0).set(dev::Role::demand_accel, 57.29577951308232)));
  send(codec.command(dev::CommandKind::position, 2, desc::Arguments{}.set(dev::Role::demand_position, -45.5)));
  send(codec.command(dev::CommandKind::stop, 2));
  const std::vector<std::string> want{
      "coil axis=2 ENABLE=1",
      // MODE = SPEED, 90 deg/s = pi/2 rad/s, 57.3 deg/s^2 = 1 rad/s^2: one FC16 from 0x0440
      "hold axis=2 MODE=5", "hold axis=2 SPEED_SET=1.5708", "hold axis=2 ACCEL_SET=1",
      "coil axis=2 START=1", "coil axis=2 START=0",
      // MODE = MOVE, then POS_SET = -45500 mdeg (0x0441..0x0444 are not written: two requests)
      "hold axis=2 MODE=7", "hold axis=2 POS_SET=-45500",
      "coil axis=2 START=1", "coil axis=2 START=0",
      "coil axis=2 HALT=1", "coil axis=2 HALT=0"};
  EXPECT_EQ(lines_of(log), want);
}
