// The run store: schema, migrations and refusals, runs, reading back, recover, export.
#include <SQLiteCpp/Database.h>
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "fogrig/rig/run_recorder.hpp"
#include "fogrig/rig/run_store.hpp"
#include "process.hpp"
#include "schema_downgrade.hpp"

namespace store = fogrig::rig::store;
using fogrig::test::TempDir;

namespace {

store::NewRun new_run(const std::string& name = "p") {
  store::NewRun r;
  r.plan_name = name;
  r.plan_path = "experiments/" + name + ".toml";
  r.plan_text = "name = \"" + name + "\"\n# verbatim, with 'quotes' and \"more\"\n";
  r.campaign = "c1";
  r.devices_json = R"({"table":{"tcp":"127.0.0.1:1502"}})";
  r.software_version = "0.1.0";
  r.git_revision = "abc123";
  r.gyro_rate_hz = 100.0;
  r.step_count = 3;
  r.filters = {{"ckf", "ckf", R"({"model":"dynamic"})", "live", {}},
               {"dfakf", "dfakf", "{}", "live", {}}};
  return r;
}

store::Sample sample(std::int64_t i, double rate_hz = 100.0) {
  store::Sample s;
  s.sample_index = i;
  s.t_ns = i * static_cast<std::int64_t>(1e9 / rate_hz) + 17;
  s.device_t_ns = i * static_cast<std::int64_t>(1e9 / rate_hz);
  s.device_seq = static_cast<std::uint8_t>(i % 128);
  s.status = 4;
  s.rate_dps = 0.001 * static_cast<double>(i);
  s.temperature_c = 25.0;
  return s;
}

int exec_int(const std::string& path, const char* sql) {
  SQLite::Database db(path, SQLite::OPEN_READONLY);
  return db.execAndGet(sql).getInt();
}

std::string bytes_of(const std::string& path) {
  return std::filesystem::exists(path) ? fogrig::test::read_file(path) : std::string("<none>");
}

// A run with one segment whose dwell is [10, 90), 100 samples, committed.
store::RunId write_run(store::RunStore& s) {
  const auto id = s.create_run(new_run());
  store::RunRecorder rec(s, id, {"ckf", "dfakf"});
  store::SegmentStart seg;
  seg.kind = "rest";
  const auto g = rec.begin_segment(seg);
  for (int i = 0; i < 100; ++i) {
    if (i == 10) rec.mark_dwell_start(g, 10, 100);
    rec.add_sample(sample(i));
  }
  rec.mark_dwell_end(g, 90, 900);
  rec.end_segment(g, store::SegmentStatus::complete);
  rec.finish(store::RunStatus::completed);
  return id;
}

// Turns a schema-3 file into what the fogrig of schema 2 wrote: no kept counts.
void downgrade_to_v2(const std::string& path) {
  SQLite::Database db(path, SQLite::OPEN_READWRITE);
  fogrig::test::downgrade_to_v2(db);
  db.exec("PRAGMA wal_checkpoint(TRUNCATE)");
}

// Turns a schema-3 file into what fogrig 1 wrote (schema 1), with a v1 runner's gap event.
void downgrade_to_v1(const std::string& path) {
  downgrade_to_v2(path);
  SQLite::Database db(path, SQLite::OPEN_READWRITE);
  db.exec("DROP TABLE gaps");
  for (const char* c : {"runs DROP COLUMN samples_not_stored", "runs DROP COLUMN rows_not_stored",
                        "segments DROP COLUMN dwell_gaps", "segments DROP COLUMN dwell_gap_frames"})
    db.exec(std::string("ALTER TABLE ") + c);
  db.exec("INSERT INTO events (run_id, t_ns, sample_index, kind, severity, message, details_json) "
          "VALUES (1, 500, 49, 'gap', 'warning', '7 frames missing before sample 50', "
          "'{\"frames_missed\":7,\"before_sample\":50}')");
  db.exec("PRAGMA user_version = 1");
  db.exec("PRAGMA wal_checkpoint(TRUNCATE)");
}

}  // namespace

