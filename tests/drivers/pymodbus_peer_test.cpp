// The driver against a Modbus implementation that is not libmodbus (pymodbus, Debian's
// python3-pymodbus): the registers the peer receives for each command are exactly those of
// docs/protocols.md §2, spelled out here by hand.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "async_test_util.hpp"
#include "fogrig/drivers/modbus_turntable.hpp"
#include "process.hpp"

namespace {

using namespace std::chrono_literals;
using fogrig::Deg;
using fogrig::DegPerSec;
using fogrig::DegPerSec2;
using fogrig::test::wait;
namespace drv = fogrig::drivers;
namespace tt = fogrig::protocols::turntable;

const char* kPython = "/usr/bin/python3";  // Debian's, where python3-pymodbus lives

std::vector<std::string> lines_of(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> out;
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

struct Peer {
  Peer() {
    if (!std::filesystem::exists(kPython)) return;
    log = dir.file("writes.log");
    child = std::make_unique<fogrig::test::Child>(fogrig::test::Child::spawn(
        {kPython, std::string(FOGRIG_SOURCE_DIR) + "/tests/drivers/pymodbus_peer.py", "--log", log},
        dir.file("stderr.txt")));
    const auto ready = child->wait_for_line("READY port=", 20s);
    if (ready) port = static_cast<std::uint16_t>(std::stoi(ready->substr(11)));
  }
  std::string stderr_text() const { return fogrig::test::read_file(dir.file("stderr.txt")); }
  fogrig::test::TempDir dir;
  std::string log;
  std::unique_ptr<fogrig::test::Child> child;  // killed by pid when the test ends
  std::uint16_t port = 0;
};

TEST(PymodbusPeer, EveryCommandWritesExactlyTheRegistersOfTheMap) {
  Peer peer;
  ASSERT_NE(peer.port, 0) << "pymodbus peer did not start (python3-pymodbus installed?)\n"
                          << peer.stderr_text();
  boost::asio::io_context io;
  drv::TurntableOptions o;
  o.response_timeout = 1000ms;  // a Python server on a loaded 2-core CI machine
  auto t = drv::make_modbus_turntable(io, drv::TurntableEndpoint::tcp("127.0.0.1", peer.port), o);
  const auto ok = [&](const char* what, const std::function<void(drv::Turntable::Done)>& start) {
    const auto ec = wait(io, start, 20s);
    EXPECT_FALSE(ec) << what << ": " << ec.message();
  };
  ok("configure", [&](auto d) { t->async_configure(d); });
  EXPECT_DOUBLE_EQ(t->telemetry().axis(1).factory_rate_max().value, 500.0);
  ok("activate", [&](auto d) { t->async_activate(d); });
  ok("enable", [&](auto d) { t->async_enable(1, true, d); });
  ok("rate", [&](auto d) { t->async_set_rate(1, DegPerSec{10}, std::nullopt, d); });
  ok("rate+accel", [&](auto d) { t->async_set_rate(1, DegPerSec{-2.5}, DegPerSec2{20}, d); });
  ok("move to", [&](auto d) { t->async_move_to(1, Deg{45.5}, DegPerSec{10}, DegPerSec2{5}, d); });
  ok("move by", [&](auto d) { t->async_move_by(1, Deg{-10}, DegPerSec{10}, DegPerSec2{5}, d); });
  ok("sine", [&](auto d) {
    t->async_sine(1, drv::SineDemand{Deg{2}, 0.5, Deg{90}, 3, DegPerSec2{50}}, d);
  });
  ok("home", [&](auto d) { t->async_home(1, d); });
  ok("stop", [&](auto d) { t->async_stop(1, d); });
  ok("stop all", [&](auto d) { t->async_stop_all(d); });
  ok("limits", [&](auto d) {
    t->async_set_limits(1, tt::AxisLimits{200, 100, 170, -170, true}, d);
  });
  ok("tolerances", [&](auto d) {
    t->async_set_tolerances(1, tt::AxisTolerances{0.05, 0.002, 150}, d);
  });
  ok("fault reset", [&](auto d) { t->async_fault_reset(d); });
  ok("estop", [&](auto d) { t->async_estop(d); });
  ok("activate again", [&](auto d) { t->async_activate(d); });
  ok("watchdog", [&](auto d) { t->async_set_watchdog(500ms, d); });
  // Heartbeats follow, at a quarter of the watchdog period.
  ASSERT_TRUE(fogrig::test::run_until(
      io,
      [&] {
        const auto l = lines_of(peer.log);
        return !l.empty() && l.back() == "fc=6 addr=0x0002 values=0002";
      },
      20s));

  const std::vector<std::string> expected{
      "fc=6 addr=0x0000 values=0001",  // SYS_CONTROL: request remote
      "fc=6 addr=0x0100 values=0001",  // axis 1 AXIS_CONTROL: ENABLE
      // MODE=RATE(3), DEMAND_POSITION=0, DEMAND_RATE=10.0 (docs/protocols.md's FC16 example), GO,
      // release
      "fc=16 addr=0x0101 values=0003,0000,0000,4120,0000",
      "fc=6 addr=0x0100 values=0003",
      "fc=6 addr=0x0100 values=0001",
      // ... with DEMAND_ACCEL: -2.5 deg/s at 20 deg/s^2
      "fc=16 addr=0x0101 values=0003,0000,0000,C020,0000,41A0,0000",
      "fc=6 addr=0x0100 values=0003",
      "fc=6 addr=0x0100 values=0001",
      // MODE=POSITION(1), 45.5 deg = 45500000 udeg, slew 10 deg/s, accel 5 deg/s^2
      "fc=16 addr=0x0101 values=0001,02B6,4660,4120,0000,40A0,0000",
      "fc=6 addr=0x0100 values=0003",
      "fc=6 addr=0x0100 values=0001",
      // MODE=RELATIVE_POSITION(2), -10 deg
      "fc=16 addr=0x0101 values=0002,FF67,6980,4120,0000,40A0,0000",
      "fc=6 addr=0x0100 values=0003",
      "fc=6 addr=0x0100 values=0001",
      // MODE=SINE(4): position 0, rate 0, accel 50, amplitude 2, 0.5 Hz, phase 90, 3 cycles
      "fc=16 addr=0x0101 "
      "values=0004,0000,0000,0000,0000,4248,0000,4000,0000,3F00,0000,42B4,0000,0000,0003",
      "fc=6 addr=0x0100 values=0003",
      "fc=6 addr=0x0100 values=0001",
      // MODE=HOME(6), GO
      "fc=6 addr=0x0101 values=0006",
      "fc=6 addr=0x0100 values=0003",
      "fc=6 addr=0x0100 values=0001",
      // AXIS_CONTROL STOP (bit 2), released
      "fc=6 addr=0x0100 values=0005",
      "fc=6 addr=0x0100 values=0001",
      // SYS_CONTROL STOP_ALL (bit 2), remote kept
      "fc=6 addr=0x0000 values=0005",
      "fc=6 addr=0x0000 values=0001",
      // LIMIT_RATE 200, LIMIT_ACCEL 100, LIMIT_POS_HIGH 170 deg, LIMIT_POS_LOW -170 deg, flags 1
      "fc=16 addr=0x0110 values=4348,0000,42C8,0000,0A21,FE80,F5DE,0180,0001",
      // AT_RATE_TOL 0.05 deg/s, IN_POS_TOL 2000 udeg, SETTLE_MS 150
      "fc=16 addr=0x0119 values=3D4C,CCCD,0000,07D0,0096",
      // SYS_CONTROL FAULT_RESET (bit 1), then every axis's FAULT_RESET (bit 4), ENABLE kept on axis
      // 1
      "fc=6 addr=0x0000 values=0003",
      "fc=6 addr=0x0000 values=0001",
      "fc=6 addr=0x0100 values=0011",
      "fc=6 addr=0x0100 values=0001",
      "fc=6 addr=0x0200 values=0010",
      "fc=6 addr=0x0200 values=0000",
      "fc=6 addr=0x0300 values=0010",
      "fc=6 addr=0x0300 values=0000",
      // SYS_CONTROL software e-stop (bit 3)
      "fc=6 addr=0x0000 values=0009",
      "fc=6 addr=0x0000 values=0001",
      "fc=6 addr=0x0000 values=0001",  // activate again: request remote
      "fc=6 addr=0x0001 values=01F4",  // WATCHDOG_MS 500
      "fc=6 addr=0x0002 values=0001",  // HEARTBEAT, incremented by the client
      "fc=6 addr=0x0002 values=0002",
  };
  EXPECT_EQ(lines_of(peer.log), expected);
}

}  // namespace
