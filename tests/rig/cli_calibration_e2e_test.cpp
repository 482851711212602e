// Issue 16 end to end: `fogrig run --mock` with a truth-configured mock FOG (docs/mock.md, "Error
// model": scale factor, asymmetry, nonlinearity, bias, temperature terms), then `fogrig calibrate
// RUN --json`: every estimate of the IEEE 952 model within its stated uncertainty of the truth,
// with uncertainties the noise accounts for; the single-slope figures beside it; the same numbers
// from a CSV of the run's dwells (one implementation); a run and its resumption as one logical
// run in `calibrate --campaign`, `show` and the report; device time in what a user reads.
#include <gtest/gtest.h>
#include <signal.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "fogrig/rig/run_store.hpp"
#include "process.hpp"

namespace {

using namespace std::chrono_literals;
using fogrig::test::bin;
using fogrig::test::Child;
using fogrig::test::run;
using fogrig::test::TempDir;
using nlohmann::json;
namespace store = fogrig::rig::store;

constexpr const char* kSpeed = "20";
constexpr double kNoiseArw = 0.1;  // deg/sqrt(h): 0.0167 deg/s a sample at 100 Hz

// The issue's plan: two 30 s rests around the alternating +-10/20/50/100 deg/s ladder, 100 Hz.
std::string plan_text() {
  return R"(name = "e2e-ieee952"
campaign = "e2e-cal"
[devices.table]
tcp = "127.0.0.1:1"
watchdog_ms = 3000          # wall clock: a loaded CI host must not trip it
settle_time_ms = 200
[devices.gyro]
port = "/dev/null"
rate_hz = 100
stall_timeout_ms = 2000     # wall clock
[mounting]
input_axis = 1
orientation = "up"
latitude_deg = 45.0
[limits.axis1]
max_rate_dps = 150.0
max_accel_dps2 = 200.0
[interlocks]
table_fault = "abort"
link_loss = "abort"
gyro_stall = "abort"
gyro_unplug = "abort"
[defaults]
axis = 1
accel_dps2 = 100.0
settle_s = 0.5
dwell_s = 10.0
[[steps]]
kind = "rest"
dwell_s = 30.0
[[steps]]
kind = "ladder"
rates_dps = [10.0, 20.0, 50.0, 100.0]
mirror = true
alternate = true
[[steps]]
kind = "rest"
dwell_s = 30.0
)";
}

// The mock FOG's truth (docs/mock.md): SF(w) = 1 + 1e-6 (sf + nl |w| / FS +/- asym / 2),
// out = SF(w) w + bias + tc (T - 25), T = 25 + rise (1 - exp(-t / tau)); no Earth's rate.
struct Truth {
  double asym_ppm = 0.0;
  double nl_ppm = 0.0;
  double tc = 0.0;      // deg/h per degC
  double rise_c = 0.0;  // warm-up
  unsigned seed = 1;
  [[nodiscard]] std::string mock_config() const {
    char b[1024];
    std::snprintf(b, sizeof b,
                  "seed = %u\n[table.axis1]\nripple_ppm = 0.0\n[fog]\npreset = \"ideal\"\n"
                  "earth_rate = false\nscale_factor_ppm = 500.0\n"
                  "scale_factor_asymmetry_ppm = %g\nscale_factor_nonlinearity_ppm = %g\n"
                  "full_scale_dps = 100.0\nbias_deg_per_h = 10.0\nbias_tc_deg_per_h_per_c = %g\n"
                  "temp_ref_c = 25.0\nambient_c = 25.0\nwarmup_rise_c = %g\nwarmup_tau_s = 100.0\n"
                  "arw_deg_per_sqrt_h = %g\n",
                  seed, asym_ppm, nl_ppm, tc, rise_c, kNoiseArw);
    return b;
  }
  // The dwell's noiseless mean output, at its mean temperature (the bias is linear in T).
  [[nodiscard]] double out(double w, double temp_c) const {
    const double sf =
        1.0 + 1e-6 * (500.0 + nl_ppm * std::abs(w) / 100.0 + (w >= 0 ? 0.5 : -0.5) * asym_ppm);
    return sf * w + (10.0 + tc * (temp_c - 25.0)) / 3600.0;
  }
};

json json_of(const fogrig::test::RunResult& r) {
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  return json::parse(r.out, nullptr, false);
}

