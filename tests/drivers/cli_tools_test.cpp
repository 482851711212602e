// The manual tools as a technician runs them: `fogrig table ...` against the loopback table on
// 127.0.0.1, `fogrig gyro stream` on a pty fed by the test.
#include <poll.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "fogrig/protocols/kvh_commands.hpp"
#include "fogrig/protocols/kvh_parser.hpp"
#include "process.hpp"
#include "pty_pair.hpp"
#include "test_table.hpp"

namespace {

using namespace std::chrono_literals;
using fogrig::test::bin;
using fogrig::test::run;
using fogrig::test::RunResult;
using fogrig::test::TestTable;
namespace tt = fogrig::protocols::turntable;
namespace kvh = fogrig::protocols::kvh;

struct Table : ::testing::Test {
  RunResult table_cmd(std::vector<std::string> args) {
    std::vector<std::string> argv{bin("fogrig"), "table"};
    argv.insert(argv.end(), args.begin(), args.end());
    argv.push_back("--tcp");
    argv.push_back("127.0.0.1:" + std::to_string(table.port()));
    return run(argv, 60s);
  }
  TestTable table;
};

TEST_F(Table, StatusPrintsOneLinePerAxisAndTheSystem) {
  table.edit_axis(2, [](tt::AxisTelemetry& a) {
    a.status = tt::axis_status::ENABLED | tt::axis_status::FAULT;
    a.fault_code = static_cast<std::uint16_t>(tt::FaultCode::overspeed);
    a.rate_dps = 1.5f;
  });
  const auto r = table_cmd({"status"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::istringstream lines(r.out);
  std::vector<std::string> l;
  for (std::string s; std::getline(lines, s);) l.push_back(s);
  ASSERT_EQ(l.size(), 4u) << r.out;
  EXPECT_EQ(l[0],
            "axis 1: mode=OFF rate_dps=0.0000 position_deg=0.000000 flags=- fault=NONE reject=OK");
  EXPECT_EQ(l[1],
            "axis 2: mode=OFF rate_dps=1.5000 position_deg=0.000000 flags=ENABLED|FAULT "
            "fault=OVERSPEED reject=OK");
  EXPECT_EQ(l[3].rfind("system: flags=AMP_POWER_OK|SIMULATION protocol=0x0100", 0), 0u) << l[3];
  EXPECT_TRUE(table.writes().empty()) << "status only reads";

  const auto j = table_cmd({"status", "--json"});
  ASSERT_EQ(j.exit_code, 0) << j.err;
  const auto doc = nlohmann::json::parse(j.out);
  EXPECT_EQ(doc["axes"].size(), 3u);
  EXPECT_EQ(doc["axes"][1]["fault"], "OVERSPEED");
  EXPECT_EQ(doc["axes"][1]["rate_dps"], 1.5);
  EXPECT_EQ(doc["system"]["protocol_version"], 0x0100);
}

TEST_F(Table, EnableRateWaitMoveStopDisable) {
  auto r = table_cmd({"enable", "--axis", "1"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(table.axis(1).status & tt::axis_status::ENABLED);
  r = table_cmd({"rate", "--axis", "1", "25.5", "--accel", "50", "--wait"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_FLOAT_EQ(table.axis(1).rate_dps, 25.5f);
  EXPECT_FLOAT_EQ(table.holding(1).demand_accel_dps2, 50.0f);
  EXPECT_NE(r.out.find("axis 1: AT_RATE 25.5000 deg/s"), std::string::npos) << r.out;
  // The tool leaves the table running: no stop on exit.
  EXPECT_FALSE(table.saw_stop_all());
  r = table_cmd({"stop", "--axis", "1"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_FLOAT_EQ(table.axis(1).rate_dps, 0.0f);
  r = table_cmd({"move", "--axis", "1", "-30.25", "--wait"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(table.axis(1).position_udeg, -30'250'000);
  r = table_cmd({"stop", "--all"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(table.saw_stop_all());
  r = table_cmd({"disable", "--axis", "1"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_FALSE(table.axis(1).status & tt::axis_status::ENABLED);
}

TEST_F(Table, RefusalsExitNonZeroWithTheName) {
  auto r = table_cmd({"rate", "--axis", "2", "10"});  // axis 2 is not enabled
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("REJECT NOT_ENABLED"), std::string::npos) << r.err;
  r = table_cmd({"rate", "--axis", "1", "400"});  // above the user limit 300 deg/s
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("REJECT RATE_OVER_LIMIT"), std::string::npos) << r.err;
  table.edit_axis(3, [](tt::AxisTelemetry& a) {
    a.status = tt::axis_status::FAULT;
    a.fault_code = static_cast<std::uint16_t>(tt::FaultCode::encoder);
  });
  r = table_cmd({"enable", "--axis", "3"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("FAULT ENCODER"), std::string::npos) << r.err;
  r = table_cmd({"reset"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_FALSE(table.axis(3).status & tt::axis_status::FAULT);
  r = table_cmd({"enable", "--axis", "3"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
}

TEST(TableRtu, StatusAndRateOverRtu) {
  TestTable table(tt::WordOrder::cdab, TestTable::Transport::rtu);
  const auto link = std::vector<std::string>{"--rtu", table.rtu_device(), "--word-order", "cdab"};
  auto argv = std::vector<std::string>{bin("fogrig"), "table", "enable", "--axis", "2"};
  argv.insert(argv.end(), link.begin(), link.end());
  auto r = run(argv, 60s);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  argv = {bin("fogrig"), "table", "rate", "--axis", "2", "-12.5"};
  argv.insert(argv.end(), link.begin(), link.end());
  r = run(argv, 60s);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_FLOAT_EQ(table.axis(2).rate_dps, -12.5f);
  argv = {bin("fogrig"), "table", "status"};
  argv.insert(argv.end(), link.begin(), link.end());
  r = run(argv, 60s);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("axis 2: mode=RATE rate_dps=-12.5000"), std::string::npos) << r.out;
}

TEST(TableUsage, LinkIsRequiredAndUnreachableIsAFailure) {
  auto r = run({bin("fogrig"), "table", "status"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--tcp HOST:PORT or --rtu DEV"), std::string::npos) << r.err;
  r = run({bin("fogrig"), "table", "status", "--tcp", "nonsense"});
  EXPECT_EQ(r.exit_code, 2);
  std::uint16_t dead = 0;
  {
    TestTable tmp;
    dead = tmp.port();
  }
  r = run({bin("fogrig"), "table", "status", "--tcp", "127.0.0.1:" + std::to_string(dead)});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("Connection refused"), std::string::npos) << r.err;
  r = run({bin("fogrig"), "table", "stop", "--axis", "1", "--all", "--tcp", "127.0.0.1:1"});
  EXPECT_EQ(r.exit_code, 2);
}

// ---- gyro stream ----------------------------------------------------------------------------

// The device side of `fogrig gyro stream`: a pty fed from a thread (the child process reads it).
struct PtyDevice {
  ~PtyDevice() {
    stop = true;
    if (writer.joinable()) writer.join();
  }
  void feed(std::vector<std::uint8_t> bytes) {
    writer =
        std::thread([this, b = std::move(bytes)] { pty.write(b, [this] { return stop.load(); }); });
  }
  /// Frames (36 bytes each) at `rate_hz` on the wall clock, `burst` at a time: a real device
  /// paces them, and `gyro stream` measures that pace before it takes a sample.
  void feed_paced(std::vector<std::uint8_t> bytes, double rate_hz, std::size_t burst = 1) {
    writer = std::thread([this, b = std::move(bytes), rate_hz, burst] {
      const auto t0 = std::chrono::steady_clock::now();
      const std::size_t chunk = burst * kvh::kFrameSize;
      for (std::size_t off = 0, n = 0; off < b.size() && !stop; off += chunk, n += burst) {
        std::this_thread::sleep_until(
            t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                     std::chrono::duration<double>(static_cast<double>(n) / rate_hz)));
        const std::vector<std::uint8_t> part(
            b.begin() + static_cast<std::ptrdiff_t>(off),
            b.begin() + static_cast<std::ptrdiff_t>(std::min(b.size(), off + chunk)));
        if (!pty.write(part, [this] { return stop.load(); })) return;
      }
    });
  }
  fogrig::test::Pty pty;
  std::thread writer;
  std::atomic<bool> stop{false};
};

std::vector<std::uint8_t> frames(unsigned count, double rate_dps, const kvh::LinkConfig& cfg) {
  return fogrig::test::kvh_frames(0, count, rate_dps, cfg, 31.5);
}

TEST(GyroStream, AcquiresSamplesToCsvAndPrintsTheDecodeSummary) {
  fogrig::test::TempDir dir;
  PtyDevice dev;
  kvh::LinkConfig cfg;
  cfg.rate_hz = 500;
  cfg.rotfmt = kvh::RotFmt::rate;
  cfg.temp_units = kvh::TempUnits::C_100;
  dev.feed_paced(frames(1000, -7.25, cfg), 500.0);  // 0.5 s of them go to the rate check
  const auto csv = dir.file("out.csv");
  const auto r = run({bin("fogrig"), "gyro", "stream", "--port", dev.pty.slave_name(), "--rotfmt",
                      "rate", "--rate-hz", "500", "--samples", "300", "--csv", csv},
                     60s);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("frames=300 crc_errors=0 resync_bytes=0 seq_gaps=0 missed=0 invalid=0"),
            std::string::npos)
      << r.err;
  std::istringstream in(fogrig::test::read_file(csv));
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "seq,status,temperature_c,rate_dps,t_host_s");
  int rows = 0;
  int first_seq = -1;
  double last_t = -1;
  while (std::getline(in, line)) {
    int seq = 0, status = 0;
    double temp = 0, rate = 0, t = 0;
    ASSERT_EQ(std::sscanf(line.c_str(), "%d,%d,%lf,%lf,%lf", &seq, &status, &temp, &rate, &t), 5)
        << line;
    if (first_seq < 0) first_seq = seq;
    EXPECT_EQ(seq, (first_seq + rows) % 128);
    EXPECT_EQ(status, 4);
    EXPECT_DOUBLE_EQ(temp, 31.5);
    EXPECT_DOUBLE_EQ(rate, -7.25);
    EXPECT_GE(t, last_t);
    last_t = t;
    ++rows;
  }
  EXPECT_EQ(rows, 300);
}

// The device writes faster than the command reads, so one read holds many frames; the summary
// counts the samples the command took, not the frames parsed behind the last one.
TEST(GyroStream, SummaryCountsTheSamplesTakenWhenAReadHoldsMore) {
  PtyDevice dev;
  kvh::LinkConfig cfg;
  cfg.rotfmt = kvh::RotFmt::rate;
  dev.feed_paced(frames(2000, 1.5, cfg), 1000.0, 100);  // 1 kHz, in bursts of 100
  const auto r = run({bin("fogrig"), "gyro", "stream", "--port", dev.pty.slave_name(), "--rotfmt",
                      "rate", "--samples", "250", "--csv", "-"},
                     60s);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("frames=250 crc_errors=0 resync_bytes=0 seq_gaps=0 missed=0 invalid=0"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 251) << "header and 250 rows";
}

TEST(GyroStream, MissingPortFailsAndBadRateIsUsage) {
  auto r = run({bin("fogrig"), "gyro", "stream", "--port", "/nonexistent/tty", "--samples", "1"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("No such file or directory"), std::string::npos) << r.err;
  r = run({bin("fogrig"), "gyro", "stream", "--port", "/dev/null", "--rate-hz", "5000", "--baud",
           "115200", "--samples", "1"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  r = run(
      {bin("fogrig"), "gyro", "stream", "--port", "/dev/null", "--samples", "1", "--seconds", "1"});
  EXPECT_EQ(r.exit_code, 2);
}

TEST(GyroStream, ConfigureSendsTheCommandsToTheDevice) {
  PtyDevice dev;
  // The device: echo each command; after =config,0 stream 50 frames at the new settings.
  std::vector<std::string> got;
  std::thread device([&] {
    kvh::CommandParser parser;
    std::uint8_t buf[256];
    bool streaming = false;
    while (!streaming) {
      pollfd p{dev.pty.master(), POLLIN, 0};
      if (::poll(&p, 1, 20000) <= 0) return;
      const auto n = ::read(dev.pty.master(), buf, sizeof buf);
      if (n <= 0) return;
      parser.feed(std::span<const std::uint8_t>(buf, static_cast<std::size_t>(n)),
                  [&](const kvh::ParsedLine& l) {
                    const auto* c = std::get_if<kvh::Command>(&l);
                    if (!c) return;
                    got.push_back(kvh::encode(*c));
                    const auto echo = kvh::encode_echo(c->name, c->value);
                    (void)!::write(dev.pty.master(), echo.data(), echo.size());
                    if (c->name == "config" && c->value == "0") streaming = true;
                  });
    }
    kvh::LinkConfig cfg;
    cfg.rate_hz = 250;
    cfg.rotfmt = kvh::RotFmt::delta;
    cfg.temp_units = kvh::TempUnits::C;
    // Paced, as the device streams (the first 0.5 s of it go to the rate check).
    const auto b = frames(400, 3.0, cfg);
    const auto t0 = std::chrono::steady_clock::now();
    for (std::size_t k = 0; k < 400; ++k) {
      std::this_thread::sleep_until(t0 + std::chrono::microseconds(4000 * k));
      if (::write(dev.pty.master(), b.data() + 36 * k, 36) != 36) return;
    }
  });
  const auto r =
      run({bin("fogrig"), "gyro", "stream", "--port", dev.pty.slave_name(), "--configure",
           "--rate-hz", "250", "--temp-units", "C", "--samples", "50", "--csv", "-"},
          60s);
  device.join();
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(got, (std::vector<std::string>{"=config,1\r\n", "=dr,250\r\n", "=rotfmt,delta\r\n",
                                           "=tempunits,C\r\n", "=config,0\r\n"}));
  EXPECT_NE(r.err.find("frames=50 crc_errors=0"), std::string::npos) << r.err;
  // Whole degC: 31.5 went out as 32; delta angles at 250 Hz come back as 3 deg/s within float32.
  EXPECT_NE(r.out.find(",4,32.00,3.0000000"), std::string::npos) << r.out.substr(0, 200);
}

// Issue 15 §2: a 100 Hz delta-angle gyro read at the default --rate-hz (1000) on a 10 deg/s
// table read 100.0 deg/s, silently. The rate the frames come at is measured first.
TEST(GyroStream, AGyroAtAnotherRateIsRefusedNamingBothRates) {
  PtyDevice dev;
  kvh::LinkConfig cfg;
  cfg.rate_hz = 100;  // delta angles of a 100 Hz device: rad per 10 ms
  dev.feed_paced(frames(300, 10.0, cfg), 100.0);
  const auto r = run({bin("fogrig"), "gyro", "stream", "--port", dev.pty.slave_name(), "--samples",
                      "20", "--csv", "-"},
                     60s);
  EXPECT_EQ(r.exit_code, 1) << r.out << r.err;
  EXPECT_NE(r.err.find("sends frames at 100.0 Hz"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("not at the 1000 Hz assumed"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--rate-hz auto"), std::string::npos) << r.err;
  EXPECT_EQ(r.out.find(",100.0"), std::string::npos) << "a sample at the wrong scale";
}

TEST(GyroStream, RateHzAutoAdoptsTheMeasuredRate) {
  PtyDevice dev;
  kvh::LinkConfig cfg;
  cfg.rate_hz = 100;
  dev.feed_paced(frames(300, 10.0, cfg), 100.0, 5);  // in bursts of 5 frames
  const auto r = run({bin("fogrig"), "gyro", "stream", "--port", dev.pty.slave_name(), "--rate-hz",
                      "auto", "--samples", "20", "--csv", "-"},
                     60s);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // The adopted rate is the nominal one; the measured figure varies with the pty's pacing on a
  // loaded host (99.9 Hz was seen in CI), so only its neighbourhood is asserted.
  const auto at = r.err.find("data rate 100 Hz adopted, measured ");
  ASSERT_NE(at, std::string::npos) << r.err;
  const double measured = std::strtod(r.err.c_str() + at + 35, nullptr);
  EXPECT_GT(measured, 90.0) << r.err;
  EXPECT_LT(measured, 110.0) << r.err;
  EXPECT_NE(r.err.find("frames=20 crc_errors=0"), std::string::npos) << r.err;
  std::istringstream in(r.out);
  std::string line;
  std::getline(in, line);
  int rows = 0;
  while (std::getline(in, line)) {
    int seq = 0, status = 0;
    double temp = 0, rate = 0, t = 0;
    ASSERT_EQ(std::sscanf(line.c_str(), "%d,%d,%lf,%lf,%lf", &seq, &status, &temp, &rate, &t), 5);
    EXPECT_NEAR(rate, 10.0, 1e-4) << line;
    ++rows;
  }
  EXPECT_EQ(rows, 20);
  const auto u = run({bin("fogrig"), "gyro", "stream", "--port", dev.pty.slave_name(), "--rate-hz",
                      "auto", "--configure", "--samples", "1"});
  EXPECT_EQ(u.exit_code, 2) << u.err;
  const auto bad = run({bin("fogrig"), "gyro", "stream", "--port", dev.pty.slave_name(),
                        "--rate-hz", "fast", "--samples", "1"});
  EXPECT_EQ(bad.exit_code, 2) << bad.err;
}

}  // namespace
