// `fogrig filter` as a user runs it: a rate CSV made here (a step, seeded noise), the paper's
// filters over it, and the input errors that must name their line.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "process.hpp"

using fogrig::test::bin;
using fogrig::test::run;
using fogrig::test::TempDir;

namespace {

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

std::vector<std::string> fields(const std::string& line) {
  std::vector<std::string> f;
  std::istringstream in(line);
  for (std::string x; std::getline(in, x, ',');) f.push_back(x);
  return f;
}

// 100 Hz: 70 s at 10 deg/s, then 20 s at 12 deg/s (a step after the 6001-sample fit).
std::string step_csv(std::size_t n = 9000, std::uint64_t seed = 1) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.038);
  std::ostringstream s;
  s << "t,rate,temperature_c\n";
  s.precision(10);
  for (std::size_t k = 0; k < n; ++k)
    s << static_cast<double>(k) * 0.01 << "," << (k < 7000 ? 10.0 : 12.0) + noise(rng) << ",25\n";
  return s.str();
}

}  // namespace

TEST(CliFilter, WritesOneColumnPerFilterAndFlagsForTheDetectorOnes) {
  TempDir dir;
  const auto in = dir.file("in.csv");
  const auto out = dir.file("out.csv");
  fogrig::test::write_file(in, step_csv());
  const auto r =
      run({bin("fogrig"), "filter", in, "--filters", "ckf,rwe-akfg,dmakf,dfakf", "--out", out});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto rows = lines(fogrig::test::read_file(out));
  ASSERT_EQ(rows.size(), 9001u);
  EXPECT_EQ(rows[0], "t,raw,ckf,rwe-akfg,dmakf,dfakf,flag_dmakf,flag_dfakf");
  const auto in_rows = lines(fogrig::test::read_file(in));
  std::size_t flagged = 0;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    const auto f = fields(rows[i]);
    ASSERT_EQ(f.size(), 8u) << i;
    const auto g = fields(in_rows[i]);
    EXPECT_EQ(f[0], g[0]);  // t and raw as read
    EXPECT_EQ(f[1], g[1]);
    for (int c = 2; c < 6; ++c) ASSERT_TRUE(std::isfinite(std::stod(f[c]))) << rows[i];
    ASSERT_TRUE(f[6] == "0" || f[6] == "1");
    flagged += f[7] == "1";
    if (i > 7500) {
      EXPECT_NEAR(std::stod(f[5]), 12.0, 0.1) << i;  // DFAKF on the new level
    }
  }
  EXPECT_GT(flagged, 10u);  // the step
  EXPECT_LT(flagged, 200u);
  // Fitted model and parameters on stderr.
  EXPECT_NE(r.err.find("dfakf (AMA-RWE-DFAKF): model=dynamic a1=-0."), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("fit_values=6000"), std::string::npos);
  EXPECT_NE(r.err.find("fs = 100 Hz (from t)"), std::string::npos);
  EXPECT_NE(r.err.find("transition_mode=innovation-lifted"), std::string::npos);
}

TEST(CliFilter, LiveModeStaticModelSeedAndStdout) {
  TempDir dir;
  const auto in = dir.file("in.csv");
  fogrig::test::write_file(in, step_csv(3000));
  const auto a = run({bin("fogrig"), "filter", in, "--filters", "rwe-akfg,dfakf", "--mode", "live",
                      "--model", "static", "--fs", "100", "--set", "ar_fit_samples=1000"});
  ASSERT_EQ(a.exit_code, 0) << a.err;
  const auto rows = lines(a.out);  // CSV on stdout without --out
  ASSERT_EQ(rows.size(), 3001u);
  EXPECT_EQ(rows[0], "t,raw,rwe-akfg,dfakf,flag_dfakf");
  EXPECT_NE(a.err.find("latency_samples=50"), std::string::npos) << a.err;
  EXPECT_NE(a.err.find("model=static"), std::string::npos);
  EXPECT_NE(a.err.find("fit_values=1000"), std::string::npos);
  // Same seed: same bits; another seed: other weights.
  const auto b = run({bin("fogrig"), "filter", in, "--filters", "rwe-akfg,dfakf", "--mode", "live",
                      "--model", "static", "--fs", "100", "--set", "ar_fit_samples=1000"});
  EXPECT_EQ(a.out, b.out);
  const auto c =
      run({bin("fogrig"), "filter", in, "--filters", "rwe-akfg,dfakf", "--mode", "live", "--model",
           "static", "--fs", "100", "--set", "ar_fit_samples=1000", "--seed", "2"});
  ASSERT_EQ(c.exit_code, 0);
  EXPECT_NE(a.out, c.out);
}

