// `fogrig allan` and `fogrig calibrate` as a user runs them: files written here (CSV, .npy of
// each supported version and dtype, and broken ones), the JSON contract, the error messages.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "process.hpp"

using fogrig::test::bin;
using fogrig::test::run;
using fogrig::test::TempDir;

namespace {

// Writes an NPY file: `descr` as given, 1-D unless `shape` says otherwise.
void write_npy(const std::string& path, const std::vector<double>& v, int version = 1,
               const std::string& descr = "<f8", const std::string& shape = "",
               const std::string& order = "False", std::size_t drop_bytes = 0) {
  // append, not "(" + std::to_string(...): GCC 12's -O3 -Wrestrict false positive (PR105329)
  std::string dims = shape;
  if (dims.empty()) dims.append("(").append(std::to_string(v.size())).append(",)");
  std::string header = "{'descr': '" + descr + "', 'fortran_order': " + order + ", 'shape': " +
                       dims + ", }";
  const std::size_t pre = version == 1 ? 10 : 12;
  while ((pre + header.size() + 1) % 64 != 0) header += ' ';
  header += '\n';
  std::string out = "\x93NUMPY";
  out += static_cast<char>(version);
  out += '\0';
  const std::size_t len = header.size();
  out += static_cast<char>(len & 0xff);
  out += static_cast<char>((len >> 8) & 0xff);
  if (version != 1) {
    out += static_cast<char>((len >> 16) & 0xff);
    out += static_cast<char>((len >> 24) & 0xff);
  }
  out += header;
  if (descr == "<f4") {
    for (const double d : v) {
      const float f = static_cast<float>(d);
      out.append(reinterpret_cast<const char*>(&f), 4);
    }
  } else {
    out.append(reinterpret_cast<const char*>(v.data()), v.size() * 8);
  }
  out.resize(out.size() - drop_bytes);
  std::ofstream(path, std::ios::binary) << out;
}

std::vector<double> white(std::size_t n, double sigma, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, sigma);
  std::vector<double> v(n);
  for (auto& x : v) x = g(rng);
  return v;
}

nlohmann::json parse_one_object(const std::string& out) {
  const auto j = nlohmann::json::parse(out);  // throws unless exactly one JSON value
  EXPECT_TRUE(j.is_object());
  return j;
}

}  // namespace