// One recorded run of the plan against the configured mock.
struct Recorded {
  TempDir dir;
  std::string db = dir.file("run.db");
  std::string run_out;
  bool record(const Truth& t) {
    fogrig::test::write_file(dir.file("plan.toml"), plan_text());
    fogrig::test::write_file(dir.file("mock.toml"), t.mock_config());
    const auto r = run({bin("fogrig"), "run", dir.file("plan.toml"), "--mock", "--speed", kSpeed,
                        "--db", db, "--mock-config", dir.file("mock.toml")},
                       180s);
    run_out = r.out;
    EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
    return r.exit_code == 0;
  }
  json calibrate(const std::string& run_ref = "1") {
    return json_of(
        run({bin("fogrig"), "calibrate", run_ref, "--db", db, "--json", "--keep-earth-rate"}));
  }
};

// The truth through the model's own definition: the noiseless dwell means (at the recorded
// dwells' rates and mean temperatures) fitted by an independent least squares.
struct Expected {
  Eigen::VectorXd beta;  // K+, K-, B0 [deg/s], (Kt [deg/s/degC])
  Eigen::VectorXd resid;
  Eigen::MatrixXd x;
  double t_ref = 0.0;
};
Expected expected(const Truth& t, const json& segs, bool temperature_term) {
  const auto k = static_cast<Eigen::Index>(segs.size());
  Expected e;
  e.x.resize(k, temperature_term ? 4 : 3);
  Eigen::VectorXd y(k);
  for (const auto& s : segs) e.t_ref += s["temperature_c"].get<double>();
  e.t_ref /= static_cast<double>(k);
  for (Eigen::Index i = 0; i < k; ++i) {
    const auto& s = segs[static_cast<std::size_t>(i)];
    const double w = s["commanded"].get<double>(), temp = s["temperature_c"].get<double>();
    e.x(i, 0) = std::max(w, 0.0);
    e.x(i, 1) = std::min(w, 0.0);
    e.x(i, 2) = 1.0;
    if (temperature_term) e.x(i, 3) = temp - e.t_ref;
    y(i) = t.out(w, temp);
  }
  e.beta = e.x.colPivHouseholderQr().solve(y);
  e.resid = y - e.x * e.beta;
  return e;
}

// Each estimate within 3 stated sigmas of the truth; each sigma within a factor 2.5 of what the
// dwells' own standard errors (and the truth's nonlinearity residuals, which the model keeps by
// definition) give through the fit: not inflated by a part of the gyro the model misses.
void expect_truth(const Truth& t, const json& r, bool temperature_term) {
  const auto& segs = r["segments"];
  ASSERT_EQ(segs.size(), 10u);  // two rests and eight rates
  const Expected e = expected(t, segs, temperature_term);
  const auto k = e.x.rows(), p = e.x.cols();
  const Eigen::MatrixXd inv = (e.x.transpose() * e.x).inverse();
  Eigen::VectorXd var(k);
  for (Eigen::Index i = 0; i < k; ++i) {
    const double se = segs[static_cast<std::size_t>(i)]["mean_sigma"].get<double>();
    var(i) = se * se + e.resid.squaredNorm() / static_cast<double>(k - p);
  }
  const auto sigma_of = [&](const Eigen::VectorXd& a) {
    const Eigen::VectorXd g = e.x * (inv * a);  // d(a'beta)/dy
    return std::sqrt(g.cwiseProduct(g).dot(var));
  };
  const auto within = [](double stated, double noise, const char* what) {
    EXPECT_GT(stated, noise / 2.5) << what;
    EXPECT_LT(stated, noise * 2.5) << what;
  };
  const double k_true = 0.5 * (e.beta(0) + e.beta(1));
  Eigen::VectorXd a_sf = Eigen::VectorXd::Zero(p), a_b = a_sf, a_as = a_sf;
  a_sf(0) = a_sf(1) = 0.5;
  a_b(2) = 3600.0;
  a_as(0) = 1e6 / k_true;
  a_as(1) = -1e6 / k_true;
  EXPECT_NEAR(r["scale_factor"].get<double>(), k_true, 3.0 * r["scale_factor_sigma"].get<double>());
  within(r["scale_factor_sigma"].get<double>(), sigma_of(a_sf), "scale_factor_sigma");
  const double asym_true = (e.beta(0) - e.beta(1)) / k_true * 1e6;
  EXPECT_NEAR(r["asymmetry_ppm"].get<double>(), asym_true,
              3.0 * r["asymmetry_sigma_ppm"].get<double>());
  within(r["asymmetry_sigma_ppm"].get<double>(), sigma_of(a_as), "asymmetry_sigma_ppm");
  EXPECT_NEAR(r["bias_deg_h"].get<double>(), e.beta(2) * 3600.0,
              3.0 * r["bias_sigma_deg_h"].get<double>());
  within(r["bias_sigma_deg_h"].get<double>(), sigma_of(a_b), "bias_sigma_deg_h");
  // Nonlinearity: the model's residuals; the max (ppm FS) within 4 noise floors of the truth's.
  // It is the largest of ten residuals: pure noise exceeds 3 floors (2.7 standard errors of a
  // rate dwell) in a few % of the runs (one did, at 14.7 against 14.4 ppm FS), 4 in ~0.1 %.
  double true_max = 0.0;
  for (Eigen::Index i = 0; i < k; ++i) true_max = std::max(true_max, std::abs(e.resid(i)));
  const double noise_floor = r["nonlinearity"]["noise_ppm_fs"].get<double>();
  EXPECT_NEAR(r["nonlinearity_ppm"].get<double>(), true_max / (k_true * 100.0) * 1e6,
              4.0 * noise_floor);
  if (temperature_term) {
    const auto& tj = r["temperature"];
    EXPECT_TRUE(tj["used"].get<bool>());
    EXPECT_NEAR(tj["coefficient_deg_h_per_c"].get<double>(), e.beta(3) * 3600.0,
                3.0 * tj["coefficient_sigma_deg_h_per_c"].get<double>());
    EXPECT_NEAR(tj["ref_c"].get<double>(), e.t_ref, 1e-9);
  }
}

}  // namespace