// cskf takes its command hints from a `commanded` column (issue 17): each change is a hint at
// the row before it, ramped at the accel_dps2 parameter; without the column the fallback
// detector catches the step.
TEST(CliFilter, CskfTakesHintsFromTheCommandedColumn) {
  TempDir dir;
  std::mt19937_64 rng(4);
  std::normal_distribution<double> noise(0.0, 0.038);
  std::ostringstream csv, plain;
  csv << "t,rate,commanded\n";
  plain << "t,rate\n";
  csv.precision(10);
  plain.precision(10);
  for (std::size_t k = 0; k < 9000; ++k) {
    const double cmd = k < 7000 ? 10.0 : 12.0;
    // The table ramps at 100 deg/s^2 from the command (1 deg/s a sample).
    const double truth = k < 7000 ? 10.0 : std::min(12.0, 10.0 + static_cast<double>(k - 6999));
    const double z = truth + noise(rng);
    csv << static_cast<double>(k) * 0.01 << "," << z << "," << cmd << "\n";
    plain << static_cast<double>(k) * 0.01 << "," << z << "\n";
  }
  fogrig::test::write_file(dir.file("in.csv"), csv.str());
  fogrig::test::write_file(dir.file("plain.csv"), plain.str());
  const auto r = run({bin("fogrig"), "filter", dir.file("in.csv"), "--filters", "ckf,cskf", "--set",
                      "accel_dps2=100"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("cskf (CSKF): model=dynamic"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("hints=1"), std::string::npos) << r.err;
  const auto rows = lines(r.out);
  ASSERT_EQ(rows.size(), 9001u);
  EXPECT_EQ(rows[0], "t,raw,ckf,cskf,flag_cskf");
  // The window: [6999 - 5, 6999 + 2 + 5 + 10] (d = 0.05 s, |dW|/a = 0.02 s, m = 0.1 s).
  std::size_t first = 0, last = 0, count = 0;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    const auto f = fields(rows[i]);
    if (f[4] == "1") {
      if (count++ == 0) first = i - 1;
      last = i - 1;
    }
    if (i - 1 > 7100) {
      ASSERT_NEAR(std::stod(f[3]), 12.0, 0.02) << i;  // on the new level at once
    }
  }
  EXPECT_EQ(first, 6994u);
  EXPECT_EQ(last, 7016u);
  EXPECT_EQ(count, 23u);
  // Without hints the step is the fallback's: an alarm at the ramp, 25 hold samples after it.
  const auto blind = run({bin("fogrig"), "filter", dir.file("plain.csv"), "--filters", "cskf"});
  ASSERT_EQ(blind.exit_code, 0) << blind.err;
  EXPECT_NE(blind.err.find("hints=0 (no commanded column)"), std::string::npos) << blind.err;
  const auto brows = lines(blind.out);
  ASSERT_EQ(brows.size(), 9001u);
  std::size_t bfirst = 0, bcount = 0;
  for (std::size_t i = 1; i < brows.size(); ++i)
    if (fields(brows[i])[3] == "1" && bcount++ == 0) bfirst = i - 1;
  EXPECT_GE(bfirst, 7000u);
  EXPECT_LE(bfirst, 7002u);
  EXPECT_GE(bcount, 26u);
  EXPECT_LE(std::abs(std::stod(fields(brows[7200])[2]) - 12.0), 0.05);
  // The static model is refused for cskf, naming the parameter.
  const auto st = run({bin("fogrig"), "filter", dir.file("in.csv"), "--filters", "cskf",
                       "--model", "static"});
  EXPECT_EQ(st.exit_code, 2);
  EXPECT_NE(st.err.find("'model'"), std::string::npos) << st.err;
}

TEST(CliFilter, UnknownFilterListsTheValidNames) {
  TempDir dir;
  const auto in = dir.file("in.csv");
  fogrig::test::write_file(in, step_csv(100));
  const auto r = run({bin("fogrig"), "filter", in, "--filters", "ckf,akf"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("unknown filter 'akf' (valid: ckf, rwe-akfg, dmkf, dmakf, dfakf, cskf)"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(run({bin("fogrig"), "filter", in, "--filters", "ckf,ckf"}).exit_code, 2);
  EXPECT_EQ(run({bin("fogrig"), "filter", in}).exit_code, 2);  // --filters is required
  const auto p = run({bin("fogrig"), "filter", in, "--filters", "ckf", "--set", "windw=3"});
  EXPECT_EQ(p.exit_code, 2);
  EXPECT_NE(p.err.find("'windw'"), std::string::npos) << p.err;
  EXPECT_EQ(run({bin("fogrig"), "filter", in, "--filters", "ckf", "--mode", "causal"}).exit_code,
            2);
}

TEST(CliFilter, BadInputIsExit2NamingTheLine) {
  TempDir dir;
  struct Case {
    std::string csv;
    std::string expect;
  };
  const Case cases[] = {
      {"time,rate\n0,1\n", ":1: missing column 't'"},
      {"t,omega\n0,1\n", ":1: missing column 'rate'"},
      {"t,rate\n0,1\n0.01,abc\n", ":3: column 'rate': not a finite number: 'abc'"},
      {"t,rate\n0,1\n0.01,2\n0.01,3\n", ":4: t = 0.01 is not after the previous t = 0.01"},
      {"t,rate\n0,1\n0.02,2\n0.01,3\n", ":4: t = 0.01 is not after"},
      {"t,rate,x\n0,1,2\n0.01,2\n", ":3: expected 3 fields, got 2"},
      {"t,rate\n0,nan\n", ":2: column 'rate': not a finite number: 'nan'"},
      {"", ": empty file"},
      {"t,rate\n", ": no data rows"},
  };
  for (const auto& c : cases) {
    const auto in = dir.file("bad.csv");
    fogrig::test::write_file(in, c.csv);
    const auto r = run({bin("fogrig"), "filter", in, "--filters", "ckf"});
    EXPECT_EQ(r.exit_code, 2) << c.csv;
    EXPECT_NE(r.err.find(in + c.expect), std::string::npos) << r.err;
  }
  const auto r = run({bin("fogrig"), "filter", "/nonexistent/in.csv", "--filters", "ckf"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("/nonexistent/in.csv"), std::string::npos);
}
