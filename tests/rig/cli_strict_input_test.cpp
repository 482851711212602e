// Issue 14, "Inputs": what the commands read is checked before it is used. Documents (plans,
// profiles, data files) are regular files under a size cap: a FIFO is refused at once instead
// of hanging, /dev/zero instead of filling the memory. Numeric options refuse NaN, infinities
// and values beyond what they convert to, with the option and the value named. Analyses of
// finite samples near the double range print numbers or refuse, never nan. An export that fails
// half-way (a corrupt database) leaves nothing behind.
#include <SQLiteCpp/Database.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "process.hpp"

using fogrig::test::bin;
using fogrig::test::run;
using fogrig::test::TempDir;
using namespace std::chrono_literals;

namespace {

std::string plan(const std::string& name) {
  return std::string(FOGRIG_SOURCE_DIR) + "/experiments/" + name;
}

std::vector<std::string> listing(const std::string& dir) {
  std::vector<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

fogrig::test::RunResult fogrig_cmd(std::vector<std::string> args) {
  args.insert(args.begin(), bin("fogrig"));
  return run(args, 30s);  // a command that hangs is killed (exit -1): the check fails
}

std::string joined(const std::vector<std::string>& args) {
  std::string s;
  for (const auto& a : args) s += " " + a;
  return s;
}

}  // namespace

TEST(CliStrictInput, DocumentsAreRegularFilesOfBoundedSize) {
  TempDir dir;
  const auto fifo = dir.file("pipe");
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  // A plan 1 byte over the 16 MiB cap (sparse: no disk used).
  const auto huge = dir.file("huge.toml");
  { std::ofstream(huge) << "name = \"x\"\n"; }
  std::filesystem::resize_file(huge, (std::uintmax_t{16} << 20) + 1);
  fogrig::test::write_file(dir.file("rate.csv"), "t,rate\n0,1\n0.1,2\n0.2,1\n0.3,2\n");
  struct Case {
    std::vector<std::string> args;
    int exit_code;
    std::string says;  // the message must contain this (it names the file and why)
  };
  const std::vector<Case> cases{
      {{"plan", "check", fifo}, 2, "pipe': not a regular file (a FIFO)"},
      {{"plan", "check", "/dev/zero"}, 2, "'/dev/zero': not a regular file (a character device)"},
      {{"plan", "check", dir.path()}, 2, "not a regular file (a directory)"},
      {{"plan", "check", huge}, 2, "16777217 bytes, more than the 16 MiB such a file may have"},
      {{"run", fifo, "--db", dir.file("x.db")}, 2, "not a regular file (a FIFO)"},
      {{"allan", fifo, "--fs", "10"}, 2, "not a regular file (a FIFO)"},
      {{"allan", "/dev/zero", "--fs", "10"}, 2, "not a regular file (a character device)"},
      {{"calibrate", fifo}, 2, "not a regular file (a FIFO)"},
      {{"filter", fifo, "--filters", "ckf"}, 2, "not a regular file (a FIFO)"},
      {{"filter", "/dev/zero", "--filters", "ckf"}, 2, "not a regular file"},
  };
  const auto before = listing(dir.path());
  for (const auto& c : cases) {
    const auto r = fogrig_cmd(c.args);
    EXPECT_EQ(r.exit_code, c.exit_code) << "fogrig" << joined(c.args) << "\n" << r.err;
    EXPECT_NE(r.err.find(c.says), std::string::npos)
        << "fogrig" << joined(c.args) << ": the message does not say '" << c.says << "':\n"
        << r.err;
  }
  EXPECT_EQ(listing(dir.path()), before) << "a refused command wrote something";

  // A device profile is read the same way: a plan naming /dev/zero (which reached 17.9 GB of
  // memory) or a FIFO is invalid (exit 1), the diagnostic at the profile key says why.
  for (const std::string& profile : {std::string("/dev/zero"), fifo}) {
    std::string text = fogrig::test::read_file(plan("demo.toml"));
    const std::string lab = "\"benches/lab.toml\"";
    ASSERT_NE(text.find(lab), std::string::npos);
    text.replace(text.find(lab), lab.size(), "\"" + profile + "\"");
    const auto p = dir.file("with-profile.toml");
    fogrig::test::write_file(p, text);
    const auto r = fogrig_cmd({"plan", "check", p, "--quiet"});
    EXPECT_EQ(r.exit_code, 1) << profile << ": " << r.err;
    EXPECT_NE(r.err.find("cannot read the device profile '" + profile + "': not a regular file"),
              std::string::npos)
        << r.err;
    std::filesystem::remove(p);
  }
}

TEST(CliStrictInput, NumericOptionsRefuseNanInfinityAndOverflow) {
  TempDir dir;
  const auto csv = dir.file("rate.csv");
  fogrig::test::write_file(csv, "t,rate\n0,1\n0.1,2\n0.2,1\n0.3,2\n0.4,1\n0.5,2\n0.6,1\n");
  const auto cap = dir.file("cap.bin");
  fogrig::test::write_file(cap, std::string(360, '\0'));
  const auto db = dir.file("runs.db");
  ASSERT_EQ(run({bin("fogrig-make-run"), "--db", db, "--plan", plan("demo.toml"), "--seed", "2"})
                .exit_code,
            0);
  const auto before = listing(dir.path());
  const std::vector<std::string> t{"--tcp", "127.0.0.1:1"};  // never reached: refused first
  struct Case {
    std::vector<std::string> args;
    std::string option;
  };
  std::vector<Case> cases{
      {{"decode", cap, "--rate-hz", "nan"}, "--rate-hz"},
      {{"decode", cap, "--rate-hz", "inf"}, "--rate-hz"},
      {{"allan", csv, "--fs", "nan"}, "--fs"},
      {{"allan", csv, "--fs", "-nan"}, "--fs"},
      {{"allan", csv, "--fs", "inf"}, "--fs"},
      {{"allan", csv, "--fs", "1e400"}, "--fs"},
      {{"allan", csv, "--confidence", "nan"}, "--confidence"},
      {{"filter", csv, "--filters", "ckf", "--fs", "nan"}, "--fs"},
      {{"calibrate", csv, "--settle", "nan"}, "--settle"},
      {{"calibrate", csv, "--settle", "1e300"}, "--settle"},
      {{"calibrate", csv, "--latitude", "nan"}, "--latitude"},
      {{"calibrate", csv, "--full-scale", "inf"}, "--full-scale"},
      {{"calibrate", csv, "--stability-tau", "nan"}, "--stability-tau"},
      {{"replicate", "--sigma", "nan"}, "--sigma"},
      {{"replicate", "--sigma", "1e300"}, "--sigma"},  // printed inf RMSE (squares overflow)
      {{"replicate", "--static-sigma", "1e200"}, "--static-sigma"},
      {{"replicate", "--static-hours", "nan"}, "--static-hours"},
      {{"replicate", "--segment", "nan"}, "--segment"},
      {{"replicate", "--accel", "1e999"}, "--accel"},
      {{"segments", "1", "--db", db, "--guard", "nan"}, "--guard"},
      {{"segments", "1", "--db", db, "--pre", "1e300"}, "--pre"},
      {{"segments", "1", "--db", db, "--startup", "-inf"}, "--startup"},
      {{"run", plan("demo.toml"), "--db", dir.file("new.db"), "--speed", "nan"}, "--speed"},
      {{"run", plan("demo.toml"), "--db", dir.file("new.db"), "--speed", "1e300"}, "--speed"},
      {{"gyro", "stream", "--port", "/dev/null", "--seconds", "1e300"}, "--seconds"},
      {{"gyro", "stream", "--port", "/dev/null", "--seconds", "nan"}, "--seconds"},
      {{"gyro", "stream", "--port", "/dev/null", "--stall-ms", "nan"}, "--stall-ms"},
      {{"gyro", "stream", "--port", "/dev/null", "--rate-hz", "nan"}, "--rate-hz"},
      {{"gyro", "stream", "--port", "/dev/null", "--speed", "1e-300"}, "--speed"},
      {{"gyro", "stream", "--port", "/dev/null", "--speed", "nan"}, "--speed"},
      {{"replicate", "--hint-error", "nan"}, "--hint-error"},
      {{"table", "stop", "--wait", "--wait-s", "1e300", "--tcp", "127.0.0.1:1"}, "--wait-s"},
  };
  const std::vector<Case> table{
      {{"table", "rate", "--axis", "1", "nan"}, "RATE"},
      {{"table", "rate", "--axis", "1", "1e39"}, "RATE"},
      {{"table", "rate", "--axis", "1", "10", "--accel", "nan"}, "--accel"},
      {{"table", "rate", "--axis", "1", "10", "--accel", "-5"}, "--accel"},
      {{"table", "rate", "--axis", "1", "10", "--wait", "--wait-s", "1e300"}, "--wait-s"},
      {{"table", "move", "--axis", "1", "nan"}, "DEG"},
      {{"table", "move", "--axis", "1", "10", "--slew", "inf"}, "--slew"},
      {{"table", "move", "--axis", "1", "10", "--wait", "--wait-s", "nan"}, "--wait-s"},
  };
  for (auto c : table) {
    c.args.insert(c.args.end(), t.begin(), t.end());
    cases.push_back(c);
  }
  for (const auto& c : cases) {
    const auto r = fogrig_cmd(c.args);
    EXPECT_EQ(r.exit_code, 2) << "fogrig" << joined(c.args) << "\n" << r.out << r.err;
    EXPECT_NE(r.err.find(c.option), std::string::npos)
        << "fogrig" << joined(c.args) << ": the message does not name " << c.option << ":\n"
        << r.err;
    EXPECT_EQ(r.out.find("nan"), std::string::npos) << "fogrig" << joined(c.args) << "\n" << r.out;
  }
  EXPECT_EQ(listing(dir.path()), before) << "a refused command wrote something";
  // Values that are fine stay fine: a leading '+', an exponent, and an underflow (1e-400 s is
  // 0 s) are numbers.
  auto r = fogrig_cmd({"allan", csv, "--fs", "+1e1"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  r = fogrig_cmd({"segments", "1", "--db", db, "--guard", "1e-400", "--pre", "0"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
}

TEST(CliStrictInput, TauSetsBeyondAnyIntegerAreRefusedWithoutOverflow) {
  TempDir dir;
  const auto csv = dir.file("rate.csv");
  fogrig::test::write_file(csv, "t,rate\n0,1\n0.1,2\n0.2,1\n0.3,3\n0.4,2\n0.5,1\n0.6,2\n0.7,3\n");
  // 1e300 s at 10 Hz: 1e301 samples. It used to print -9223372036854775808 (an out-of-range
  // double to integer conversion, undefined behaviour).
  for (const std::string tau : {"1e300", "1e308", "1e19"}) {
    const auto r = fogrig_cmd({"allan", csv, "--taus", tau});
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_EQ(r.err.find("-9223372036854775808"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("tau " + tau + " s needs"), std::string::npos) << r.err;
  }
  const auto r = fogrig_cmd({"allan", csv, "--taus", "1e300"});
  EXPECT_NE(r.err.find("needs 1e+301 samples per cluster; at most 3 fit in 8 samples"),
            std::string::npos)
      << r.err;
}

TEST(CliStrictInput, AllanOfSamplesNearTheDoubleRangeIsNumbersOrARefusalNeverNan) {
  TempDir dir;
  // The same record at 1 and at 2^1000 (about 1e301): the deviations scale exactly.
  const std::vector<double> x{1, -1, 1.5, 1, -1.7, 1, 1, -0.5, 0.25, 1.25, -1, 0.5, 1.5, -1.5,
                              0.75, 1, -1, 0.5, 1, -0.25, 1.5, 0.5, -1, 1};
  std::string small = "rate\n", big = "rate\n", edge = "rate\n";
  char buf[64];
  for (const double v : x) {
    std::snprintf(buf, sizeof buf, "%.17g\n", v);
    small += buf;
    std::snprintf(buf, sizeof buf, "%.17g\n", std::ldexp(v, 1000));
    big += buf;
    std::snprintf(buf, sizeof buf, "%.17g\n", v * 1e308);
    edge += buf;
  }
  fogrig::test::write_file(dir.file("small.csv"), small);
  fogrig::test::write_file(dir.file("big.csv"), big);
  fogrig::test::write_file(dir.file("edge.csv"), edge);
  const auto a = fogrig_cmd({"allan", dir.file("small.csv"), "--fs", "1", "--json"});
  const auto b = fogrig_cmd({"allan", dir.file("big.csv"), "--fs", "1", "--json"});
  ASSERT_EQ(a.exit_code, 0) << a.err;
  ASSERT_EQ(b.exit_code, 0) << b.err;
  const auto ja = nlohmann::json::parse(a.out), jb = nlohmann::json::parse(b.out);
  ASSERT_EQ(ja["adev"].size(), jb["adev"].size());
  ASSERT_GT(ja["adev"].size(), 2u);
  for (std::size_t i = 0; i < ja["adev"].size(); ++i) {
    EXPECT_EQ(jb["adev"][i].get<double>(), std::ldexp(ja["adev"][i].get<double>(), 1000)) << i;
    EXPECT_EQ(jb["adev_hi"][i].get<double>(), std::ldexp(ja["adev_hi"][i].get<double>(), 1000));
  }
  // The table output of the large record: numbers, no nan.
  const auto t = fogrig_cmd({"allan", dir.file("big.csv"), "--fs", "1"});
  EXPECT_EQ(t.exit_code, 0) << t.err;
  EXPECT_EQ(t.out.find("nan"), std::string::npos) << t.out;
  EXPECT_EQ(t.out.find("inf"), std::string::npos) << t.out;
  // Up to 1.7e308: the deviation's upper bound no longer fits a double. Refused, by name.
  const auto e = fogrig_cmd({"allan", dir.file("edge.csv"), "--fs", "1"});
  EXPECT_EQ(e.exit_code, 2) << e.out;
  EXPECT_EQ(e.out.find("nan"), std::string::npos) << e.out;
  EXPECT_NE(e.err.find("beyond the range of a double"), std::string::npos) << e.err;
  EXPECT_NE(e.err.find("edge.csv"), std::string::npos) << e.err;
}

TEST(CliStrictInput, CalibrationOfRatesNearTheDoubleRangeIsARefusalNeverNan) {
  TempDir dir;
  for (const double scale : {1e306, 1.7e308 / 40.0, 1e200}) {
    std::string text = "t,rate,commanded\n";
    char line[128];
    int i = 0;
    for (const double cmd : {0.0, 10.0, -10.0, 20.0, -20.0, 40.0}) {
      for (int k = 0; k < 50; ++k, ++i) {
        std::snprintf(line, sizeof line, "%.17g,%.17g,%g\n", i * 0.1,
                      (cmd + (k % 2 ? 1e-3 : -1e-3)) * scale, cmd);
        text += line;
      }
    }
    fogrig::test::write_file(dir.file("big.csv"), text);
    const auto r = fogrig_cmd({"calibrate", dir.file("big.csv"), "--settle", "0"});
    EXPECT_EQ(r.out.find("nan"), std::string::npos) << scale << "\n" << r.out;
    EXPECT_EQ(r.out.find("inf"), std::string::npos) << scale << "\n" << r.out;
    if (r.exit_code != 0) {
      EXPECT_NE(r.err.find("beyond the range of a double"), std::string::npos)
          << scale << ": " << r.err;
    }
  }
}

TEST(CliStrictInput, CsvNumbersBeyondADoubleAreRefusedAndUnderflowIsZero) {
  TempDir dir;
  fogrig::test::write_file(dir.file("over.csv"), "t,rate\n0,1\n0.1,1e400\n0.2,1\n");
  auto r = fogrig_cmd({"allan", dir.file("over.csv")});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("over.csv:3: field 'rate': '1e400' is beyond the range of a double"),
            std::string::npos)
      << r.err;
  r = fogrig_cmd({"filter", dir.file("over.csv"), "--filters", "ckf"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("over.csv:3: column 'rate': beyond the range of a double (+-1.8e308): "
                      "'1e400'"),
            std::string::npos)
      << r.err;
  // 1e-400 deg/s is 0 deg/s: a number, read as its rounding.
  std::string text = "t,rate\n";
  for (int i = 0; i < 40; ++i)
    text += std::to_string(i * 0.1) + "," + (i % 2 ? "1e-400" : "1") + "\n";
  fogrig::test::write_file(dir.file("under.csv"), text);
  r = fogrig_cmd({"allan", dir.file("under.csv"), "--json"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  // A t column that spans beyond a double has no sample rate.
  fogrig::test::write_file(dir.file("span.csv"), "t,rate\n-1.7e308,1\n0,2\n1.7e308,1\n");
  r = fogrig_cmd({"allan", dir.file("span.csv")});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("beyond the range of a double"), std::string::npos) << r.err;
  r = fogrig_cmd({"filter", dir.file("span.csv"), "--filters", "ckf"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("give --fs"), std::string::npos) << r.err;
}

namespace {

// Overwrites the b-tree pages of the samples table with garbage, leaving the other tables
// readable: `fogrig export` then fails half-way through (after runs.csv and its neighbours).
void corrupt_samples(const std::string& db) {
  std::int64_t page_size = 0, root = 0, pages = 0;
  {
    SQLite::Database d(db, SQLite::OPEN_READONLY);
    page_size = d.execAndGet("PRAGMA page_size").getInt64();
    pages = d.execAndGet("PRAGMA page_count").getInt64();
    root = d.execAndGet("SELECT rootpage FROM sqlite_schema WHERE name = 'samples'").getInt64();
  }
  ASSERT_GT(root, 1);
  std::fstream f(db, std::ios::in | std::ios::out | std::ios::binary);
  const std::string junk(static_cast<std::size_t>(page_size), '\xA5');
  f.seekp((root - 1) * page_size);  // the table's root page: every read of it fails
  f.write(junk.data(), static_cast<std::streamsize>(junk.size()));
  ASSERT_TRUE(f.good());
  (void)pages;
}

}  // namespace

TEST(CliStrictInput, ExportOfACorruptDatabaseLeavesNothing) {
  TempDir dir;
  const auto db = dir.file("runs.db");
  ASSERT_EQ(run({bin("fogrig-make-run"), "--db", db, "--plan", plan("demo.toml"), "--seed", "2"})
                .exit_code,
            0);
  corrupt_samples(db);
  // What the export may leave: nothing. (SQLite's own -wal/-shm beside the database, which it
  // keeps when it cannot checkpoint a corrupt file, are not the export's.)
  const auto exported = [&] {
    auto names = listing(dir.path());
    std::erase_if(names, [](const std::string& n) { return n.rfind("runs.db", 0) == 0; });
    return names;
  };
  const auto before = exported();
  // A new folder: not created.
  auto r = fogrig_cmd({"export", "1", "--db", db, "--csv", dir.file("out")});
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("nothing was written"), std::string::npos) << r.err;
  EXPECT_EQ(exported(), before) << "a failed export left files (or a temporary folder)";
  // An existing folder (empty, or with other files): left as it was, with --force too.
  std::filesystem::create_directory(dir.file("existing"));
  fogrig::test::write_file(dir.file("existing/notes.txt"), "mine\n");
  for (const bool force : {false, true}) {
    std::vector<std::string> args{"export", "1", "--db", db, "--csv", dir.file("existing")};
    if (force) args.push_back("--force");
    r = fogrig_cmd(args);
    EXPECT_EQ(r.exit_code, 1) << r.err;
    EXPECT_EQ(listing(dir.file("existing")), std::vector<std::string>{"notes.txt"});
  }
}

TEST(CliStrictInput, ExportIsMovedIntoPlaceWhole) {
  TempDir dir;
  const auto db = dir.file("runs.db");
  ASSERT_EQ(run({bin("fogrig-make-run"), "--db", db, "--plan", plan("demo.toml"), "--seed", "2"})
                .exit_code,
            0);
  // Into a new folder and into an existing one: the nine files (gaps.csv from schema 2), no
  // temporary folder left.
  const std::vector<std::string> files{"analysis_results.csv", "events.csv",
                                       "filtered_samples.csv", "gaps.csv",
                                       "run_filters.csv",      "runs.csv",
                                       "samples.csv",          "segments.csv",
                                       "table_telemetry.csv"};
  auto r = fogrig_cmd({"export", "1", "--db", db, "--csv", dir.file("new/")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(listing(dir.file("new")), files);
  std::filesystem::create_directory(dir.file("old"));
  r = fogrig_cmd({"export", "1", "--db", db, "--csv", dir.file("old")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(listing(dir.file("old")), files);
  // Again without --force: refused, nothing changed; with it: replaced.
  r = fogrig_cmd({"export", "1", "--db", db, "--csv", dir.file("old")});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(listing(dir.file("old")), files);
  r = fogrig_cmd({"export", "1", "--db", db, "--csv", dir.file("old"), "--force"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(listing(dir.file("old")), files);
  const auto top = listing(dir.path());
  EXPECT_EQ(top, (std::vector<std::string>{"new", "old", "runs.db"}));
}