// The issue's reproduction: asymmetry only. The single slope (kept under `single_slope`) gives
// the issue's bias of ~29 deg/h and ~100 ppm FS of "nonlinearity"; the model gives the truth.
TEST(CliCalibrationE2E, AsymmetryAlone) {
  Truth t;
  t.asym_ppm = 300.0;
  t.seed = 16;
  Recorded rec;
  ASSERT_TRUE(rec.record(t));
  const auto j = rec.calibrate();
  const auto& r = j["runs"][0];
  EXPECT_EQ(r["model"], "ieee952-two-slope");
  EXPECT_EQ(r["bias_source"], "intercept of the model");
  expect_truth(t, r, false);
  EXPECT_NEAR(r["bias_deg_h"].get<double>(), 10.0, 3.0 * r["bias_sigma_deg_h"].get<double>());
  EXPECT_LT(r["scale_factor_sigma_ppm"].get<double>(), 8.0);
  EXPECT_LT(r["nonlinearity_ppm"].get<double>(),
            4.0 * r["nonlinearity"]["noise_ppm_fs"].get<double>());  // truth: none
  const auto& s = r["single_slope"];
  EXPECT_EQ(s["model"], "single-slope");
  // intercept = bias + asym/2 * mean |w| (mean |w| = 36 deg/s over the ten dwells) = 29.4 deg/h
  EXPECT_NEAR(s["bias_deg_h"].get<double>(), 10.0 + 0.5 * 300e-6 * 36.0 * 3600.0,
              3.0 * s["bias_sigma_deg_h"].get<double>());
  EXPECT_GT(s["nonlinearity_ppm"].get<double>(), 50.0);
  EXPECT_GT(s["scale_factor_sigma_ppm"].get<double>(),
            4.0 * r["scale_factor_sigma_ppm"].get<double>());
  std::printf(
      "figures: model %s: SF %.8f +- %.2f ppm, asym %.1f +- %.1f ppm, bias %.2f +- %.2f "
      "deg/h, NL %.1f ppm FS (noise floor %.1f); single slope: bias %.1f +- %.1f deg/h, NL "
      "%.1f ppm FS, SF sigma %.1f ppm\n",
      r["model"].get<std::string>().c_str(), r["scale_factor"].get<double>(),
      r["scale_factor_sigma_ppm"].get<double>(), r["asymmetry_ppm"].get<double>(),
      r["asymmetry_sigma_ppm"].get<double>(), r["bias_deg_h"].get<double>(),
      r["bias_sigma_deg_h"].get<double>(), r["nonlinearity_ppm"].get<double>(),
      r["nonlinearity"]["noise_ppm_fs"].get<double>(), s["bias_deg_h"].get<double>(),
      s["bias_sigma_deg_h"].get<double>(), s["nonlinearity_ppm"].get<double>(),
      s["scale_factor_sigma_ppm"].get<double>());

  // The table says which model gave each number.
  const auto txt = run({bin("fogrig"), "calibrate", "run:1", "--db", rec.db, "--keep-earth-rate"});
  ASSERT_EQ(txt.exit_code, 0) << txt.err;
  for (const char* want :
       {"model               ieee952-two-slope", "[ieee952-two-slope]", "asymmetry           ",
        " +- ", "single slope        ", "[single-slope, for comparison]", "bias stability      ",
        "at tau = 10 s"})
    EXPECT_NE(txt.out.find(want), std::string::npos) << want << "\n" << txt.out;

  // One implementation: a CSV of the run's dwells (device time, rate, commanded, temperature)
  // gives the stored run's numbers.
  {
    store::RunStore st(rec.db, store::RunStore::Open::existing);
    std::string csv = "t,rate,commanded,temperature_c\n";
    for (const auto& g : st.segments(1)) {
      if (!g.dwell_start_index || g.status != store::SegmentStatus::complete) continue;
      const auto c = st.samples(1, {*g.dwell_start_index, *g.dwell_end_index - 1});
      for (std::size_t i = 0; i < c.size(); ++i) {
        char line[160];
        std::snprintf(line, sizeof line, "%.17g,%.17g,%.17g,%.17g\n",
                      static_cast<double>(c.device_t_ns[i]) * 1e-9, c.rate_dps[i],
                      *g.input_axis_rate_dps, c.temperature_c[i]);
        csv += line;
      }
    }
    fogrig::test::write_file(rec.dir.file("dwells.csv"), csv);
  }
  const auto f = json_of(
      run({bin("fogrig"), "calibrate", rec.dir.file("dwells.csv"), "--settle", "0", "--json"}));
  EXPECT_EQ(f["model"], r["model"]);
  ASSERT_EQ(f["segments"].size(), r["segments"].size());
  for (const char* key : {"scale_factor", "scale_factor_sigma", "bias_deg_h", "bias_sigma_deg_h",
                          "asymmetry_ppm", "asymmetry_sigma_ppm", "nonlinearity_ppm"})
    EXPECT_NEAR(f[key].get<double>(), r[key].get<double>(), 1e-9 * std::abs(r[key].get<double>()))
        << key;
  EXPECT_NEAR(f["single_slope"]["bias_deg_h"].get<double>(),
              r["single_slope"]["bias_deg_h"].get<double>(), 1e-9);
}

