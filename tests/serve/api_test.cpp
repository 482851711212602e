// The monitor's JSON API against a database recorded by fogrig-make-run: every endpoint's shape,
// the decimation (max_points respected, min/max preserved, ranges), the 4xx cases (unknown run,
// bad ranges and parameters, path traversal) and the streamed CSV.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

#include "fogrig/rig/run_store.hpp"
#include "process.hpp"
#include "serve/api.hpp"

using fogrig::test::bin;
using fogrig::test::run;
using fogrig::test::TempDir;
namespace serve = fogrig::rig::serve;
namespace store = fogrig::rig::store;
using json = nlohmann::json;

namespace {

// One completed run of the demo plan (two filters would be nicer; the plan has what it has).
class ApiTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    db_ = dir_->file("runs.db");
    const auto r = run({bin("fogrig-make-run"), "--db", db_, "--plan",
                        std::string(FOGRIG_SOURCE_DIR) + "/experiments/demo.toml", "--seed", "3"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static json get(serve::Api& api, const std::string& target, unsigned want = 200) {
    const auto r = api.get(target);
    EXPECT_EQ(r.status, want) << target << ": " << r.body;
    EXPECT_EQ(r.content_type, "application/json");
    return json::parse(r.body);
  }
  static TempDir* dir_;
  static std::string db_;
};
TempDir* ApiTest::dir_ = nullptr;
std::string ApiTest::db_;

double vmin(const std::vector<double>& v) {
  return *std::min_element(v.begin(), v.end());
}
double vmax(const std::vector<double>& v) {
  return *std::max_element(v.begin(), v.end());
}

}  // namespace

TEST_F(ApiTest, RunsAndRunShapes) {
  serve::Api api(db_);
  const auto runs = get(api, "/api/runs");
  ASSERT_EQ(runs["runs"].size(), 1U);
  EXPECT_EQ(runs["runs"][0]["run_id"], 1);
  EXPECT_EQ(runs["runs"][0]["status"], "completed");
  EXPECT_FALSE(runs["runs"][0].contains("plan_text"));
  const auto one = get(api, "/api/runs/1");
  for (const char* k : {"run", "filters", "counters", "segments", "events", "logical_run"})
    EXPECT_TRUE(one.contains(k)) << k;
  EXPECT_EQ(one["logical_run"]["root"], 1);  // no resumption: a logical run of its own
  EXPECT_EQ(one["logical_run"]["runs"].size(), 1U);
  // Every time with its device time (the segment marks: sample index / 100 Hz, no gap).
  const auto& g = one["segments"][1];
  EXPECT_NEAR(g["dwell_start_device_s"].get<double>(), g["dwell_start_index"].get<double>() / 100.0,
              1e-9);
  EXPECT_TRUE(one["events"].back().contains("device_t_s"));
  EXPECT_TRUE(one["run"].contains("plan_text"));
  EXPECT_GT(one["counters"]["samples"].get<int>(), 1000);
  EXPECT_FALSE(one["segments"].empty());
  EXPECT_TRUE(one["segments"][0].contains("dwell_start_index"));
  EXPECT_FALSE(one["filters"].empty());
  // What each filter is, for the report page (the registry's filter_description).
  for (const auto& f : one["filters"]) {
    ASSERT_TRUE(f.contains("description")) << f;
    EXPECT_GT(f["description"].get<std::string>().size(), 40U);
  }
}

TEST_F(ApiTest, SamplesFullResolutionWhenTheyFit) {
  serve::Api api(db_);
  store::RunStore s(db_, store::RunStore::Open::existing);
  const auto all = s.samples(1);
  const auto j = get(api, "/api/runs/1/samples?max_points=100000");
  EXPECT_EQ(j["bucket_samples"], 1);
  EXPECT_FALSE(j["decimated"].get<bool>());
  ASSERT_EQ(j["points"].get<std::size_t>(), all.size());
  ASSERT_EQ(j["t_s"].size(), all.size());
  // Device time beside the host's: since the first sample, on the gyro's clock.
  ASSERT_EQ(j["device_t_s"].size(), all.size());
  for (std::size_t i = 0; i < all.size(); i += 997) {
    EXPECT_DOUBLE_EQ(j["t_s"][i].get<double>(), static_cast<double>(all.t_ns[i]) / 1e9);
    EXPECT_NEAR(j["device_t_s"][i].get<double>(),
                static_cast<double>(all.device_t_ns[i] - all.device_t_ns[0]) * 1e-9, 1e-12);
    EXPECT_DOUBLE_EQ(j["raw"]["min"][i].get<double>(), all.rate_dps[i]);
    EXPECT_DOUBLE_EQ(j["raw"]["max"][i].get<double>(), all.rate_dps[i]);
  }
}

TEST_F(ApiTest, DecimationRespectsMaxPointsAndKeepsEveryBucketsMinMax) {
  serve::Api api(db_);
  store::RunStore s(db_, store::RunStore::Open::existing);
  const auto all = s.samples(1);
  const auto label = s.filters(1).at(0).filter;
  const auto fall = s.filtered(1, label, {});
  for (const int mp : {2, 7, 50, 333, 2000}) {
    const auto j = get(api, "/api/runs/1/samples?max_points=" + std::to_string(mp));
    const auto n = j["points"].get<std::size_t>();
    EXPECT_LE(n, static_cast<std::size_t>(mp));
    EXPECT_GE(n, static_cast<std::size_t>(mp) / 2) << "decimation should use the budget";
    const auto w = j["bucket_samples"].get<std::size_t>();
    EXPECT_EQ(j["decimated"].get<bool>(), w > 1);
    ASSERT_EQ(j["raw"]["min"].size(), n);
    ASSERT_EQ(j["filters"][label]["max"].size(), n);
    // Brute force: each bucket's min/max over its samples equals what the API says.
    for (std::size_t b = 0; b < n; ++b) {
      const std::size_t lo = b * w, hi = std::min(all.size(), lo + w);
      const std::vector<double> v(all.rate_dps.begin() + lo, all.rate_dps.begin() + hi);
      ASSERT_DOUBLE_EQ(j["raw"]["min"][b].get<double>(), vmin(v)) << "mp " << mp << " b " << b;
      ASSERT_DOUBLE_EQ(j["raw"]["max"][b].get<double>(), vmax(v)) << "mp " << mp << " b " << b;
      ASSERT_DOUBLE_EQ(j["t_s"][b].get<double>(), static_cast<double>(all.t_ns[lo]) / 1e9);
      const std::vector<double> fv(fall.value.begin() + lo, fall.value.begin() + hi);
      ASSERT_DOUBLE_EQ(j["filters"][label]["min"][b].get<double>(), vmin(fv));
      ASSERT_DOUBLE_EQ(j["filters"][label]["max"][b].get<double>(), vmax(fv));
    }
    // The envelope keeps the run's extremes at any decimation.
    EXPECT_DOUBLE_EQ(vmin(j["raw"]["min"].get<std::vector<double>>()), vmin(all.rate_dps));
    EXPECT_DOUBLE_EQ(vmax(j["raw"]["max"].get<std::vector<double>>()), vmax(all.rate_dps));
  }
}

TEST_F(ApiTest, TimeRangeSelectsSamplesInsideIt) {
  serve::Api api(db_);
  store::RunStore s(db_, store::RunStore::Open::existing);
  const auto all = s.samples(1);
  const auto j = get(api, "/api/runs/1/samples?from=10&to=20.5&max_points=100000");
  const auto first = j["first_index"].get<std::int64_t>(),
             last = j["last_index"].get<std::int64_t>();
  EXPECT_GE(all.t_ns[first], 10'000'000'000);
  EXPECT_LT(all.t_ns[first - 1], 10'000'000'000);
  EXPECT_LE(all.t_ns[last], 20'500'000'000);
  EXPECT_GT(all.t_ns[last + 1], 20'500'000'000);
  EXPECT_EQ(j["points"].get<std::int64_t>(), last - first + 1);
  for (const auto& t : j["t_s"]) {
    EXPECT_GE(t.get<double>(), 10.0);
    EXPECT_LE(t.get<double>(), 20.5);
  }
  // Past the end: an empty, well-formed answer.
  const auto e = get(api, "/api/runs/1/samples?from=1e6");
  EXPECT_EQ(e["points"], 0);
  EXPECT_TRUE(e["t_s"].empty());
}

// Issue 14: times beyond the int64 nanosecond range are past every sample (not an out-of-range
// conversion that selected nothing or everything), a negative `to` is refused like a negative
// `from`, a time that underflows a double is 0, and each error names its parameter.
TEST_F(ApiTest, SampleTimesAreReadAsNumbersOfTheWholeRange) {
  serve::Api api(db_);
  const auto all = get(api, "/api/runs/1/samples");
  const auto n = all["points"].get<std::int64_t>();
  ASSERT_GT(n, 1000);
  for (const char* to : {"9.3e9", "1e19", "1e300", "1.7976931348623157e308"}) {
    const auto j = get(api, std::string("/api/runs/1/samples?to=") + to);
    EXPECT_EQ(j["points"], n) << "to=" << to;
    EXPECT_EQ(j["first_index"], all["first_index"]) << "to=" << to;
    EXPECT_EQ(j["last_index"], all["last_index"]) << "to=" << to;
  }
  for (const char* from : {"9.3e9", "1e19", "1e300"}) {
    const auto j = get(api, std::string("/api/runs/1/samples?from=") + from);
    EXPECT_EQ(j["points"], 0) << "from=" << from;
  }
  const auto zero = get(api, "/api/runs/1/samples?from=0");
  for (const char* tiny : {"1e-400", "-0", "0e-999"}) {
    const auto j = get(api, std::string("/api/runs/1/samples?from=") + tiny);
    EXPECT_EQ(j["first_index"], zero["first_index"]) << "from=" << tiny;
    EXPECT_EQ(j["points"], n) << "from=" << tiny;
  }
  const std::pair<const char*, const char*> bad[] = {
      {"to=-1", "to"},          {"to=-1e-3", "to"},        {"from=-5", "from"},
      {"from=1e400", "from"},   {"to=-1e400", "to"},       {"to=nan", "to"},
      {"from=5&to=2", "to"},    {"max_points=1", "max_points"},
  };
  for (const auto& [query, param] : bad) {
    const auto j = get(api, std::string("/api/runs/1/samples?") + query, 400);
    EXPECT_EQ(j["parameter"], param) << query;
    EXPECT_NE(j["error"].get<std::string>().find(param), std::string::npos) << query << ": " << j;
  }
  EXPECT_NE(get(api, "/api/runs/1/samples?from=1e400", 400)["error"].get<std::string>().find(
                "beyond the range of a double"),
            std::string::npos);
}

// '+' is a space only in a form-encoded query, never in a path (RFC 3986).
TEST_F(ApiTest, PlusIsASpaceOnlyInTheQuery) {
  EXPECT_EQ(serve::percent_decode("/a+b%20c"), "/a+b c");
  EXPECT_EQ(serve::percent_decode("a+b%20c", true), "a b c");
  serve::Api api(db_);
  const auto j = get(api, "/api/runs/+1", 400);
  EXPECT_NE(j["error"].get<std::string>().find("'+1'"), std::string::npos) << j;
  // In the query, '+' still decodes: "1+" is "1 ", which is not a number.
  EXPECT_NE(get(api, "/api/runs/1/samples?from=1+", 400)["error"].get<std::string>().find("'1 '"),
            std::string::npos);
}

TEST_F(ApiTest, BadRequestsGetJsonErrors) {
  serve::Api api(db_);
  const std::pair<const char*, unsigned> cases[] = {
      {"/api/runs/999", 404},
      {"/api/runs/999/samples", 404},
      {"/api/runs/abc", 400},
      {"/api/runs/0", 400},
      {"/api/runs/-1", 400},
      {"/api/runs/1x", 400},
      {"/api/runs/99999999999999999999999", 400},
      {"/api/runs/1/samples?from=-1", 400},
      {"/api/runs/1/samples?from=5&to=2", 400},
      {"/api/runs/1/samples?from=abc", 400},
      {"/api/runs/1/samples?from=nan", 400},
      {"/api/runs/1/samples?to=inf", 400},
      {"/api/runs/1/samples?max_points=1", 400},
      {"/api/runs/1/samples?max_points=100001", 400},
      {"/api/runs/1/samples?max_points=1.5", 400},
      {"/api/runs/1/samples?max_points=10&max_points=20", 400},
      {"/api/runs/1/samples?bogus=1", 400},
      {"/api/runs/1/samples?from=%zz", 400},
      {"/api/runs?x=1", 400},
      {"/api/runs/1/nothing", 404},
      {"/api/nothing", 404},
      {"/api/runs/1/../../../etc/passwd", 400},
      {"/api/%2e%2e/%2e%2e/etc/passwd", 400},
      {"/api/runs/%2E%2E", 400},
      {"/api/runs/1%2f..%2f..", 400},
      {"/api/runs/1/samples%00", 400},
      {"/api//runs", 400},
      {"/api/runs/.\\..\\", 400},
  };
  for (const auto& [target, status] : cases) {
    const auto j = get(api, target, status);
    EXPECT_TRUE(j.contains("error")) << target;
    EXPECT_EQ(j["status"], status) << target;
  }
}

// Regression (fuzz_http_request): a path or query that is not UTF-8 is echoed in the error; the
// JSON dump threw out of Api::get, which promises never to throw.
TEST_F(ApiTest, NonUtf8PathsAndQueriesAreJsonErrorsNotExceptions) {
  serve::Api api(db_);
  const std::pair<std::string, unsigned> cases[] = {
      {"/api/runs/1/samfel\xff\xff\xff\xff&to=10&mnts=50", 404},
      {"/api/runs/1/samples?from=\xff", 400},
      {"/api/runs/1/samples?\xc3=1", 400},
      {"/api/\xfe\xff", 404},
  };
  for (const auto& [target, status] : cases) {
    serve::Response r;
    ASSERT_NO_THROW(r = api.get(target)) << target;
    EXPECT_EQ(r.status, status) << target << ": " << r.body;
    const auto j = json::parse(r.body);
    EXPECT_EQ(j["status"], status);
  }
}

TEST_F(ApiTest, MissingDatabaseIs503NotCreated) {
  TempDir d;
  serve::Api api(d.file("none.db"));
  const auto j = get(api, "/api/runs", 503);
  EXPECT_TRUE(j.contains("error"));
  EXPECT_FALSE(std::filesystem::exists(d.file("none.db")));
}

TEST_F(ApiTest, SamplesCsvStreamsEveryRow) {
  serve::Api api(db_);
  store::RunStore s(db_, store::RunStore::Open::existing);
  const auto n = s.samples(1).size();
  const auto r = api.get("/api/runs/1/samples.csv");
  ASSERT_EQ(r.status, 200U);
  ASSERT_TRUE(r.next_chunk);
  EXPECT_NE(r.content_disposition.find("run-1-samples.csv"), std::string::npos);
  std::string all;
  int pieces = 0;
  while (auto piece = r.next_chunk()) {
    all += *piece;
    ++pieces;
  }
  EXPECT_GT(pieces, 1);
  EXPECT_EQ(static_cast<std::size_t>(std::count(all.begin(), all.end(), '\n')), n + 1);
  EXPECT_EQ(all.rfind("sample_index,t_s,rate_dps,temperature_c,valid,suspect,", 0), 0U)
      << all.substr(0, 80);
}

TEST_F(ApiTest, AnalysisEndpointsServeTheRunAnalysisOrSayItIsMissing) {
  serve::Api api(db_);
  for (const char* what : {"allan", "segments", "calibration"}) {
    const auto r = api.get(std::string("/api/runs/1/") + what);
    const auto j = json::parse(r.body);
    if (r.status == 501) {
      ADD_FAILURE() << "built without the run analysis: " << j.dump();
      continue;
    }
    EXPECT_EQ(r.status, 200U) << what << ": " << r.body;
  }
  const auto a = json::parse(api.get("/api/runs/1/allan").body);
  if (a.contains("tau")) {
    EXPECT_EQ(a["tau"].size(), a["adev"].size());
    EXPECT_EQ(a["adev_lo"].size(), a["adev"].size());
    EXPECT_TRUE(a.contains("lines"));
  }
}
