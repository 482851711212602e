// `fogrig plan check` as a user runs it.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "process.hpp"

using fogrig::test::bin;
using fogrig::test::run;
using fogrig::test::TempDir;

using fogrig::test::split_lines;

namespace {

std::string experiment(const std::string& name) {
  return std::string(FOGRIG_SOURCE_DIR) + "/experiments/" + name;
}

}  // namespace

TEST(CliPlanCheck, ShippedPlansAreValid) {
  for (const char* name :
       {"demo.toml", "demo-cskf.toml", "paper-static.toml", "paper-dynamic-100hz.toml",
        "paper-dynamic-200hz.toml", "ieee952-scale-factor.toml", "ieee952-bias.toml"}) {
    const auto r = run({bin("fogrig"), "plan", "check", experiment(name)});
    EXPECT_EQ(r.exit_code, 0) << name << "\n" << r.err;
    EXPECT_NE(r.out.find("expected duration: "), std::string::npos) << name;
    EXPECT_EQ(r.err.find(": error: "), std::string::npos) << r.err;
  }
}

TEST(CliPlanCheck, PrintsTheExpandedStepsAndDuration) {
  const auto r = run({bin("fogrig"), "plan", "check", experiment("demo.toml")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto out = split_lines(r.out);
  int steps = 0;
  for (const auto& l : out)
    if (l.find("<- step ") != std::string::npos) ++steps;
  EXPECT_EQ(steps, 8);
  EXPECT_NE(r.out.find("   2  0:00:13   6.1 s"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("rate axis 1 -> -50 deg/s at 100 deg/s^2"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("expected duration: 1 min 01 s"), std::string::npos) << r.out;
  EXPECT_NE(r.err.find("plan OK"), std::string::npos) << r.err;
  EXPECT_NE(r.out.find("gaps: frames lost for less than 2000 ms of device time -> on_gap "
                       "continue (the dwell keeps its planned length, the gap is recorded); a "
                       "longer stall -> gyro stall pause"),
            std::string::npos)
      << r.out;
}

TEST(CliPlanCheck, JsonGivesDurationAndSteps) {
  const auto r = run({bin("fogrig"), "plan", "check", experiment("demo.toml"), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j.at("ok").get<bool>());
  EXPECT_EQ(j.at("name"), "demo");
  EXPECT_EQ(j.at("steps").size(), 8U);
  EXPECT_NEAR(j.at("expected_duration_s").get<double>(), 61.0, 1.0);
  EXPECT_GE(j.at("max_duration_s").get<double>(), j.at("expected_duration_s").get<double>());
  EXPECT_EQ(j.at("gyro_rate_hz").get<double>(), 100.0);
  EXPECT_EQ(j.at("interlocks").at("gap_max_ms"), 2000);
  EXPECT_EQ(j.at("interlocks").at("on_gap"), "continue");
}

TEST(CliPlanCheck, EveryErrorWithFileLineAndColumnAndExit1) {
  TempDir dir;
  const auto p = dir.file("bad.toml");
  fogrig::test::write_file(p,
                           "name = \"bad\"\n"
                           "[devices.table]\n"
                           "tcp = \"localhost\"\n"
                           "[devices.gyro]\n"
                           "port = \"/dev/null\"\n"
                           "rate_hz = 100\n"
                           "[mounting]\n"
                           "latitude_deg = 45\n"
                           "[limits.axis1]\n"
                           "max_rate_dps = 100\n"
                           "max_accel_dps2 = 50\n"
                           "[[steps]]\n"
                           "kind = \"rate\"\n"
                           "rate_dps = 150\n"
                           "accel_dps2 = 10\n"
                           "dwel_s = 3\n");
  const auto r = run({bin("fogrig"), "plan", "check", p});
  EXPECT_EQ(r.exit_code, 1) << r.err;
  const auto e = split_lines(r.err);
  const std::vector<std::string> want{
      p + ":3:7: error: devices.table: 'tcp' = \"localhost\" is not HOST:PORT with a port in "
          "1..65535",
      p + ":12:1: error: step 1 (rate): missing required key 'dwell_s' (set it here or in "
          "[defaults])",
      p + ":14:12: error: step 1 (rate): 'rate_dps' = 150 deg/s exceeds axis 1's max_rate_dps = "
          "100",
      p + ":16:1: error: step 1 (rate): unknown key 'dwel_s'; did you mean 'dwell_s'?",
  };
  ASSERT_GE(e.size(), want.size() + 1) << r.err;
  for (std::size_t i = 0; i < want.size(); ++i) EXPECT_EQ(e[i], want[i]);
  EXPECT_NE(r.err.find("4 errors, 0 warnings"), std::string::npos) << r.err;
}

TEST(CliPlanCheck, SyntaxErrorAndUnreadableFile) {
  TempDir dir;
  const auto p = dir.file("syntax.toml");
  fogrig::test::write_file(p, "name = \"x\"\nsteps = [1,\n");
  const auto r = run({bin("fogrig"), "plan", "check", p});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err.rfind(p + ":", 0), 0u) << r.err;
  EXPECT_NE(r.err.find(": error: "), std::string::npos) << r.err;

  const auto missing = run({bin("fogrig"), "plan", "check", dir.file("nope.toml")});
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_NE(missing.err.find("nope.toml"), std::string::npos) << missing.err;
  EXPECT_EQ(run({bin("fogrig"), "plan", "check"}).exit_code, 2);
  EXPECT_EQ(run({bin("fogrig"), "plan"}).exit_code, 2);
}

TEST(CliPlanCheck, QuietPrintsOnlyProblems) {
  const auto r =
      run({bin("fogrig"), "plan", "check", "--quiet", experiment("paper-dynamic-200hz.toml")});
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_NE(r.err.find(": warning: devices.gyro: rate_hz = 200"), std::string::npos) << r.err;
}