TEST(CliCalibrationE2E, NonlinearityAlone) {
  Truth t;
  t.nl_ppm = 400.0;
  t.seed = 17;
  Recorded rec;
  ASSERT_TRUE(rec.record(t));
  const auto r = rec.calibrate()["runs"][0];
  EXPECT_EQ(r["model"], "ieee952-two-slope");
  expect_truth(t, r, false);
  EXPECT_NEAR(r["asymmetry_ppm"].get<double>(), 0.0, 3.0 * r["asymmetry_sigma_ppm"].get<double>());
  EXPECT_NEAR(r["bias_deg_h"].get<double>(), 10.0, 3.0 * r["bias_sigma_deg_h"].get<double>());
  EXPECT_GT(r["nonlinearity_ppm"].get<double>(),
            10.0 * r["nonlinearity"]["noise_ppm_fs"].get<double>());
}

TEST(CliCalibrationE2E, TemperatureAlone) {
  Truth t;
  t.tc = 2.0;
  t.rise_c = 10.0;
  t.seed = 18;
  Recorded rec;
  ASSERT_TRUE(rec.record(t));
  const auto r = rec.calibrate()["runs"][0];
  EXPECT_EQ(r["model"], "ieee952-two-slope-temperature");
  EXPECT_EQ(r["bias_source"], "intercept of the model at temperature.ref_c");
  expect_truth(t, r, true);
  const double t_ref = r["temperature"]["ref_c"].get<double>();
  EXPECT_GT(t_ref, 27.0);  // warmed up by then
  EXPECT_NEAR(r["bias_deg_h"].get<double>(), 10.0 + 2.0 * (t_ref - 25.0),
              3.0 * r["bias_sigma_deg_h"].get<double>());
  EXPECT_NEAR(r["asymmetry_ppm"].get<double>(), 0.0, 3.0 * r["asymmetry_sigma_ppm"].get<double>());
}

