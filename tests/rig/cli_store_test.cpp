// The store commands as a user runs them (runs, show, export, recover), the database read
// without fogrig (python3's sqlite3 module, pandas when installed, the sqlite3 shell), and a
// writer killed with SIGKILL in the middle of a run.
#include <SQLiteCpp/Database.h>
#include <gtest/gtest.h>
#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "process.hpp"
#include "schema_downgrade.hpp"

using fogrig::test::bin;
using fogrig::test::run;
using fogrig::test::TempDir;
using namespace std::chrono_literals;

namespace {

std::string experiment(const std::string& name) {
  return std::string(FOGRIG_SOURCE_DIR) + "/experiments/" + name;
}

// Debian's interpreter and shell (scripts/packages-test.txt), by path: the python3 first on PATH
// may be another one (pyenv, a venv). A missing one fails the test, it does not skip it.
const std::string kPython = "/usr/bin/python3";
const std::string kSqlite3 = "/usr/bin/sqlite3";

// A completed synthetic run of the demo plan in a fresh database.
struct DemoDb {
  TempDir dir;
  std::string db = dir.file("runs.db");
  DemoDb() {
    const auto r = run({bin("fogrig-make-run"), "--db", db, "--plan", experiment("demo.toml"),
                        "--scale-factor", "1.001", "--bias-dps", "0.01", "--gap-at", "20",
                        "--gap-frames", "4", "--seed", "7"});
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.out.find("run=1 samples=6120"), std::string::npos) << r.out;
  }
};

std::string bytes_of(const std::string& path) {
  return std::filesystem::exists(path) ? fogrig::test::read_file(path) : std::string("<none>");
}

// One GET on 127.0.0.1:port; the whole response (the server closes the connection).
std::string http_get(const std::string& port, const std::string& target) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(std::stoi(port)));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  std::string out;
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) {
    const std::string req = "GET " + target + " HTTP/1.1\r\nHost: 127.0.0.1:" + port +
                            "\r\nConnection: close\r\n\r\n";
    (void)!::write(fd, req.data(), req.size());
    char buf[4096];
    for (ssize_t n; (n = ::read(fd, buf, sizeof buf)) > 0;) out.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fd);
  return out;
}

// `fogrig serve --db DB` on a free port: one GET of `target`, then SIGTERM; the response.
std::string serve_once(const TempDir& dir, const std::string& db, const std::string& target) {
  auto serve = fogrig::test::Child::spawn(
      {bin("fogrig"), "serve", "--db", db, "--listen", "127.0.0.1:0"}, dir.file("serve.err"));
  const auto ready = serve.wait_for_line("READY ", 30s);
  if (!ready) return "no READY: " + fogrig::test::read_file(dir.file("serve.err"));
  const auto colon = ready->rfind(':');
  const auto port = ready->substr(colon + 1, ready->find('/', colon) - colon - 1);
  const auto response = http_get(port, target);
  serve.signal(SIGTERM);
  EXPECT_EQ(serve.wait(30s), 0) << fogrig::test::read_file(dir.file("serve.err"));
  return response;
}

std::int64_t count(const std::string& db, const std::string& sql) {
  SQLite::Database d(db, SQLite::OPEN_READONLY);
  return d.execAndGet(sql).getInt64();
}

}  // namespace

