// `fogrig plan check` (text and --json) on every shipped plan, every plan the tests parse and a
// set of plans covering each diagnostic of the loader, compared byte for byte with outputs
// recorded from the loader as it was before it was split into parts (issue 18): the refactor,
// and any later change, must keep every message, its FILE:LINE:COLUMN, the order of the
// diagnostics, the expanded steps and the JSON exactly. tests/rig/plan_golden/README.md says
// what the folders hold and how a deliberate change of the output is recorded.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <ostream>
#include <string>
#include <system_error>
#include <utility>
#include <vector>

#include "process.hpp"

using fogrig::test::bin;
using fogrig::test::run;

namespace fs = std::filesystem;

namespace {

const std::string kSource = FOGRIG_SOURCE_DIR;
const std::string kGolden = kSource + "/tests/rig/plan_golden";

// A missing folder lists nothing here (test discovery must not abort); PlanGoldenSet fails then.
std::vector<std::string> plans_in(const std::string& dir) {
  std::vector<std::string> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.is_regular_file() && e.path().extension() == ".toml") out.push_back(e.path().string());
  std::sort(out.begin(), out.end());
  return out;
}

// The source tree's location differs between checkouts: it is written as $SRC.
std::string portable(std::string text) {
  for (std::size_t at = 0; (at = text.find(kSource, at)) != std::string::npos;)
    text.replace(at, kSource.size(), "$SRC");
  return text;
}

std::string transcript(const std::string& plan, bool json) {
  std::vector<std::string> argv{bin("fogrig"), "plan", "check", plan};
  if (json) argv.emplace_back("--json");
  const auto r = run(argv);
  return portable("exit: " + std::to_string(r.exit_code) + "\n--- stdout\n" + r.out +
                  "--- stderr\n" + r.err);
}

struct GoldenPlan {
  std::string group;  // experiments, from_tests, plans: the folder of expected/ it is recorded in
  std::string path;
};

const std::vector<std::pair<std::string, std::string>>& groups() {
  static const std::vector<std::pair<std::string, std::string>> g{
      {"experiments", kSource + "/experiments"},  // every shipped plan
      {"from_tests", kGolden + "/from_tests"},    // every plan the other tests parse
      {"plans", kGolden + "/plans"},              // every diagnostic of the loader
  };
  return g;
}

std::vector<GoldenPlan> all_plans() {
  std::vector<GoldenPlan> out;
  for (const auto& [group, dir] : groups())
    for (auto& p : plans_in(dir)) out.push_back({group, std::move(p)});
  return out;
}

std::string expected_file(const GoldenPlan& p, bool json) {
  return kGolden + "/expected/" + p.group + "/" + fs::path(p.path).stem().string() +
         (json ? ".json.txt" : ".txt");
}

// gtest names a failing parameter by this, not by its bytes.
void PrintTo(const GoldenPlan& p, std::ostream* os) { *os << p.path; }

class PlanGolden : public ::testing::TestWithParam<GoldenPlan> {};

// With FOGRIG_GOLDEN_UPDATE=1 the outputs are recorded instead (and the test fails, so that an
// update is never mistaken for a pass).
TEST_P(PlanGolden, CheckOutputIsUnchanged) {
  const auto& p = GetParam();
  const bool update = std::getenv("FOGRIG_GOLDEN_UPDATE") != nullptr;
  for (const bool json : {false, true}) {
    const std::string file = expected_file(p, json);
    const std::string got = transcript(p.path, json);
    if (update) {
      fs::create_directories(fs::path(file).parent_path());
      fogrig::test::write_file(file, got);
      ADD_FAILURE() << "recorded " << file;
      continue;
    }
    ASSERT_TRUE(fs::exists(file)) << "no recorded output for " << p.path << " (" << file << ")";
    EXPECT_EQ(got, fogrig::test::read_file(file)) << p.path << (json ? " --json" : "");
  }
}

std::string test_name(const ::testing::TestParamInfo<GoldenPlan>& info) {
  std::string n = info.param.group + "_" + fs::path(info.param.path).stem().string();
  for (char& c : n)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return n;
}

INSTANTIATE_TEST_SUITE_P(Plans, PlanGolden, ::testing::ValuesIn(all_plans()), test_name);

}  // namespace

// Every folder holds the plans it should (a moved folder must not leave the test checking
// nothing), and every recorded output belongs to a plan that is still checked.
TEST(PlanGoldenSet, EveryPlanIsCheckedAndEveryRecordingHasItsPlan) {
  std::vector<std::string> wanted;
  for (const auto& p : all_plans()) {
    wanted.push_back(expected_file(p, false));
    wanted.push_back(expected_file(p, true));
  }
  EXPECT_GE(plans_in(kSource + "/experiments").size(), 7u);
  EXPECT_GE(plans_in(kGolden + "/from_tests").size(), 49u);
  EXPECT_GE(plans_in(kGolden + "/plans").size(), 60u);
  for (const auto& [group, dir] : groups()) {
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(kGolden + "/expected/" + group, ec))
      EXPECT_NE(std::find(wanted.begin(), wanted.end(), e.path().string()), wanted.end())
          << "recorded output without a plan: " << e.path();
  }
}