TEST(RunStore, NewFileHasTheSchemaWalAndLargePages) {
  TempDir dir;
  const auto path = dir.file("runs.db");
  {
    store::RunStore s(path);
    EXPECT_EQ(s.schema_version(), store::kSchemaVersion);
  }
  SQLite::Database db(path, SQLite::OPEN_READONLY);
  EXPECT_EQ(db.execAndGet("PRAGMA user_version").getInt(), store::kSchemaVersion);
  EXPECT_EQ(db.execAndGet("PRAGMA application_id").getInt(), store::kApplicationId);
  EXPECT_EQ(db.execAndGet("PRAGMA journal_mode").getString(), "wal");
  EXPECT_EQ(db.execAndGet("PRAGMA page_size").getInt(), 65536);
  for (const char* t : {"runs", "run_filters", "segments", "samples", "filtered_samples",
                        "table_telemetry", "events", "analysis_results", "gaps"}) {
    SQLite::Statement q(db, "SELECT count(*) FROM sqlite_schema WHERE type = 'table' AND name = ?");
    q.bind(1, t);
    q.executeStep();
    EXPECT_EQ(q.getColumn(0).getInt(), 1) << t;
  }
}

TEST(RunStore, ReopeningDoesNotMigrateAgain) {
  TempDir dir;
  const auto path = dir.file("runs.db");
  store::RunId id = 0;
  {
    store::RunStore s(path);
    id = s.create_run(new_run());
  }
  store::RunStore again(path, store::RunStore::Open::existing);
  EXPECT_EQ(again.list_runs().size(), 1u);
  EXPECT_EQ(again.run(id).plan_name, "p");
}

TEST(RunStore, RefusesANewerSchemaWithAClearError) {
  TempDir dir;
  const auto path = dir.file("runs.db");
  { store::RunStore s(path); }
  {
    SQLite::Database db(path, SQLite::OPEN_READWRITE);
    db.exec("PRAGMA user_version = " + std::to_string(store::kSchemaVersion + 1));
  }
  try {
    store::RunStore s(path, store::RunStore::Open::existing);
    FAIL() << "opened a newer schema";
  } catch (const std::system_error& e) {
    EXPECT_EQ(e.code(), store::store_errc::schema_too_new);
    EXPECT_NE(std::string(e.what()).find(
                  "schema version " + std::to_string(store::kSchemaVersion + 1) +
                  ", newer than this fogrig's " + std::to_string(store::kSchemaVersion)),
              std::string::npos)
        << e.what();
  }
}

TEST(RunStore, RefusesFilesThatAreNotRunDatabases) {
  TempDir dir;
  EXPECT_THROW(
      {
        try {
          store::RunStore s(dir.file("missing.db"), store::RunStore::Open::existing);
        } catch (const std::system_error& e) {
          EXPECT_EQ(e.code(), store::store_errc::missing_database);
          throw;
        }
      },
      std::system_error);
  EXPECT_FALSE(std::filesystem::exists(dir.file("missing.db")));  // a reader creates nothing
  fogrig::test::write_file(dir.file("text.db"),
                           "this is not a database, just some text long enough......");
  try {
    store::RunStore s(dir.file("text.db"));
    FAIL();
  } catch (const std::system_error& e) {
    EXPECT_EQ(e.code(), store::store_errc::not_a_run_database);
  }
  {
    SQLite::Database other(dir.file("other.db"), SQLite::OPEN_READWRITE | SQLite::OPEN_CREATE);
    other.exec("CREATE TABLE x (a)");
  }
  try {
    store::RunStore s(dir.file("other.db"));
    FAIL();
  } catch (const std::system_error& e) {
    EXPECT_EQ(e.code(), store::store_errc::not_a_run_database);
  }
}