TEST(CliCalibrationE2E, AsymmetryNonlinearityAndTemperatureTogether) {
  Truth t;
  t.asym_ppm = 300.0;
  t.nl_ppm = 400.0;
  t.tc = 2.0;
  t.rise_c = 10.0;
  t.seed = 19;
  Recorded rec;
  ASSERT_TRUE(rec.record(t));
  const auto r = rec.calibrate()["runs"][0];
  EXPECT_EQ(r["model"], "ieee952-two-slope-temperature");
  expect_truth(t, r, true);
}

// A run stopped half way and resumed is one logical run: one repetition of the campaign (it was
// counted as two independent ones), listed together by `show` and the report, and the resumed
// run expects only its remaining steps.
TEST(CliCalibrationE2E, AResumedRunIsOneLogicalRun) {
  TempDir dir;
  const auto db = dir.file("run.db");
  fogrig::test::write_file(dir.file("plan.toml"), plan_text());
  Truth t;
  t.asym_ppm = 300.0;
  t.seed = 20;
  fogrig::test::write_file(dir.file("mock.toml"), t.mock_config());
  const std::vector<std::string> base{bin("fogrig"),
                                      "run",
                                      dir.file("plan.toml"),
                                      "--mock",
                                      "--speed",
                                      kSpeed,
                                      "--db",
                                      db,
                                      "--mock-config",
                                      dir.file("mock.toml")};
  {
    auto c = Child::spawn(base, dir.file("first.err"));
    ASSERT_TRUE(c.wait_for_line("step 6/", 120s)) << c.stdout_text();
    c.signal(SIGTERM);
    const auto code = c.wait(60s);
    ASSERT_TRUE(code);
    EXPECT_EQ(*code, 1) << c.stdout_text();
    // The first run expects the whole plan, in device time, with the wall time at --speed.
    EXPECT_NE(c.stdout_text().find("of device time"), std::string::npos) << c.stdout_text();
    EXPECT_NE(c.stdout_text().find("wall time at x20"), std::string::npos) << c.stdout_text();
  }
  auto args = base;
  args.insert(args.end(), {"--resume", "run:1"});
  const auto second = run(args, 180s);
  ASSERT_EQ(second.exit_code, 0) << second.out << second.err;
  // Expected: the remaining steps only.
  EXPECT_NE(second.out.find("(steps "), std::string::npos) << second.out;
  const auto plan_check = run({bin("fogrig"), "plan", "check", dir.file("plan.toml")});
  const auto full_at = plan_check.out.find("expected duration: ");
  ASSERT_NE(full_at, std::string::npos) << plan_check.out;
  const auto full_from = full_at + std::string("expected duration: ").size();
  const auto full_end =
      std::min(plan_check.out.find(" (", full_from), plan_check.out.find('\n', full_from));
  const std::string full = plan_check.out.substr(full_from, full_end - full_from);
  EXPECT_NE(second.out.find("expected "), std::string::npos) << second.out;
  EXPECT_EQ(second.out.find("expected " + full + " of device time"), std::string::npos)
      << "the resumed run expects the whole plan (" << full << "):\n"
      << second.out;

  // calibrate --campaign: one logical run, no repeatability of one experiment with itself.
  const auto c = json_of(run({bin("fogrig"), "calibrate", "--campaign", "e2e-cal", "--db", db,
                              "--json", "--keep-earth-rate"}));
  ASSERT_EQ(c["runs"].size(), 1u) << c.dump();
  EXPECT_TRUE(c["repeatability"].is_null());
  EXPECT_TRUE(c["runs_not_completed"].empty());
  EXPECT_EQ(c["runs"][0]["logical_run"]["runs"], (json{1, 2}));
  EXPECT_EQ(c["runs"][0]["segments"].size(), 10u);  // every dwell, from both runs
  expect_truth(t, c["runs"][0], false);
  // Either run gives the logical run; both are refused as two repetitions.
  const auto one =
      json_of(run({bin("fogrig"), "calibrate", "2", "--db", db, "--json", "--keep-earth-rate"}));
  EXPECT_EQ(one["runs"][0]["scale_factor"], c["runs"][0]["scale_factor"]);
  const auto both = run({bin("fogrig"), "calibrate", "1", "2", "--db", db});
  EXPECT_EQ(both.exit_code, 2);
  EXPECT_NE(both.err.find("one logical run"), std::string::npos) << both.err;

  // show: listed together, device times; --json: logical_run and device times.
  const auto show = run({bin("fogrig"), "show", "run:2", "--db", db});
  ASSERT_EQ(show.exit_code, 0) << show.err;
  EXPECT_NE(show.out.find("logical run"), std::string::npos) << show.out;
  EXPECT_NE(show.out.find("run 1"), std::string::npos) << show.out;
  EXPECT_NE(show.out.find("device seconds"), std::string::npos) << show.out;
  const auto sj = json_of(run({bin("fogrig"), "show", "2", "--db", db, "--json"}));
  EXPECT_EQ(sj["logical_run"]["root"], 1);
  ASSERT_EQ(sj["logical_run"]["runs"].size(), 2u);
  EXPECT_EQ(sj["logical_run"]["runs"][1]["resume_of"], 1);
  ASSERT_FALSE(sj["segments"].empty());
  EXPECT_TRUE(sj["segments"][0]["dwell_start_device_s"].is_number());
  // Device time at 100 Hz is the sample index / 100 (no gap); the host's is 20 x shorter.
  const auto& g0 = sj["segments"][0];
  EXPECT_NEAR(g0["dwell_start_device_s"].get<double>(),
              g0["dwell_start_index"].get<double>() / 100.0, 1e-9);
  EXPECT_LT(g0["dwell_end_t_ns"].get<double>() * 1e-9, g0["dwell_end_device_s"].get<double>());

  // The report of either run lists them together and shows the logical run's calibration.
  const auto rep = run({bin("fogrig"), "report", "run:2", "--db", db, "--out", dir.file("r.html")});
  ASSERT_EQ(rep.exit_code, 0) << rep.err;
  const auto html = fogrig::test::read_file(dir.file("r.html"));
  EXPECT_NE(html.find("\"logical_run\":{\"root\":1"), std::string::npos);
  EXPECT_NE(html.find("\"model\":\"ieee952-two-slope\""), std::string::npos);
  EXPECT_NE(html.find("\"device_t_s\":["), std::string::npos);
}

