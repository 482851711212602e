// Issue 19: experiments/demo.toml (with benches/lab.toml) runs against fogrig-mock to completion
// with 0 frames lost for each shipped gyro description other than the default (kvh-format-a
// is what every other CliRun test runs): `fogrig run --mock --gyro-device NAME` serves the
// description's frames (and answers its commands) at the plan's rate, and the real driver
// parses them. One run per description at --speed 10 (the demo is about a minute of device
// time: ~7 s of wall time each; at --speed 20 a host loaded to 3.5x its cores let fogrig fall
// 2 s behind the mock's 2000 frames/s and the mock's output buffer overflowed once in three
// runs: frames lost, which this test must not tolerate).
#include <SQLiteCpp/Database.h>
#include <gtest/gtest.h>

#include <string>
#include <utility>

#include "process.hpp"

namespace {

using namespace std::chrono_literals;
using fogrig::test::bin;
using fogrig::test::run;
using fogrig::test::TempDir;

struct DemoRun {
  fogrig::test::RunResult r;
  std::int64_t samples = 0;
  std::int64_t invalid = 0;   // samples whose stored status says invalid (bit 2 clear)
  double max_abs_rate_dps = 0.0;
};

DemoRun run_demo(const TempDir& dir, const std::string& device) {
  DemoRun d;
  const auto db = dir.file(device + ".db");
  d.r = run({bin("fogrig"), "run", std::string(FOGRIG_SOURCE_DIR) + "/experiments/demo.toml",
             "--mock", "--speed", "10", "--gyro-device", device, "--db", db},
            120s);
  if (d.r.exit_code != 0) return d;
  SQLite::Database sql(db, SQLite::OPEN_READONLY);
  SQLite::Statement q(sql,
                      "SELECT count(*), total(status & 4 = 0), max(abs(rate_dps)) FROM samples");
  if (q.executeStep()) {
    d.samples = q.getColumn(0).getInt64();
    d.invalid = static_cast<std::int64_t>(q.getColumn(1).getDouble());
    d.max_abs_rate_dps = q.getColumn(2).getDouble();
  }
  return d;
}

void expect_complete_without_loss(const DemoRun& d, const std::string& device) {
  ASSERT_EQ(d.r.exit_code, 0) << device << "\n" << d.r.out << d.r.err;
  EXPECT_NE(d.r.out.find(" completed"), std::string::npos) << d.r.out;
  EXPECT_NE(d.r.out.find("frames lost 0,"), std::string::npos) << d.r.out;
  EXPECT_GT(d.samples, 1000) << "the demo at 100 Hz records about a minute";
  EXPECT_EQ(d.invalid, 0) << "the mock sends valid frames: bit 2 of the stored status is set";
  // The ladder reaches 50 deg/s: the first channel carries the table's rate.
  EXPECT_GT(d.max_abs_rate_dps, 45.0);
}

TEST(CliRunGyroDevices, DemoRunsWithTheLittleEndianFogFrame) {
  TempDir dir;
  const auto d = run_demo(dir, "fog-le16");
  expect_complete_without_loss(d, "fog-le16");
  // The description fixes the frame and the line: the profile's Format A keys are moot.
  EXPECT_NE(d.r.err.find("rotfmt, temp_units, baud, configure ignored"), std::string::npos)
      << d.r.err;
}

TEST(CliRunGyroDevices, DemoRunsWithTheThreeChannelImuFrameConfiguredByItsCommands) {
  TempDir dir;
  const auto d = run_demo(dir, "imu-3ch");
  expect_complete_without_loss(d, "imu-3ch");
}

// A one-step plan on the lab profile with this gyro description and rate; `mounting`: more keys.
std::string small_plan(const std::string& device, const std::string& rate,
                       const std::string& mounting = "") {
  return R"(name = "p"
[devices]
profile = ")" + std::string(FOGRIG_SOURCE_DIR) + R"(/experiments/benches/lab.toml"
[devices.gyro]
rate_hz = )" + rate + R"(
device = ")" + device + R"("
[mounting]
input_axis = 1
latitude_deg = 45.0
)" + mounting + R"([defaults]
accel_dps2 = 100.0
[[steps]]
kind = "rest"
dwell_s = 1
)";
}

TEST(CliRunGyroDevices, AChannelTheDescriptionLacksIsRefusedNamingTheFileAndLine) {
  TempDir dir;
  fogrig::test::write_file(dir.file("plan.toml"), small_plan("imu-3ch", "100", "channel = \"w\"\n"));
  const auto r = run({bin("fogrig"), "plan", "check", dir.file("plan.toml")}, 30s);
  EXPECT_NE(r.exit_code, 0);
  const auto all = r.out + r.err;
  EXPECT_NE(all.find("plan.toml:10:"), std::string::npos) << all;
  EXPECT_NE(all.find("channel = \"w\" is not a channel of the gyro imu-3ch (its channels: x, y, z)"),
            std::string::npos)
      << all;
}

TEST(CliRunGyroDevices, PlanCheckValidatesTheRateAgainstTheDescription) {
  TempDir dir;
  const auto plan = [&](const std::string& rate) {
    fogrig::test::write_file(dir.file("plan.toml"), small_plan("fog-le16", rate));
    const auto r = run({bin("fogrig"), "plan", "check", dir.file("plan.toml")}, 30s);
    return std::make_pair(r.exit_code, r.out + r.err);
  };
  // fog-le16 takes 100..2000 Hz (Format A would take 50 Hz).
  const auto [bad_rc, bad] = plan("50");
  EXPECT_NE(bad_rc, 0) << bad;
  EXPECT_NE(bad.find("rate_hz = 50 is outside 100..2000 Hz (fog-le16)"), std::string::npos) << bad;
  // 300 Hz is in range but not a rate the device lists: a warning, and the plan is good.
  const auto [odd_rc, odd] = plan("300");
  EXPECT_EQ(odd_rc, 0) << odd;
  EXPECT_NE(odd.find("is not a rate fog-le16 accepts (100, 200, 400, 800, 1000, 2000 Hz)"),
            std::string::npos)
      << odd;
  EXPECT_NE(odd.find("rotfmt, temp_units, baud, configure ignored"), std::string::npos) << odd;
}

}  // namespace
