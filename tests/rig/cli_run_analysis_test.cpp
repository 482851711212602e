// The commands on stored runs as a user runs them: segments, refilter, allan RUN, calibrate RUN
// and --campaign, on databases made by fogrig-make-run; and their errors.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

#include "process.hpp"

using fogrig::test::bin;
using fogrig::test::run;
using fogrig::test::TempDir;

namespace {

std::string experiment(const std::string& name) {
  return std::string(FOGRIG_SOURCE_DIR) + "/experiments/" + name;
}

// The demo plan recorded by fogrig-make-run: SF 1.001, bias 0.01 deg/s, white 0.03 deg/s.
struct DemoDb {
  TempDir dir;
  std::string db = dir.file("runs.db");
  void add(unsigned seed, double scale_factor = 1.001, double bias_dps = 0.01) {
    const auto r = run({bin("fogrig-make-run"), "--db", db, "--plan", experiment("demo.toml"),
                        "--scale-factor", std::to_string(scale_factor), "--bias-dps",
                        std::to_string(bias_dps), "--seed", std::to_string(seed)});
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  DemoDb() { add(7); }
};

nlohmann::json json_of(const fogrig::test::RunResult& r) {
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return nlohmann::json::parse(r.out);
}

}  // namespace

TEST(CliRunAnalysis, CalibrateARunRecoversTheSimulatedGyro) {
  DemoDb d;
  const auto j = json_of(run({bin("fogrig"), "calibrate", "1", "--db", d.db, "--json"}));
  const auto& r = j["runs"][0];
  // 5 s dwells at 100 Hz with 0.03 deg/s noise: mean error ~1.3e-3 deg/s per dwell, so SF to
  // ~1e-5 and the bias to ~2 deg/h; the tolerances are about 5 sigma.
  EXPECT_NEAR(r["scale_factor"].get<double>(), 1.001, 6e-5);
  EXPECT_NEAR(r["bias_deg_h"].get<double>(), 36.0, 8.0);
  EXPECT_NEAR(r["earth_rate_deg_h"].get<double>(), 15.041067 * std::sin(39.98 * M_PI / 180.0), 1e-9);
  EXPECT_EQ(r["mounting"]["latitude_deg"], 39.98);
  EXPECT_EQ(r["segments"].size(), 8u);  // rest, +/-10, +/-20, +/-50, rest
  const auto t = run({bin("fogrig"), "calibrate", "run:1", "--db", d.db});
  ASSERT_EQ(t.exit_code, 0) << t.err;
  EXPECT_NE(t.out.find("scale factor        1.00"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("Earth's rate removed"), std::string::npos) << t.out;
}

TEST(CliRunAnalysis, CalibrateACampaignGivesTheRepeatability) {
  DemoDb d;
  d.add(8, 1.0012, 0.012);
  d.add(9, 1.0008, 0.008);
  const auto j =
      json_of(run({bin("fogrig"), "calibrate", "--campaign", "demo", "--db", d.db, "--json"}));
  EXPECT_EQ(j["run_ids"], (nlohmann::json{1, 2, 3}));
  EXPECT_EQ(j["repeatability"]["runs"], 3);
  // Simulated: SF 1.001 +- 200 ppm, bias 36 +- 7.2 deg/h (sample std of the three values);
  // each run's estimate is good to ~17 ppm and ~1.7 deg/h, so about 2 sigma of those.
  EXPECT_NEAR(j["repeatability"]["scale_factor_sigma_ppm"].get<double>(), 199.8, 35.0);
  EXPECT_NEAR(j["repeatability"]["bias_sigma_deg_h"].get<double>(), 7.2, 3.5);
  const auto t = run({bin("fogrig"), "calibrate", "--campaign", "demo", "--db", d.db});
  EXPECT_NE(t.out.find("repeatability       scale factor"), std::string::npos) << t.out;
  const auto none = run({bin("fogrig"), "calibrate", "--campaign", "nope", "--db", d.db});
  EXPECT_EQ(none.exit_code, 1);
  EXPECT_NE(none.err.find("campaign 'nope' has no completed run"), std::string::npos) << none.err;
}

TEST(CliRunAnalysis, SegmentsTableAndJson) {
  DemoDb d;
  const auto t = run({bin("fogrig"), "segments", "1", "--db", d.db});
  ASSERT_EQ(t.exit_code, 0) << t.err;
  EXPECT_NE(t.out.find("truth calibrated"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("| raw"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("| dfakf"), std::string::npos) << t.out;
  const auto j = json_of(run({bin("fogrig"), "segments", "1", "--db", d.db, "--json"}));
  EXPECT_EQ(j["series"], (nlohmann::json{"raw", "ckf", "rwe-akfg", "dmakf", "dfakf"}));
  ASSERT_EQ(j["segments"].size(), 8u);
  // The raw rate's steady error against the calibrated truth is the simulated noise.
  for (const auto& s : j["segments"])
    EXPECT_NEAR(s["metrics"]["raw"]["rmse_steady"].get<double>(), 0.03, 0.006) << s.dump();
}

TEST(CliRunAnalysis, RefilterAddsAColumnAndRefusesBadSpecsWithoutWriting) {
  DemoDb d;
  const auto filters = [&] {
    return json_of(run({bin("fogrig"), "show", "1", "--db", d.db, "--json"}))["filters"];
  };
  const auto before = filters().size();
  const auto dup = run({bin("fogrig"), "refilter", "1", "--filters", "ckf", "--db", d.db});
  EXPECT_EQ(dup.exit_code, 2);
  EXPECT_NE(dup.err.find("already has a filter labelled 'ckf'"), std::string::npos) << dup.err;
  const auto unknown = run({bin("fogrig"), "refilter", "1", "--filters",
                            "ckf:label=ok,ar_fit_samples=1000", "kalman", "--db", d.db});
  EXPECT_EQ(unknown.exit_code, 2);
  EXPECT_NE(unknown.err.find("unknown filter type 'kalman'"), std::string::npos) << unknown.err;
  EXPECT_EQ(filters().size(), before);

  const auto ok = run({bin("fogrig"), "refilter", "1", "--filters",
                       "ckf:label=ckf-offline,ar_fit_samples=1000", "--db", d.db});
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_NE(ok.out.find("added filter 'ckf-offline'"), std::string::npos) << ok.out;
  const auto after = filters();
  ASSERT_EQ(after.size(), before + 1);
  EXPECT_EQ(after.back()["filter"], "ckf-offline");
  EXPECT_EQ(after.back()["source"], "refilter");
  const auto j = json_of(
      run({bin("fogrig"), "segments", "1", "--db", d.db, "--filter", "ckf-offline", "--json"}));
  EXPECT_EQ(j["series"], (nlohmann::json{"raw", "ckf-offline"}));
}

TEST(CliRunAnalysis, AllanOfAStoredRun) {
  DemoDb d;
  const auto j =
      json_of(run({bin("fogrig"), "allan", "run:1", "--db", d.db, "--segment", "0", "--json"}));
  EXPECT_EQ(j["run_id"], 1);
  EXPECT_GT(j["n"].get<int>(), 1000);
  // White noise 0.03 deg/s at 100 Hz: N = 0.03 / 10 * 60 = 0.18 deg/sqrt(h).
  EXPECT_NEAR(j["terms"]["N_deg_rt_h"].get<double>(), 0.18, 0.03);
  const auto t = run({bin("fogrig"), "allan", "1", "--db", d.db, "--filter", "ckf"});
  ASSERT_EQ(t.exit_code, 0) << t.err;
  EXPECT_NE(t.out.find("run 1 ckf"), std::string::npos) << t.out;
  const auto fs = run({bin("fogrig"), "allan", "1", "--db", d.db, "--fs", "10"});
  EXPECT_EQ(fs.exit_code, 2);
  EXPECT_NE(fs.err.find("--fs applies to files"), std::string::npos) << fs.err;
}

TEST(CliRunAnalysis, ErrorsNameWhatIsWrong) {
  DemoDb d;
  for (const std::string cmd : {"segments", "refilter", "allan", "calibrate"}) {
    std::vector<std::string> args = {bin("fogrig"), cmd, "9", "--db", d.db};
    if (cmd == "refilter") args.insert(args.end(), {"--filters", "ckf:label=x"});
    const auto r = run(args);
    EXPECT_EQ(r.exit_code, 2) << cmd;
    EXPECT_NE(r.err.find("no run 9"), std::string::npos) << cmd << ": " << r.err;
    args[4] = d.dir.file("missing.db");
    const auto m = run(args);
    EXPECT_EQ(m.exit_code, 2) << cmd;
    EXPECT_NE(m.err.find("no run database at"), std::string::npos) << cmd << ": " << m.err;
  }
  const auto f = run({bin("fogrig"), "segments", "1", "--db", d.db, "--filter", "nope"});
  EXPECT_EQ(f.exit_code, 2);
  EXPECT_NE(f.err.find("run 1 has no filter 'nope'"), std::string::npos) << f.err;

  // A run with two segments cannot be calibrated (needs three).
  const std::string plan = d.dir.file("short.toml");
  fogrig::test::write_file(plan, R"(name = "short"
[devices.table]
tcp = "127.0.0.1:1502"
[devices.gyro]
port = "/dev/null"
rate_hz = 100
[mounting]
latitude_deg = 45.0
[limits.axis1]
max_rate_dps = 100.0
max_accel_dps2 = 100.0
[defaults]
accel_dps2 = 50.0
settle_s = 0.5
[[steps]]
kind = "rest"
dwell_s = 2.0
[[steps]]
kind = "rate"
axis = 1
rate_dps = 10.0
dwell_s = 2.0
)");
  ASSERT_EQ(run({bin("fogrig-make-run"), "--db", d.db, "--plan", plan}).exit_code, 0);
  const auto c = run({bin("fogrig"), "calibrate", "2", "--db", d.db});
  EXPECT_EQ(c.exit_code, 1);
  EXPECT_NE(c.err.find("run 2: "), std::string::npos) << c.err;
  const auto mix = run({bin("fogrig"), "calibrate", "2", plan, "--db", d.db});
  EXPECT_EQ(mix.exit_code, 2);
}