// Readers (Open::read_only) never write: an empty file stays empty, and nothing is created.
TEST(RunStore, AReaderOfAnEmptyFileRefusesItAndLeavesItEmpty) {
  TempDir dir;
  const auto path = dir.file("empty.db");
  fogrig::test::write_file(path, "");
  for (const auto mode : {store::RunStore::Open::read_only, store::RunStore::Open::existing}) {
    try {
      store::RunStore s(path, mode);
      FAIL() << "opened an empty file";
    } catch (const std::system_error& e) {
      EXPECT_EQ(e.code(), store::store_errc::not_a_run_database);
      EXPECT_NE(std::string(e.what()).find("empty file"), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(std::filesystem::file_size(path), 0u);
  EXPECT_FALSE(std::filesystem::exists(path + "-wal"));
  EXPECT_THROW(store::RunStore(dir.file("none.db"), store::RunStore::Open::read_only),
               std::system_error);
  EXPECT_FALSE(std::filesystem::exists(dir.file("none.db")));
  // An empty SQLite database (not fogrig's) is refused by a reader too, unchanged.
  { SQLite::Database other(dir.file("blank.db"), SQLite::OPEN_READWRITE | SQLite::OPEN_CREATE); }
  const auto blank = bytes_of(dir.file("blank.db"));
  EXPECT_THROW(store::RunStore(dir.file("blank.db"), store::RunStore::Open::read_only),
               std::system_error);
  EXPECT_EQ(bytes_of(dir.file("blank.db")), blank);
}

// A writer died with committed rows only in its write-ahead log. A reader sees them, and when
// it closes (the last connection) it leaves the log alone: the file's bytes are unchanged.
// (Before: the reader's close checkpointed the log into the file.)
TEST(RunStore, AReaderLeavesADeadWritersLogAndTheFileUntouched) {
  TempDir dir;
  const auto path = dir.file("runs.db");
  {
    store::RunStore s(path);
    (void)s.create_run(new_run());
  }
  {
    // The "dead writer": commits into the log and goes without checkpointing it.
    SQLite::Database w(path, SQLite::OPEN_READWRITE);
    (void)sqlite3_db_config(w.getHandle(), SQLITE_DBCONFIG_NO_CKPT_ON_CLOSE, 1, nullptr);
    w.exec("PRAGMA wal_autocheckpoint = 0");
    w.exec("UPDATE runs SET sample_count = 42 WHERE run_id = 1");
  }
  ASSERT_GT(std::filesystem::file_size(path + "-wal"), 0u);
  const auto db0 = bytes_of(path), wal0 = bytes_of(path + "-wal");
  {
    store::RunStore r(path, store::RunStore::Open::read_only);
    EXPECT_TRUE(r.read_only());
    EXPECT_EQ(r.run(1).sample_count, 42);  // read through the log
    EXPECT_EQ(r.list_runs().size(), 1u);
    (void)r.counters(1);
  }
  EXPECT_EQ(bytes_of(path), db0);
  EXPECT_EQ(bytes_of(path + "-wal"), wal0);
  // A read-only store refuses to write.
  store::RunStore r(path, store::RunStore::Open::read_only);
  EXPECT_THROW((void)r.create_run(new_run()), std::exception);
}

// A database of schema 1 (fogrig before gaps) is read as it is by readers, without migrating;
// its next writer migrates it and turns the v1 runner's gap events into gap rows.
TEST(RunStore, ReadersReadAnOldSchemaAndTheNextWriterMigratesIt) {
  TempDir dir;
  const auto path = dir.file("v1.db");
  {
    store::RunStore s(path);
    write_run(s);
  }
  downgrade_to_v1(path);
  const auto db0 = bytes_of(path);
  {
    store::RunStore r(path, store::RunStore::Open::read_only);
    EXPECT_EQ(r.schema_version(), 1);
    EXPECT_EQ(r.run(1).sample_count, 100);
    EXPECT_EQ(r.run(1).samples_not_stored, 0);
    ASSERT_EQ(r.segments(1).size(), 1u);
    EXPECT_EQ(r.segments(1)[0].dwell_gaps, 0);
    EXPECT_TRUE(r.gaps(1).empty());
    EXPECT_EQ(r.counters(1).samples, 100);
    EXPECT_EQ(r.export_csv(1, dir.file("csv")).size(), 8u);  // no gaps table in schema 1
  }
  EXPECT_EQ(bytes_of(path), db0);
  EXPECT_EQ(exec_int(path, "PRAGMA user_version"), 1);

  store::RunStore w(path, store::RunStore::Open::existing);  // a writer: migrates
  EXPECT_EQ(w.schema_version(), store::kSchemaVersion);
  const auto gaps = w.gaps(1);
  ASSERT_EQ(gaps.size(), 1u);
  EXPECT_EQ(gaps[0].sample_index, 50);
  EXPECT_EQ(gaps[0].frames_missed, 7);
  EXPECT_EQ(gaps[0].segment_index, 0);
  EXPECT_EQ(gaps[0].phase, "dwell");
  EXPECT_EQ(gaps[0].action, "extend");  // a v1 dwell counted received samples
  EXPECT_EQ(gaps[0].device_end_t_ns, sample(50).device_t_ns);
  EXPECT_EQ(gaps[0].device_end_t_ns - gaps[0].device_start_t_ns, 70'000'000);
  EXPECT_EQ(w.segments(1)[0].dwell_gaps, 1);
  EXPECT_EQ(w.segments(1)[0].dwell_gap_frames, 7);
  EXPECT_EQ(w.integrity_check(), "ok");
}

// Schema 3: what `show` reports about samples, filter values and telemetry is kept beside the
// run, equal to what counting the rows gives, and read from there (not counted).
TEST(RunStore, CountsAreKeptWithTheRowsAndReadWithoutCounting) {
  TempDir dir;
  const auto path = dir.file("runs.db");
  store::RunId id = 0;
  {
    store::RunStore s(path);
    id = s.create_run(new_run());
    store::RecorderOptions o;
    o.commit_rows = 64;  // many commits: the counts add up across transactions
    store::RunRecorder rec(s, id, {"ckf", "dfakf"}, o);
    for (int i = 0; i < 1000; ++i) {
      auto x = sample(i);
      if (i == 500) x.status = 0;  // invalid
      x.suspect = i < 3;
      rec.add_sample(x);
      rec.add_filtered(0, {i, 0.5 * i, 0});
      if (i % 2 == 0) rec.add_filtered(1, {i, 0.25 * i, 0});
      if (i % 10 == 0) {
        store::TableTelemetry t;
        t.t_ns = x.t_ns;
        t.sample_index = i;
        rec.add_telemetry(t);
      }
    }
    rec.finish(store::RunStatus::completed);
    std::vector<store::FilteredValue> v;
    for (int i = 0; i < 300; ++i) v.push_back({i, 1.0 * i, 0});
    s.add_filtered(id, {"late", "ckf", "{}", "refilter", {}}, v);
  }
  SQLite::Database db(path, SQLite::OPEN_READWRITE);
  const auto one = [&](const std::string& sql) { return db.execAndGet(sql).getInt64(); };
  const std::string r = " WHERE run_id = " + std::to_string(id);
  EXPECT_EQ(one("SELECT sample_count FROM runs" + r), one("SELECT count(*) FROM samples" + r));
  EXPECT_EQ(one("SELECT first_t_ns FROM runs" + r), one("SELECT min(t_ns) FROM samples" + r));
  EXPECT_EQ(one("SELECT last_t_ns FROM runs" + r), one("SELECT max(t_ns) FROM samples" + r));
  EXPECT_EQ(one("SELECT first_device_t_ns FROM runs" + r),
            one("SELECT min(device_t_ns) FROM samples" + r));
  EXPECT_EQ(one("SELECT last_device_t_ns FROM runs" + r),
            one("SELECT max(device_t_ns) FROM samples" + r));
  EXPECT_EQ(one("SELECT invalid_count FROM runs" + r), 1);
  EXPECT_EQ(one("SELECT suspect_count FROM runs" + r), 3);
  EXPECT_EQ(one("SELECT telemetry_count FROM runs" + r),
            one("SELECT count(*) FROM table_telemetry" + r));
  for (const char* f : {"ckf", "dfakf", "late"})
    EXPECT_EQ(one("SELECT value_count FROM run_filters" + r + " AND filter = '" + f + "'"),
              one("SELECT count(*) FROM filtered_samples" + r + " AND filter = '" + f + "'"))
        << f;
  {
    store::RunStore reader(path, store::RunStore::Open::read_only);
    const auto c = reader.counters(id);
    EXPECT_EQ(c.samples, 1000);
    EXPECT_EQ(c.invalid, 1);
    EXPECT_EQ(c.suspect, 3);
    EXPECT_EQ(c.telemetry_rows, 100);
    EXPECT_EQ(c.filtered.at("ckf"), 1000);
    EXPECT_EQ(c.filtered.at("dfakf"), 500);
    EXPECT_EQ(c.filtered.at("late"), 300);
    EXPECT_EQ(c.missed_frames, 0);
  }
  // The reader takes the kept values as they are: it does not count rows.
  db.exec("UPDATE runs SET invalid_count = 42, telemetry_count = 7" + r);
  store::RunStore reader(path, store::RunStore::Open::read_only);
  EXPECT_EQ(reader.counters(id).invalid, 42);
  EXPECT_EQ(reader.counters(id).telemetry_rows, 7);
}

// A schema-2 file is counted by readers, and migrated by a writer (or `fogrig migrate`) to
// kept counts computed from its rows.
TEST(RunStore, MigrationToSchema3KeepsTheCountsOfExistingRuns) {
  TempDir dir;
  const auto path = dir.file("v2.db");
  {
    store::RunStore s(path);
    write_run(s);
  }
  downgrade_to_v2(path);
  {
    store::RunStore r(path, store::RunStore::Open::read_only);
    EXPECT_EQ(r.schema_version(), 2);
    EXPECT_EQ(r.counters(1).samples, 100);
  }
  EXPECT_EQ(exec_int(path, "PRAGMA user_version"), 2);
  std::vector<std::pair<std::int64_t, std::int64_t>> progress;
  {
    store::RunStore w(
        path, store::RunStore::Open::existing,
        [&](std::int64_t done, std::int64_t total) { progress.emplace_back(done, total); });
    EXPECT_EQ(w.schema_version(), store::kSchemaVersion);
  }
  // Every row once: 100 samples and 100 values of each of the two filters.
  ASSERT_FALSE(progress.empty());
  EXPECT_EQ(progress.back(), std::make_pair(std::int64_t{300}, std::int64_t{300}));
  for (std::size_t i = 1; i < progress.size(); ++i)
    EXPECT_GT(progress[i].first, progress[i - 1].first);
  EXPECT_EQ(exec_int(path, "SELECT sample_count FROM runs WHERE run_id = 1"), 100);
  EXPECT_EQ(exec_int(path, "SELECT first_t_ns FROM runs WHERE run_id = 1"), sample(0).t_ns);
  EXPECT_EQ(exec_int(path, "SELECT last_device_t_ns FROM runs WHERE run_id = 1"),
            sample(99).device_t_ns);
  EXPECT_EQ(exec_int(path, "SELECT invalid_count FROM runs WHERE run_id = 1"), 0);
  store::RunStore r(path, store::RunStore::Open::read_only);
  const auto c = r.counters(1);
  EXPECT_EQ(c.samples, 100);
  EXPECT_EQ(*c.first_t_ns, sample(0).t_ns);
  EXPECT_EQ(*c.last_t_ns, sample(99).t_ns);
  EXPECT_EQ(c.missed_frames, 0);
}

TEST(RunStore, RunsRoundTripAndFinish) {
  store::RunStore s(":memory:");
  const auto id = s.create_run(new_run());
  auto r = s.run(id);
  EXPECT_EQ(r.status, store::RunStatus::running);
  EXPECT_EQ(r.plan_text, new_run().plan_text);
  EXPECT_EQ(r.campaign, "c1");
  EXPECT_EQ(r.git_revision, "abc123");
  EXPECT_EQ(r.writer.pid, static_cast<std::int64_t>(getpid()));
  EXPECT_FALSE(r.writer.boot_id.empty());
  EXPECT_GT(r.writer.start_time, 0);
  EXPECT_EQ(r.started_at.size(), 24u);  // 2024-05-01T12:00:00.123Z
  EXPECT_TRUE(r.ended_at.empty());
  const auto filters = s.filters(id);
  ASSERT_EQ(filters.size(), 2u);
  EXPECT_EQ(filters[0].filter, "ckf");  // plan order, not alphabetical
  EXPECT_EQ(filters[1].filter, "dfakf");

  s.finish_run(id, store::RunStatus::aborted, "table fault: OVERSPEED");
  r = s.run(id);
  EXPECT_EQ(r.status, store::RunStatus::aborted);
  EXPECT_EQ(r.status_reason, "table fault: OVERSPEED");
  EXPECT_FALSE(r.ended_at.empty());
  EXPECT_THROW(s.finish_run(id, store::RunStatus::completed), std::system_error);  // not running
  EXPECT_THROW((void)s.run(id + 1), std::system_error);

  auto resumed = new_run();
  resumed.resume_of = id;
  const auto id2 = s.create_run(resumed);
  EXPECT_EQ(s.run(id2).resume_of, id);
  resumed.resume_of = 999;
  EXPECT_THROW(s.create_run(resumed), std::system_error);
}

TEST(RunStore, ReadsBackWhatTheRecorderWrote) {
  store::RunStore s(":memory:");
  const auto id = s.create_run(new_run());
  {
    store::RunRecorder rec(s, id, {"ckf", "dfakf"});
    const auto seg = rec.begin_segment(
        {0, "rate", 1, 10.0, std::nullopt, 10.0, "first", "rate axis 1 -> +10", 0, 17});
    for (std::int64_t i = 0; i < 1000; ++i) {
      auto smp = sample(i);
      if (i >= 500) smp.device_t_ns += 3 * 10'000'000;  // 3 frames missing after sample 499
      if (i == 7) smp.status = 0;                       // Z invalid
      if (i < 2) smp.suspect = true;
      if (i == 9) smp.rate_dps = std::nan("");
      ASSERT_TRUE(rec.add_sample(smp));
      ASSERT_TRUE(rec.add_filtered(0, {i, 0.5 * static_cast<double>(i), 0}));
      if (i % 2 == 0) {
        ASSERT_TRUE(rec.add_filtered(1, {i, -1.0, i == 100 ? 1 : 0}));
      }
      if (i == 100) rec.mark_dwell_start(seg, i, smp.t_ns);
    }
    rec.mark_dwell_end(seg, 900, sample(900).t_ns);
    rec.end_segment(seg, store::SegmentStatus::complete);
    rec.add_telemetry({5, 0, 1, 3, 0x0005, 9.99, 12.5, 0.1, 0.001, 3, 0, 31.0, 77, 123456});
    rec.add_event(
        {500, 499, "gap", store::Severity::warning, "3 frames missed", R"({"missed":3})"});
    rec.add_event({600, std::nullopt, "user", store::Severity::info, "note", "not json {"});
    rec.finish(store::RunStatus::completed);
    const auto st = rec.stats();
    EXPECT_EQ(st.committed_samples, 1000u);
    EXPECT_EQ(st.committed_filtered, 1500u);
    EXPECT_EQ(st.rejected_rows, 0u);
  }
  const auto r = s.run(id);
  EXPECT_EQ(r.status, store::RunStatus::completed);
  EXPECT_EQ(r.sample_count, 1000);
  EXPECT_EQ(r.last_t_ns, sample(999).t_ns);

  const auto cols = s.samples(id);
  ASSERT_EQ(cols.size(), 1000u);
  for (std::size_t i = 0; i < cols.size(); ++i)
    ASSERT_EQ(cols.sample_index[i], static_cast<std::int64_t>(i));
  EXPECT_DOUBLE_EQ(cols.rate_dps[123], 0.123);
  EXPECT_TRUE(std::isnan(cols.rate_dps[9]));  // a non-finite value is NULL, the batch survived
  EXPECT_EQ(cols.device_seq[130], 2);
  const auto part = s.samples(id, {10, 19});
  ASSERT_EQ(part.size(), 10u);
  EXPECT_EQ(part.sample_index.front(), 10);

  const auto f = s.filtered(id, "dfakf");
  ASSERT_EQ(f.size(), 500u);
  EXPECT_EQ(f.sample_index[1], 2);
  EXPECT_EQ(f.flag[50], 1);

  const auto segs = s.segments(id);
  ASSERT_EQ(segs.size(), 1u);
  EXPECT_EQ(segs[0].label, "first");
  EXPECT_EQ(segs[0].settle_start_t_ns, 17);
  EXPECT_EQ(segs[0].dwell_start_index, 100);
  EXPECT_EQ(segs[0].dwell_end_index, 900);
  EXPECT_EQ(segs[0].status, store::SegmentStatus::complete);

  const auto tel = s.telemetry(id);
  ASSERT_EQ(tel.size(), 1u);
  EXPECT_EQ(tel[0].mode, 3);
  EXPECT_EQ(tel[0].fault_code, 3);  // stored as OVERSPEED, read back as its code
  EXPECT_DOUBLE_EQ(tel[0].position_deg, 12.5);

  const auto ev = s.events(id);
  ASSERT_EQ(ev.size(), 2u);
  EXPECT_EQ(ev[0].details_json, R"({"missed":3})");
  EXPECT_EQ(ev[1].details_json, R"("not json {")");  // kept, as a JSON string

  const auto c = s.counters(id);
  EXPECT_EQ(c.samples, 1000);
  EXPECT_EQ(c.missed_frames, 3);
  EXPECT_EQ(c.invalid, 1);
  EXPECT_EQ(c.suspect, 2);
  EXPECT_EQ(c.filtered.at("ckf"), 1000);
  EXPECT_EQ(c.events.at("gap"), 1);
  EXPECT_EQ(c.segments_complete, 1);
  EXPECT_EQ(s.integrity_check(), "ok");
}

// One batch of 2 x 1024 + 128 + 16 + 7 rows goes through every size of multi-row INSERT; each row
// must land with its own values (a parameter offset wrong by one row would shift them).
TEST(RunStore, EveryInsertSizeKeepsEachRowsValues) {
  store::RunStore s(":memory:");
  const auto id = s.create_run(new_run());
  constexpr std::int64_t n = 2 * 1024 + 128 + 16 + 7;
  {
    store::RecorderOptions o;
    o.commit_interval = std::chrono::hours(1);  // one batch, written by finish()
    store::RunRecorder rec(s, id, {"ckf", "dfakf"}, o);
    for (std::int64_t i = 0; i < n; ++i) {
      auto smp = sample(i);
      smp.rate_dps = 0.25 * static_cast<double>(i);
      smp.temperature_c = 20.0 + 1e-3 * static_cast<double>(i);
      ASSERT_TRUE(rec.add_sample(smp));
      ASSERT_TRUE(rec.add_filtered(0, {i, -static_cast<double>(i), static_cast<int>(i % 3)}));
      ASSERT_TRUE(rec.add_filtered(1, {i, 2.0 * static_cast<double>(i), 0}));
    }
    rec.finish(store::RunStatus::completed);
    EXPECT_EQ(rec.stats().commits, 1u);
  }
  const auto cols = s.samples(id);
  ASSERT_EQ(cols.size(), static_cast<std::size_t>(n));
  const auto ckf = s.filtered(id, "ckf");
  const auto dfakf = s.filtered(id, "dfakf");
  ASSERT_EQ(ckf.size(), static_cast<std::size_t>(n));
  ASSERT_EQ(dfakf.size(), static_cast<std::size_t>(n));
  for (std::int64_t i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    ASSERT_EQ(cols.sample_index[k], i);
    ASSERT_EQ(cols.t_ns[k], sample(i).t_ns) << i;
    ASSERT_EQ(cols.device_seq[k], i % 128) << i;
    ASSERT_DOUBLE_EQ(cols.rate_dps[k], 0.25 * static_cast<double>(i)) << i;
    ASSERT_DOUBLE_EQ(cols.temperature_c[k], 20.0 + 1e-3 * static_cast<double>(i)) << i;
    ASSERT_EQ(ckf.sample_index[k], i);
    ASSERT_DOUBLE_EQ(ckf.value[k], -static_cast<double>(i)) << i;
    ASSERT_EQ(ckf.flag[k], i % 3) << i;
    ASSERT_DOUBLE_EQ(dfakf.value[k], 2.0 * static_cast<double>(i)) << i;
  }
}

TEST(RunStore, FinishingARunAbortsItsOpenSegments) {
  store::RunStore s(":memory:");
  const auto id = s.create_run(new_run());
  {
    store::RunRecorder rec(s, id, {});
    rec.begin_segment({4, "rest", std::nullopt, 0.0, std::nullopt, 0.0, "", "", 0, 0});
    rec.flush();
  }
  s.finish_run(id, store::RunStatus::aborted, "Ctrl-C");
  EXPECT_EQ(s.segments(id).at(0).status, store::SegmentStatus::aborted);
}

TEST(RunStore, RecoverMarksRunsOfDeadWritersInterrupted) {
  store::RunStore s(":memory:");
  const auto dead = s.create_run(new_run("dead"));
  const auto alive = s.create_run(new_run("alive"));
  const auto remote = s.create_run(new_run("remote"));
  {
    store::RunRecorder rec(s, dead, {});
    rec.begin_segment({0, "rate", 1, 5.0, std::nullopt, 5.0, "", "", 0, 0});
    for (int i = 0; i < 250; ++i) rec.add_sample(sample(i));
    rec.flush();
  }
  // Which run is which is decided by the injected check, keyed by the run order here.
  std::vector<store::Liveness> verdicts{store::Liveness::dead, store::Liveness::alive,
                                        store::Liveness::unknown};
  std::size_t call = 0;
  const auto report = s.recover([&](const store::WriterIdentity&) { return verdicts.at(call++); });
  ASSERT_EQ(report.interrupted.size(), 1u);
  EXPECT_EQ(report.interrupted[0].run_id, dead);
  EXPECT_EQ(report.interrupted[0].samples, 250);
  EXPECT_EQ(report.still_running, std::vector<store::RunId>{alive});
  EXPECT_EQ(report.unknown_writer, std::vector<store::RunId>{remote});
  const auto r = s.run(dead);
  EXPECT_EQ(r.status, store::RunStatus::interrupted);
  EXPECT_NE(r.status_reason.find("died"), std::string::npos);
  EXPECT_FALSE(r.ended_at.empty());
  EXPECT_EQ(s.segments(dead).at(0).status, store::SegmentStatus::interrupted);
  const auto ev = s.events(dead);
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].kind, "interrupted");
  EXPECT_EQ(ev[0].sample_index, 249);
  EXPECT_EQ(s.run(alive).status, store::RunStatus::running);
  // Our own process is alive: the default check leaves our runs alone.
  const auto again = s.recover();
  EXPECT_TRUE(again.interrupted.empty());
  EXPECT_EQ(again.still_running.size(), 2u);
}

TEST(RunStore, WriterLivenessFromProc) {
  const auto me = store::current_writer();
  EXPECT_EQ(store::writer_liveness(me), store::Liveness::alive);
  auto reused = me;
  reused.start_time += 1;  // same pid, another process
  EXPECT_EQ(store::writer_liveness(reused), store::Liveness::dead);
  auto rebooted = me;
  rebooted.boot_id = "00000000-0000-0000-0000-000000000000";
  EXPECT_EQ(store::writer_liveness(rebooted), store::Liveness::dead);
  auto remote = me;
  remote.host = me.host + "-elsewhere";
  EXPECT_EQ(store::writer_liveness(remote), store::Liveness::unknown);
  // A child that exited and was reaped: its pid is gone.
  const pid_t child = fork();
  if (child == 0) _exit(0);
  int status = 0;
  waitpid(child, &status, 0);
  auto gone = me;
  gone.pid = child;
  EXPECT_EQ(store::writer_liveness(gone), store::Liveness::dead);
}

TEST(RunStore, RefilterAddsAFilterAndRefusesADuplicate) {
  store::RunStore s(":memory:");
  const auto id = s.create_run(new_run());
  std::vector<store::FilteredValue> v;
  for (int i = 0; i < 1000; ++i) v.push_back({i, 1.0 * i, 0});
  s.add_filtered(id, {"dfakf-n5", "dfakf", R"({"window":"5"})", "refilter", {}}, v);
  EXPECT_EQ(s.filtered(id, "dfakf-n5").size(), 1000u);
  const auto f = s.filters(id);
  ASSERT_EQ(f.size(), 3u);
  EXPECT_EQ(f[2].filter, "dfakf-n5");
  EXPECT_EQ(f[2].source, "refilter");
  EXPECT_THROW(s.add_filtered(id, {"dfakf-n5", "dfakf", "{}", "refilter", {}}, v),
               std::system_error);
  EXPECT_THROW(s.add_filtered(id + 5, {"x", "ckf", "{}", "refilter", {}}, v), std::system_error);
}

TEST(RunStore, AnalysisResults) {
  store::RunStore s(":memory:");
  const auto id = s.create_run(new_run());
  store::AnalysisResult a;
  a.run_id = id;
  a.kind = "allan";
  a.filter = "ckf";
  a.result_json = R"({"N_deg_rt_h":0.003})";
  const auto rid = s.add_analysis_result(a);
  const auto all = s.analysis_results(id);
  ASSERT_EQ(all.size(), 1u);
  EXPECT_EQ(all[0].result_id, rid);
  EXPECT_EQ(all[0].result_json, a.result_json);
  a.result_json = "not json";
  EXPECT_THROW(s.add_analysis_result(a), std::exception);  // CHECK (json_valid(...))
}

TEST(RunStore, ExportWritesOneCsvPerTableAndNeverOverwritesSilently) {
  TempDir dir;
  store::RunStore s(dir.file("runs.db"));
  const auto id = s.create_run(new_run());
  {
    store::RunRecorder rec(s, id, {"ckf"});
    for (int i = 0; i < 10; ++i) {
      rec.add_sample(sample(i));
      rec.add_filtered(0, {i, 0.25, 0});
    }
    rec.add_event({0, 0, "info", store::Severity::info, "a, \"quoted\" message", {}});
    rec.finish(store::RunStatus::completed);
  }
  const auto out = dir.file("export");
  const auto files = s.export_csv(id, out);
  ASSERT_EQ(files.size(), 9u);  // gaps.csv since schema 2
  EXPECT_EQ(files[3].path, out + "/samples.csv");
  EXPECT_EQ(files[3].rows, 10);
  const auto csv = fogrig::test::read_file(out + "/samples.csv");
  EXPECT_EQ(
      csv.substr(0, csv.find('\n')),
      "run_id,sample_index,t_ns,device_seq,device_t_ns,rate_dps,status,temperature_c,suspect");
  EXPECT_NE(csv.find("\n1,3,30000017,3,30000000,0.003,4,25,0\n"), std::string::npos) << csv;
  EXPECT_NE(fogrig::test::read_file(out + "/events.csv").find("\"a, \"\"quoted\"\" message\""),
            std::string::npos);
  // Again: refused, and nothing changed.
  try {
    s.export_csv(id, out);
    FAIL();
  } catch (const std::system_error& e) {
    EXPECT_EQ(e.code(), store::store_errc::export_exists);
  }
  EXPECT_EQ(fogrig::test::read_file(out + "/samples.csv"), csv);
  EXPECT_NO_THROW(s.export_csv(id, out, true));
  EXPECT_THROW(s.export_csv(id, dir.file("no/such/parent")), std::system_error);
  fogrig::test::write_file(dir.file("afile"), "x");
  EXPECT_THROW(s.export_csv(id, dir.file("afile")), std::system_error);
}

TEST(RunStore, OtherConnectionsReadWhileARunIsRecorded) {
  TempDir dir;
  const auto path = dir.file("runs.db");
  store::RunStore s(path);
  const auto id = s.create_run(new_run());
  store::RunRecorder rec(s, id, {});
  for (int i = 0; i < 100; ++i) rec.add_sample(sample(i));
  rec.flush();
  {
    store::RunStore reader(path, store::RunStore::Open::existing);  // e.g. `fogrig show` meanwhile
    EXPECT_EQ(reader.run(id).sample_count, 100);
    EXPECT_EQ(reader.run(id).status, store::RunStatus::running);
  }
  EXPECT_EQ(exec_int(path, "SELECT count(*) FROM samples"), 100);
  rec.finish(store::RunStatus::completed);
}
