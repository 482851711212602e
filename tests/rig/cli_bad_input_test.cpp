// Every command given a missing file, a wrong type or an out-of-range value: a clear message on
// stderr naming what is wrong, a non-zero exit, and nothing written (no database, report or
// export created; an existing database unchanged).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <string>
#include <vector>

#include "process.hpp"

using fogrig::test::bin;
using fogrig::test::run;
using fogrig::test::TempDir;

namespace {

struct Case {
  std::vector<std::string> args;  // after "fogrig"
  std::string names;              // a word the message must contain
};

std::string plan(const std::string& name) {
  return std::string(FOGRIG_SOURCE_DIR) + "/experiments/" + name;
}

// The files in `dir` (names), to see that a failed command wrote nothing.
std::vector<std::string> listing(const std::string& dir) {
  std::vector<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

}  // namespace

TEST(CliBadInput, ClearMessageNonZeroExitNothingWritten) {
  TempDir dir;
  const auto nodb = dir.file("none.db");
  const auto db = dir.file("runs.db");
  {
    const auto r =
        run({bin("fogrig-make-run"), "--db", db, "--plan", plan("demo.toml"), "--seed", "2"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  const auto before = listing(dir.path());
  const auto db_size = std::filesystem::file_size(db);
  const auto missing = dir.file("missing.csv");
  const std::vector<Case> cases{
      // missing files
      {{"decode", missing}, "missing.csv"},
      {{"filter", missing, "--filters", "ckf"}, "missing.csv"},
      {{"allan", missing}, "missing.csv"},
      {{"calibrate", missing}, "missing.csv"},
      {{"plan", "check", dir.file("missing.toml")}, "missing.toml"},
      {{"run", dir.file("missing.toml"), "--db", nodb}, "missing.toml"},
      {{"runs", "--db", nodb}, "none.db"},
      {{"show", "1", "--db", nodb}, "none.db"},
      {{"export", "1", "--db", nodb, "--csv", dir.file("out")}, "none.db"},
      {{"segments", "1", "--db", nodb}, "none.db"},
      {{"refilter", "1", "--db", nodb, "--filters", "ckf"}, "none.db"},
      {{"calibrate", "1", "--db", nodb}, "none.db"},
      {{"report", "1", "--db", nodb, "--out", dir.file("r.html")}, "none.db"},
      // unknown runs, wrong types, out-of-range values
      {{"show", "7", "--db", db}, "7"},
      {{"show", "abc", "--db", db}, "abc"},
      {{"segments", "99", "--db", db}, "99"},
      {{"report", "99", "--db", db, "--out", dir.file("r.html")}, "99"},
      {{"export", "99", "--db", db, "--csv", dir.file("out")}, "99"},
      {{"refilter", "1", "--db", db, "--filters", "nosuchfilter"}, "nosuchfilter"},
      {{"allan", "1", "--db", db, "--filter", "nope"}, "nope"},
      {{"run", plan("demo.toml"), "--db", nodb, "--speed", "abc"}, "speed"},
      {{"run", plan("demo.toml"), "--db", nodb, "--speed", "-1"}, "speed"},
      {{"run", plan("demo.toml"), "--db", nodb, "--resume", "x"}, "resume"},
      {{"serve", "--db", db, "--listen", "999.1.1.1:80"}, "999.1.1.1"},
      {{"serve", "--db", db, "--listen", "127.0.0.1:99999"}, "99999"},
      {{"table", "status", "--tcp", "notanaddress"}, "notanaddress"},
      {{"filter", missing, "--filters", "ckf", "--fs", "-5"}, "fs"},
  };
  for (const auto& c : cases) {
    std::vector<std::string> argv{bin("fogrig")};
    argv.insert(argv.end(), c.args.begin(), c.args.end());
    std::string line;
    for (const auto& a : c.args) line += " " + a;
    const auto r = run(argv, std::chrono::seconds(60));
    EXPECT_NE(r.exit_code, 0) << "fogrig" << line;
    EXPECT_GT(r.exit_code, 0) << "fogrig" << line << " (killed, or timed out)";
    EXPECT_NE(r.err.find(c.names), std::string::npos)
        << "fogrig" << line << ": the message does not name '" << c.names << "':\n"
        << r.err;
    EXPECT_EQ(listing(dir.path()), before) << "fogrig" << line << " wrote something";
  }
  EXPECT_EQ(std::filesystem::file_size(db), db_size);
}