TEST(CliAllan, NpyJsonFollowsTheContract) {
  TempDir dir;
  const auto f = dir.file("w.npy");
  const double sigma = 0.02, fs = 100.0;
  const auto v = white(100000, sigma, 1);
  write_npy(f, v);
  const auto r = run({bin("fogrig"), "allan", f, "--fs", "100", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = parse_one_object(r.out);
  EXPECT_EQ(j["n"], 100000);
  EXPECT_EQ(j["fs"], 100.0);
  for (const char* key : {"tau", "adev", "adev_lo", "adev_hi"}) {
    ASSERT_TRUE(j[key].is_array()) << key;
    EXPECT_EQ(j[key].size(), 16u) << key;  // octave: 1 .. 32768 samples
  }
  EXPECT_DOUBLE_EQ(j["tau"][0].get<double>(), 0.01);
  EXPECT_DOUBLE_EQ(j["tau"][15].get<double>(), 327.68);
  for (std::size_t i = 0; i < 10; ++i) {
    const double tau = j["tau"][i], adev = j["adev"][i];
    EXPECT_NEAR(adev / (sigma / std::sqrt(tau * fs)), 1.0, 0.1) << tau;
    EXPECT_LT(j["adev_lo"][i].get<double>(), adev);
    EXPECT_GT(j["adev_hi"][i].get<double>(), adev);
  }
  const auto& t = j["terms"];
  // N = sigma / sqrt(fs) [deg/sqrt(s)] * 60.
  EXPECT_NEAR(t["N_deg_rt_h"].get<double>() / (sigma / std::sqrt(fs) * 60.0), 1.0, 0.05);
  for (const char* key : {"Q_urad", "B_deg_h", "K_deg_h15", "R_deg_h2"})
    EXPECT_TRUE(t[key].is_null()) << key << " = " << t[key];
}

TEST(CliAllan, Float32AndNpyVersion2And3GiveTheSameCurve) {
  TempDir dir;
  const auto v = white(5000, 0.1, 2);
  write_npy(dir.file("a.npy"), v, 1);
  write_npy(dir.file("b.npy"), v, 2);
  write_npy(dir.file("c.npy"), v, 3);
  write_npy(dir.file("d.npy"), v, 1, "<f4");
  std::vector<nlohmann::json> out;
  for (const char* name : {"a.npy", "b.npy", "c.npy", "d.npy"}) {
    const auto r = run({bin("fogrig"), "allan", dir.file(name), "--fs", "10", "--json"});
    ASSERT_EQ(r.exit_code, 0) << name << ": " << r.err;
    out.push_back(parse_one_object(r.out));
  }
  EXPECT_EQ(out[0]["adev"], out[1]["adev"]);
  EXPECT_EQ(out[0]["adev"], out[2]["adev"]);
  for (std::size_t i = 0; i < out[0]["adev"].size(); ++i)
    EXPECT_NEAR(out[3]["adev"][i].get<double>() / out[0]["adev"][i].get<double>(), 1.0, 1e-5);
}

TEST(CliAllan, BadNpyFilesAreNamedWithTheReason) {
  TempDir dir;
  const auto v = white(100, 1.0, 3);
  struct Case {
    const char* name;
    int version;
    const char* descr;
    const char* shape;
    const char* order;
    std::size_t drop;
    const char* expect;
  };
  const Case cases[] = {
      {"be.npy", 1, ">f8", "", "False", 0, "dtype '>f8' is not supported"},
      {"int.npy", 1, "<i4", "", "False", 0, "dtype '<i4'"},
      {"2d.npy", 1, "<f8", "(10, 10)", "False", 0, "not 1-D"},
      {"fortran.npy", 1, "<f8", "", "True", 0, "fortran_order is True"},
      {"short.npy", 2, "<f8", "", "False", 16, "data truncated"},
  };
  for (const auto& c : cases) {
    write_npy(dir.file(c.name), v, c.version, c.descr, c.shape, c.order, c.drop);
    const auto r = run({bin("fogrig"), "allan", dir.file(c.name), "--fs", "1"});
    EXPECT_EQ(r.exit_code, 2) << c.name;
    EXPECT_NE(r.err.find(c.name), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << c.name << ": " << r.err;
  }
  std::ofstream(dir.file("text.npy")) << "hello";
  const auto r = run({bin("fogrig"), "allan", dir.file("text.npy"), "--fs", "1"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("NPY magic"), std::string::npos) << r.err;
}

TEST(CliAllan, CsvWithTimeColumnDerivesFsAndWritesTheCurve) {
  TempDir dir;
  const auto v = white(4000, 0.05, 4);
  {
    std::ofstream f(dir.file("r.csv"));
    f << "# a comment line\ntemperature_c,t,rate\n";
    for (std::size_t i = 0; i < v.size(); ++i) f << "25.0," << i * 0.02 << "," << v[i] << "\n";
  }
  const auto out_csv = dir.file("curve.csv");
  const auto r = run({bin("fogrig"), "allan", dir.file("r.csv"), "--taus", "0.02,0.2,2", "--csv",
                      out_csv, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = parse_one_object(r.out);
  EXPECT_NEAR(j["fs"].get<double>(), 50.0, 1e-9);
  ASSERT_EQ(j["tau"].size(), 3u);
  EXPECT_DOUBLE_EQ(j["tau"][2].get<double>(), 2.0);
  const std::string curve = fogrig::test::read_file(out_csv);
  EXPECT_EQ(curve.substr(0, curve.find('\n')), "tau_s,m,adev,adev_lo,adev_hi,edf,noise");
  EXPECT_EQ(std::count(curve.begin(), curve.end(), '\n'), 4);
  // The table form names the terms.
  const auto t = run({bin("fogrig"), "allan", dir.file("r.csv")});
  ASSERT_EQ(t.exit_code, 0) << t.err;
  EXPECT_NE(t.out.find("angle random walk"), std::string::npos);
}

TEST(CliAllan, CsvErrorsNameFileLineAndField) {
  TempDir dir;
  std::ofstream(dir.file("bad.csv")) << "t,rate\n0,1\n0.1,2\n0.2,x3\n";
  auto r = run({bin("fogrig"), "allan", dir.file("bad.csv")});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("bad.csv:4: field 'rate': 'x3' is not a finite number"), std::string::npos)
      << r.err;
  std::ofstream(dir.file("norate.csv")) << "t,omega\n0,1\n";
  r = run({bin("fogrig"), "allan", dir.file("norate.csv")});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("norate.csv:1: header has no column(s) rate"), std::string::npos) << r.err;
  std::ofstream(dir.file("back.csv")) << "t,rate\n0,1\n0.1,2\n0.05,3\n";
  r = run({bin("fogrig"), "allan", dir.file("back.csv")});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("back.csv:4: t = 0.05 does not increase"), std::string::npos) << r.err;
  std::ofstream(dir.file("ragged.csv")) << "t,rate\n0,1\n0.1\n";
  r = run({bin("fogrig"), "allan", dir.file("ragged.csv")});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("ragged.csv:3: expected 2 fields, found 1"), std::string::npos) << r.err;
  std::ofstream(dir.file("nofs.csv")) << "rate\n1\n2\n3\n4\n";
  r = run({bin("fogrig"), "allan", dir.file("nofs.csv")});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--fs"), std::string::npos) << r.err;
  r = run({bin("fogrig"), "allan", dir.file("missing.csv"), "--fs", "1"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("cannot open"), std::string::npos) << r.err;
  r = run({bin("fogrig"), "allan", dir.file("nofs.csv"), "--fs", "1", "--taus", "100"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--taus"), std::string::npos) << r.err;
}

namespace {

// A rate test at 100 Hz: each commanded rate held 40 s, the table ramping at 100 deg/s^2 (the
// first samples after a change, up to 2 s, are off the commanded rate: --settle removes them).
void write_rate_test(const std::string& path, double sf, double bias_deg_h, double earth_deg_h,
                     unsigned seed) {
  const double rates[] = {0, 5, -5, 20, -20, 50, -50, 100, -100, 0};
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 0.02);
  std::ofstream f(path);
  f << "t,rate,commanded\n";
  double table = 0.0;
  std::size_t k = 0;
  for (const double w : rates) {
    for (int i = 0; i < 4000; ++i, ++k) {
      table = w > table ? std::min(w, table + 1.0) : std::max(w, table - 1.0);
      const double out = sf * (table + earth_deg_h / 3600.0) + bias_deg_h / 3600.0 + g(rng);
      f << k * 0.01 << "," << out << "," << w << "\n";
    }
  }
}

}  // namespace

TEST(CliCalibrate, RecoversScaleFactorAndBiasWithinUncertainty) {
  TempDir dir;
  const double sf = 1.000250, bias = 2.0, lat = 47.4;
  const double earth = 15.041067 * std::sin(lat * M_PI / 180.0);  // the rig's one constant
  write_rate_test(dir.file("run1.csv"), sf, bias, earth, 1);
  const auto r = run({bin("fogrig"), "calibrate", dir.file("run1.csv"), "--json", "--latitude",
                      "47.4", "--axis", "up", "--settle", "2.5"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = parse_one_object(r.out);
  EXPECT_NEAR(j["scale_factor"].get<double>(), sf, 3.0 * j["scale_factor_sigma"].get<double>());
  // The dwells' noise (0.02 deg/s a sample, 3750 samples a dwell) gives 2.03e-6 through the
  // two-slope fit over 0, +-5, +-20, +-50, +-100 deg/s: the stated sigma is at least that (it is
  // the floor) and, with the right model, not much more.
  EXPECT_GT(j["scale_factor_sigma"].get<double>(), 1.9e-6);
  EXPECT_LT(j["scale_factor_sigma"].get<double>(), 3e-6);
  EXPECT_NEAR(j["bias_deg_h"].get<double>(), bias, 3.0 * j["bias_sigma_deg_h"].get<double>());
  EXPECT_NEAR(j["earth_rate_deg_h"].get<double>(), earth, 1e-9);
  EXPECT_TRUE(j["nonlinearity_ppm"].is_number());
  EXPECT_TRUE(j["asymmetry_ppm"].is_number());
  ASSERT_EQ(j["segments"].size(), 10u);
  EXPECT_EQ(j["segments"][1]["commanded"], 5.0);
  EXPECT_EQ(j["segments"][1]["n"], 3750);  // 40 s - 2.5 s settle at 100 Hz
  // The segment mean: SF (5 + Earth) + bias, to 4 standard errors of 3750 samples of 0.02.
  EXPECT_NEAR(j["segments"][1]["mean"].get<double>(), sf * (5.0 + earth / 3600.0) + bias / 3600.0,
              4.0 * 0.02 / std::sqrt(3750.0));
  EXPECT_TRUE(j["bias_stability_deg_h"].is_number());

  // Without --settle the 1 s ramps bias the segment means: the residuals show it.
  const auto unsettled =
      run({bin("fogrig"), "calibrate", dir.file("run1.csv"), "--json", "--settle", "0"});
  ASSERT_EQ(unsettled.exit_code, 0) << unsettled.err;
  const auto u = parse_one_object(unsettled.out);
  EXPECT_GT(u["nonlinearity_ppm"].get<double>(), 10.0 * j["nonlinearity_ppm"].get<double>());
}

TEST(CliCalibrate, SeveralRunsGiveRepeatability) {
  TempDir dir;
  write_rate_test(dir.file("a.csv"), 1.000250, 1.0, 0.0, 1);
  write_rate_test(dir.file("b.csv"), 1.000260, 1.5, 0.0, 2);
  write_rate_test(dir.file("c.csv"), 1.000240, 0.5, 0.0, 3);
  const auto r = run({bin("fogrig"), "calibrate", dir.file("a.csv"), dir.file("b.csv"),
                      dir.file("c.csv"), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = parse_one_object(r.out);
  ASSERT_EQ(j["runs"].size(), 3u);
  EXPECT_EQ(j["segments"].size(), 30u);
  const auto& rep = j["repeatability"];
  EXPECT_EQ(rep["runs"], 3);
  // Spread of 1.000240/250/260: 10 ppm; of the biases 0.5 deg/h; plus the noise of each fit.
  EXPECT_NEAR(rep["scale_factor_sigma_ppm"].get<double>(), 10.0, 2.0);
  EXPECT_NEAR(rep["bias_sigma_deg_h"].get<double>(), 0.5, 0.3);
  const auto table = run({bin("fogrig"), "calibrate", dir.file("a.csv"), dir.file("b.csv")});
  ASSERT_EQ(table.exit_code, 0) << table.err;
  EXPECT_NE(table.out.find("repeatability"), std::string::npos);
}

TEST(CliCalibrate, NeedsTheCommandedColumnAndEnoughSegments) {
  TempDir dir;
  std::ofstream(dir.file("nocmd.csv")) << "t,rate\n0,1\n";
  auto r = run({bin("fogrig"), "calibrate", dir.file("nocmd.csv")});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("nocmd.csv:1: header has no column(s) commanded"), std::string::npos)
      << r.err;
  {
    std::ofstream f(dir.file("one.csv"));
    f << "t,rate,commanded\n";
    for (int i = 0; i < 1000; ++i) f << i * 0.01 << ",1.0,1\n";
  }
  r = run({bin("fogrig"), "calibrate", dir.file("one.csv")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("at least 3 segments"), std::string::npos) << r.err;
  r = run({bin("fogrig"), "calibrate", dir.file("x.npy")});
  EXPECT_EQ(r.exit_code, 2);
}

TEST(CliReplicate, Table2ReproducesTheRobustOrderings) {
  // docs/algorithms.md §11.4, the robust expectations at sigma = 0.038 (Table 2 profile, 100 Hz):
  // first segment identical for the RWE family; T_conv DFAKF < CKF << RWE-AKFG after every step.
  const auto r = run({bin("fogrig"), "replicate", "--table", "2", "--json", "--seed", "3"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = parse_one_object(r.out);
  const auto& rows = j["table2"]["rows"];
  ASSERT_EQ(rows.size(), 16u);
  const auto& first = rows[0]["filters"];
  EXPECT_EQ(first["rwe-akfg"]["rmse_steady"], first["dmakf"]["rmse_steady"]);
  EXPECT_EQ(first["rwe-akfg"]["rmse_steady"], first["dfakf"]["rmse_steady"]);
  EXPECT_EQ(rows[1]["filters"]["ckf"]["paper"], 0.0071);
  int steps = 0;
  for (std::size_t k = 1; k < rows.size(); ++k) {
    if (rows[k]["step"].get<double>() == 0.0) continue;  // the 0 -> 0 row
    ++steps;
    const auto& f = rows[k]["filters"];
    ASSERT_FALSE(f["ckf"]["t_conv_s"].is_null()) << k;
    ASSERT_FALSE(f["dfakf"]["t_conv_s"].is_null()) << k;
    EXPECT_LT(f["dfakf"]["t_conv_s"].get<double>(), f["ckf"]["t_conv_s"].get<double>()) << k;
    const bool rwe_beyond = f["rwe-akfg"]["conv_beyond_segment"].get<bool>();
    if (!rwe_beyond) {
      EXPECT_GT(f["rwe-akfg"]["t_conv_s"].get<double>(), 4.0 * f["ckf"]["t_conv_s"].get<double>())
          << k;
    }
    // RMSE_full after a step: DFAKF < CKF << RWE-AKFG ("<<": more than 4x, as for T_conv).
    EXPECT_LT(f["dfakf"]["rmse_full"].get<double>(), f["ckf"]["rmse_full"].get<double>()) << k;
    EXPECT_GT(f["rwe-akfg"]["rmse_full"].get<double>(), 4.0 * f["ckf"]["rmse_full"].get<double>())
        << k;
  }
  EXPECT_EQ(steps, 14);

  // The cskf column (issue 17): the profile's 14 commands as hints, no paper value, and below
  // the CKF's steady RMSE in every row.
  EXPECT_EQ(j["table2"]["hints"], 14);
  EXPECT_EQ(j["table2"]["hint_error_s"], 0.05);
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const auto& f = rows[k]["filters"];
    ASSERT_TRUE(f.contains("cskf")) << k;
    EXPECT_TRUE(f["cskf"]["paper"].is_null());
    EXPECT_LT(f["cskf"]["rmse_steady"].get<double>(), f["ckf"]["rmse_steady"].get<double>()) << k;
    if (k > 0) {
      EXPECT_LT(f["cskf"]["rmse_full"].get<double>(), f["dfakf"]["rmse_full"].get<double>()) << k;
    }
  }
}