TEST(CliStore, RunsListsTheRunsAsTextAndJson) {
  DemoDb d;
  ASSERT_EQ(run({bin("fogrig-make-run"), "--db", d.db, "--status", "aborted", "--reason",
                 "operator stop"})
                .exit_code,
            0);
  const auto r = run({bin("fogrig"), "runs", "--db", d.db});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("RUN  STATUS"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("    1  completed"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("    2  aborted"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("operator stop"), std::string::npos) << r.out;

  const auto j = run({bin("fogrig"), "runs", "--db", d.db, "--json"});
  ASSERT_EQ(j.exit_code, 0);
  const auto a = nlohmann::json::parse(j.out);
  ASSERT_EQ(a.size(), 2u);
  EXPECT_EQ(a[0]["run_id"], 1);
  EXPECT_EQ(a[0]["status"], "completed");
  EXPECT_EQ(a[0]["campaign"], "demo");
  EXPECT_EQ(a[0]["sample_count"], 6120);
  EXPECT_EQ(a[1]["status_reason"], "operator stop");
  const auto c = nlohmann::json::parse(
      run({bin("fogrig"), "runs", "--db", d.db, "--json", "--campaign", "demo"}).out);
  EXPECT_EQ(c.size(), 1u);
}

TEST(CliStore, ShowGivesMetadataCountersSegmentsEvents) {
  DemoDb d;
  const auto r = run({bin("fogrig"), "show", "1", "--db", d.db});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("run 1: completed"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("samples    6120 (missed 4, invalid 0, suspect 2)"), std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("segments (8, 8 complete)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("gap"), std::string::npos) << r.out;

  const auto j =
      nlohmann::json::parse(run({bin("fogrig"), "show", "1", "--db", d.db, "--json"}).out);
  EXPECT_EQ(j["run"]["plan_name"], "demo");
  EXPECT_NE(j["run"]["plan_text"].get<std::string>().find("name = \"demo\""), std::string::npos);
  EXPECT_EQ(j["counters"]["samples"], 6120);
  EXPECT_EQ(j["counters"]["missed_frames"], 4);
  EXPECT_EQ(j["filters"].size(), 4u);
  EXPECT_EQ(j["filters"][0]["filter"], "ckf");
  ASSERT_EQ(j["segments"].size(), 8u);
  EXPECT_EQ(j["segments"][6]["commanded_rate_dps"], -50.0);
  EXPECT_EQ(j["events"][1]["details"]["missed"], 4);
}

// A schema-2 file (no kept counts): `show` counts its rows, `fogrig migrate` brings it to the
// current schema with the counts kept, and `show` then says the same from them.
TEST(CliStore, MigrateKeepsTheCountsShowReads) {
  DemoDb d;
  {
    SQLite::Database db(d.db, SQLite::OPEN_READWRITE);
    fogrig::test::downgrade_to_v2(db);
  }
  const auto before = run({bin("fogrig"), "show", "1", "--db", d.db, "--json"});
  ASSERT_EQ(before.exit_code, 0) << before.err;
  const auto m = run({bin("fogrig"), "migrate", "--db", d.db});
  ASSERT_EQ(m.exit_code, 0) << m.err;
  EXPECT_NE(m.out.find("schema 2 -> 3"), std::string::npos) << m.out;
  SQLite::Database db(d.db, SQLite::OPEN_READONLY);
  EXPECT_EQ(db.execAndGet("SELECT sample_count FROM runs WHERE run_id = 1").getInt64(), 6120);
  EXPECT_EQ(db.execAndGet("SELECT suspect_count FROM runs WHERE run_id = 1").getInt64(), 2);
  EXPECT_GT(db.execAndGet("SELECT telemetry_count FROM runs WHERE run_id = 1").getInt64(), 0);
  const auto after = run({bin("fogrig"), "show", "1", "--db", d.db, "--json"});
  ASSERT_EQ(after.exit_code, 0) << after.err;
  EXPECT_EQ(nlohmann::json::parse(after.out)["counters"],
            nlohmann::json::parse(before.out)["counters"]);
  const auto again = run({bin("fogrig"), "migrate", "--db", d.db});
  EXPECT_EQ(again.exit_code, 0) << again.err;
  EXPECT_NE(again.out.find("up to date"), std::string::npos) << again.out;
  const auto missing = run({bin("fogrig"), "migrate", "--db", d.dir.file("none.db")});
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_NE(missing.err.find("none.db"), std::string::npos) << missing.err;
}

TEST(CliStore, UnknownRunAndMissingDatabaseAreExit2WithAClearMessage) {
  DemoDb d;
  const auto r = run({bin("fogrig"), "show", "42", "--db", d.db});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("no run 42 in '" + d.db + "'"), std::string::npos) << r.err;
  EXPECT_EQ(run({bin("fogrig"), "export", "42", "--db", d.db}).exit_code, 2);
  EXPECT_EQ(run({bin("fogrig"), "show", "one", "--db", d.db}).exit_code, 2);
  for (const char* cmd : {"runs", "recover"}) {
    const auto m = run({bin("fogrig"), cmd, "--db", d.dir.file("absent.db")});
    EXPECT_EQ(m.exit_code, 2) << cmd;
    EXPECT_NE(m.err.find("no run database at '" + d.dir.file("absent.db") + "'"), std::string::npos)
        << m.err;
    EXPECT_FALSE(std::filesystem::exists(d.dir.file("absent.db")));
  }
}

// The readers never create or change a database. `fogrig serve --db empty.db` used to turn the
// empty file into a 917 KB fogrig database; the other readers refused it only after that.
TEST(CliStore, ReadersLeaveAnEmptyFileEmptyWithAClearError) {
  TempDir dir;
  const auto db = dir.file("empty.db");
  fogrig::test::write_file(db, "");
  for (const char* cmd : {"runs", "recover"}) {
    const auto r = run({bin("fogrig"), cmd, "--db", db});
    EXPECT_EQ(r.exit_code, 2) << cmd;
    EXPECT_NE(r.err.find("is an empty file, not a fogrig run database"), std::string::npos)
        << cmd << ": " << r.err;
  }
  const auto show = run({bin("fogrig"), "show", "1", "--db", db});
  EXPECT_EQ(show.exit_code, 2);
  const auto response = serve_once(dir, db, "/api/runs");
  EXPECT_NE(response.find(" 503 "), std::string::npos) << response;
  EXPECT_NE(response.find("empty file"), std::string::npos) << response;
  EXPECT_EQ(std::filesystem::file_size(db), 0u);
  EXPECT_FALSE(std::filesystem::exists(db + "-wal"));
  // A file that is not a fogrig database is refused by serve at once.
  fogrig::test::write_file(dir.file("text.db"), "not a database at all, only text.........");
  const auto bad = run({bin("fogrig"), "serve", "--db", dir.file("text.db"), "--listen",
                        "127.0.0.1:0"},
                       30s);
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("not a SQLite database"), std::string::npos) << bad.err;
}

// A writer killed with its last commits only in the write-ahead log: runs, show, export and
// serve read them, and leave the file and the log byte for byte as they were. (Before: serve
// folded the dead writer's log into the file on exit.)
TEST(CliStore, ReadersLeaveADeadWritersLogAndTheFileUnchanged) {
  TempDir dir;
  const auto db = dir.file("runs.db");
  auto child = fogrig::test::Child::spawn(
      {bin("fogrig-make-run"), "--db", db, "--forever", "--pace-hz", "2000"},
      dir.file("stderr.txt"));
  ASSERT_TRUE(child.wait_for_line("READY run=1", 30s))
      << fogrig::test::read_file(dir.file("stderr.txt"));
  ASSERT_TRUE(child.wait_for_line("COMMITTED samples=", 30s));
  child.signal(SIGKILL);
  ASSERT_EQ(child.wait(30s), 128 + SIGKILL);
  ASSERT_TRUE(std::filesystem::exists(db + "-wal"));
  ASSERT_GT(std::filesystem::file_size(db + "-wal"), 0u);
  const auto db0 = bytes_of(db), wal0 = bytes_of(db + "-wal");

  const auto runs = run({bin("fogrig"), "runs", "--db", db, "--json"});
  ASSERT_EQ(runs.exit_code, 0) << runs.err;
  EXPECT_EQ(nlohmann::json::parse(runs.out)[0]["status"], "running");  // recover's job, not ours
  EXPECT_EQ(run({bin("fogrig"), "show", "1", "--db", db}).exit_code, 0);
  EXPECT_EQ(run({bin("fogrig"), "export", "1", "--db", db, "--csv", dir.file("csv")}).exit_code,
            0);
  const auto response = serve_once(dir, db, "/api/runs");
  EXPECT_NE(response.find(" 200 "), std::string::npos) << response;
  EXPECT_NE(response.find("\"run_id\":1"), std::string::npos) << response;
  EXPECT_EQ(bytes_of(db), db0) << "a reader changed the database file";
  EXPECT_EQ(bytes_of(db + "-wal"), wal0) << "a reader changed (or checkpointed) the log";
}

TEST(CliStore, DefaultDatabaseIsFogrigDbInTheWorkingDirectory) {
  const auto r = run({bin("fogrig"), "runs", "--help"});
  EXPECT_NE(r.out.find("fogrig.db"), std::string::npos) << r.out;
}

TEST(CliStore, ExportWritesCsvPerTableAndRefusesToOverwrite) {
  DemoDb d;
  const auto out = d.dir.file("csv");
  const auto r = run({bin("fogrig"), "export", "1", "--db", d.db, "--csv", out});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find(out + "/samples.csv: 6120 rows"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(out + "/filtered_samples.csv: 24480 rows"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(out + "/segments.csv: 8 rows"), std::string::npos) << r.out;
  const auto again = run({bin("fogrig"), "export", "1", "--db", d.db, "--csv", out});
  EXPECT_EQ(again.exit_code, 2);
  EXPECT_NE(again.err.find("exists"), std::string::npos) << again.err;
  EXPECT_EQ(run({bin("fogrig"), "export", "1", "--db", d.db, "--csv", out, "--force"}).exit_code,
            0);
  EXPECT_EQ(
      run({bin("fogrig"), "export", "1", "--db", d.db, "--csv", d.dir.file("a/b/c")}).exit_code, 2);
}

TEST(CliStore, ReadableWithPython3Sqlite3WithoutFogrig) {
  ASSERT_EQ(access(kPython.c_str(), X_OK), 0) << "needs python3 (scripts/setup test)";
  DemoDb d;
  TempDir tmp;
  const auto script = tmp.file("read.py");
  // Least-squares scale factor and bias from the dwells, with nothing but the standard library:
  // what a user does with the file. pandas.read_sql too when pandas is there.
  fogrig::test::write_file(script, R"py(
import sqlite3, sys
db = sqlite3.connect(sys.argv[1])
n = db.execute("SELECT count(*) FROM samples WHERE run_id = 1").fetchone()[0]
rows = db.execute("""
  SELECT s.input_axis_rate_dps, avg(x.rate_dps), count(*)
  FROM segments AS s JOIN samples AS x
    ON x.run_id = s.run_id AND x.sample_index >= s.dwell_start_index AND x.sample_index < s.dwell_end_index
  WHERE s.run_id = 1 AND s.status = 'complete'
  GROUP BY s.segment_index ORDER BY s.segment_index""").fetchall()
xs = [r[0] for r in rows]; ys = [r[1] for r in rows]
mx = sum(xs) / len(xs); my = sum(ys) / len(ys)
sf = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
bias = my - sf * mx
filtered = db.execute("SELECT count(*) FROM filtered_samples WHERE run_id = 1 AND filter = 'dfakf'").fetchone()[0]
plan = db.execute("SELECT plan_text FROM runs WHERE run_id = 1").fetchone()[0]
try:
    import pandas
    df = pandas.read_sql("SELECT * FROM samples WHERE run_id = 1", db)
    pd_rows = len(df)
except ImportError:
    pd_rows = n
print(n, len(rows), "%.6f" % sf, "%.5f" % bias, filtered, pd_rows, 'name = "demo"' in plan)
)py");
  const auto r = run({kPython, script, d.db});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::istringstream in(r.out);
  long long n = 0, segments = 0, filtered = 0, pd_rows = 0;
  double sf = 0, bias = 0;
  std::string plan_ok;
  in >> n >> segments >> sf >> bias >> filtered >> pd_rows >> plan_ok;
  EXPECT_EQ(n, 6120);
  EXPECT_EQ(segments, 8);
  EXPECT_NEAR(sf, 1.001, 1e-4);               // what fogrig-make-run simulated
  EXPECT_NEAR(bias, 0.01 + 0.0026845, 2e-3);  // bias + Earth's rate at 39.98 deg, axis up
  EXPECT_EQ(filtered, 6120);
  EXPECT_EQ(pd_rows, 6120);
  EXPECT_EQ(plan_ok, "True");
}

TEST(CliStore, ReadableWithTheSqlite3Shell) {
  ASSERT_EQ(access(kSqlite3.c_str(), X_OK), 0) << "needs sqlite3 (scripts/setup test)";
  DemoDb d;
  const auto r = run({kSqlite3, "-readonly", d.db,
                      "SELECT count(*), min(sample_index), max(sample_index) FROM samples; PRAGMA "
                      "integrity_check;"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out, "6120|0|6119\nok\n");
}

TEST(CliStore, RecoverMarksARunWhoseWriterExitedWithoutFinishing) {
  TempDir dir;
  const auto db = dir.file("runs.db");
  ASSERT_EQ(run({bin("fogrig-make-run"), "--db", db, "--status", "none"}).exit_code, 0);
  const auto r = run({bin("fogrig"), "recover", "--db", db});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("run 1: interrupted"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("integrity check: ok"), std::string::npos) << r.out;
  const auto again = run({bin("fogrig"), "recover", "--db", db});
  EXPECT_NE(again.out.find("no run left running"), std::string::npos) << again.out;
}

// The crash test: a writer streaming samples is killed with SIGKILL. Everything it reported as
// committed is there, at most about a second of samples is lost, the file passes
// integrity_check, and recover marks the run interrupted.
TEST(CliStore, SigkillLosesAtMostTheLastSecond) {
  TempDir dir;
  const auto db = dir.file("runs.db");
  auto child = fogrig::test::Child::spawn(
      {bin("fogrig-make-run"), "--db", db, "--forever", "--pace-hz", "20000"},
      dir.file("stderr.txt"));
  ASSERT_TRUE(child.wait_for_line("READY run=1", 30s))
      << fogrig::test::read_file(dir.file("stderr.txt"));
  const auto started = std::chrono::steady_clock::now();
  // Let it commit a few times, then kill it right after a commit report.
  std::uint64_t committed = 0;
  for (int commits = 0; commits < 4 || committed < 20000;) {
    const auto line = child.wait_for_line("COMMITTED samples=", 30s);
    ASSERT_TRUE(line) << "no commit reported";
    committed = std::stoull(line->substr(line->find('=') + 1));
    ++commits;
  }
  const auto killed_after = std::chrono::steady_clock::now() - started;
  child.signal(SIGKILL);
  ASSERT_EQ(child.wait(30s), 128 + SIGKILL);

  {
    SQLite::Database d(db, SQLite::OPEN_READONLY);
    EXPECT_EQ(d.execAndGet("PRAGMA integrity_check").getString(), "ok");
  }
  const auto rows = count(db, "SELECT count(*) FROM samples WHERE run_id = 1");
  EXPECT_GE(rows, static_cast<std::int64_t>(committed));  // every reported commit survived
  // Contiguous from 0: no hole in what was kept.
  EXPECT_EQ(count(db, "SELECT max(sample_index) + 1 FROM samples WHERE run_id = 1"), rows);
  // Host time of the last kept sample against how long the writer ran before the kill.
  const auto last_t_ns = count(db, "SELECT max(t_ns) FROM samples WHERE run_id = 1");
  const auto ran_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(killed_after).count();
  EXPECT_GE(last_t_ns, ran_ns - 1'000'000'000) << "lost more than the last second";

  const auto r = run({bin("fogrig"), "recover", "--db", db});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("run 1: interrupted (" + std::to_string(rows) + " samples kept)"),
            std::string::npos)
      << r.out;
  const auto show =
      nlohmann::json::parse(run({bin("fogrig"), "show", "1", "--db", db, "--json"}).out);
  EXPECT_EQ(show["run"]["status"], "interrupted");
  EXPECT_EQ(show["counters"]["samples"], rows);
}