// Every command that takes RUN takes run:N (one parser), and says what is wrong otherwise.
TEST(CliCalibrationE2E, EveryRunArgumentTakesRunColonN) {
  Truth t;
  t.seed = 21;
  Recorded rec;
  ASSERT_TRUE(rec.record(t));
  for (const std::vector<std::string>& cmd : {std::vector<std::string>{"show", "run:1"},
                                              {"report", "run:1", "--out", rec.dir.file("a.html")},
                                              {"export", "run:1", "--csv", rec.dir.file("csv")},
                                              {"segments", "run:1"},
                                              {"allan", "run:1"},
                                              {"calibrate", "run:1"},
                                              {"refilter", "run:1", "--filters", "ckf:label=ckf2"}}) {
    std::vector<std::string> argv{bin("fogrig")};
    argv.insert(argv.end(), cmd.begin(), cmd.end());
    argv.insert(argv.end(), {"--db", rec.db});
    const auto r = run(argv);
    EXPECT_EQ(r.exit_code, 0) << cmd[0] << ": " << r.err;
  }
  const auto bad = run({bin("fogrig"), "show", "run:x", "--db", rec.db});
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("'run:x' is not a run id (give N or run:N"), std::string::npos) << bad.err;
  // Events print numbers for people: "device speed x20", not "x20.000000".
  const auto show = run({bin("fogrig"), "show", "1", "--db", rec.db});
  EXPECT_NE(show.out.find("device speed x20"), std::string::npos) << show.out;
  EXPECT_EQ(show.out.find("x20.000000"), std::string::npos) << show.out;
}
