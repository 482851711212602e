#include "schema.hpp"

#include <SQLiteCpp/Statement.h>

#include <algorithm>
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "store_sql.hpp"

namespace fogrig::rig::store::detail {
namespace {

// Version 1. Every data table leads with run_id; the big ones (samples, filtered_samples) are
// WITHOUT ROWID tables clustered on their natural key, so a run's samples are one contiguous
// range of the b-tree: appends in sample order are cheap and reading a run back is a range scan.
// REFERENCES clauses document the relations for sqlite3/pandas users; fogrig writes them
// consistently (foreign-key enforcement stays off: it would cost a lookup per sample).
constexpr const char* kV1 = R"sql(
CREATE TABLE runs (
  run_id            INTEGER PRIMARY KEY,
  campaign          TEXT,
  plan_name         TEXT NOT NULL,
  plan_path         TEXT,
  plan_text         TEXT NOT NULL,
  profile_path      TEXT,
  profile_text      TEXT,
  devices_json      TEXT NOT NULL CHECK (json_valid(devices_json)),
  software_version  TEXT NOT NULL,
  git_revision      TEXT NOT NULL,
  gyro_rate_hz      REAL,
  step_count        INTEGER NOT NULL DEFAULT 0,
  started_at        TEXT NOT NULL,
  ended_at          TEXT,
  status            TEXT NOT NULL
                    CHECK (status IN ('running', 'completed', 'aborted', 'interrupted')),
  status_reason     TEXT,
  resume_of         INTEGER REFERENCES runs (run_id),
  writer_host       TEXT,
  writer_pid        INTEGER,
  writer_boot_id    TEXT,
  writer_start_time INTEGER,
  sample_count      INTEGER NOT NULL DEFAULT 0,
  last_t_ns         INTEGER
);
CREATE INDEX runs_by_campaign ON runs (campaign);
CREATE INDEX runs_by_status ON runs (status);

CREATE TABLE run_filters (
  run_id       INTEGER NOT NULL REFERENCES runs (run_id),
  filter       TEXT NOT NULL,
  filter_index INTEGER NOT NULL,
  type         TEXT NOT NULL,
  params_json  TEXT NOT NULL CHECK (json_valid(params_json)),
  source       TEXT NOT NULL CHECK (source IN ('live', 'refilter')),
  created_at   TEXT NOT NULL,
  PRIMARY KEY (run_id, filter)
) WITHOUT ROWID;

CREATE TABLE segments (
  run_id                 INTEGER NOT NULL REFERENCES runs (run_id),
  segment_index          INTEGER NOT NULL,
  step_index             INTEGER NOT NULL,
  kind                   TEXT NOT NULL,
  axis                   INTEGER,
  commanded_rate_dps     REAL,
  commanded_position_deg REAL,
  input_axis_rate_dps    REAL,
  label                  TEXT,
  description            TEXT,
  settle_start_index     INTEGER,
  settle_start_t_ns      INTEGER,
  dwell_start_index      INTEGER,
  dwell_start_t_ns       INTEGER,
  dwell_end_index        INTEGER,
  dwell_end_t_ns         INTEGER,
  status                 TEXT NOT NULL DEFAULT 'open'
                         CHECK (status IN ('open', 'complete', 'aborted', 'interrupted')),
  PRIMARY KEY (run_id, segment_index)
) WITHOUT ROWID;

CREATE TABLE samples (
  run_id        INTEGER NOT NULL REFERENCES runs (run_id),
  sample_index  INTEGER NOT NULL,
  t_ns          INTEGER NOT NULL,
  device_seq    INTEGER NOT NULL,
  device_t_ns   INTEGER NOT NULL,
  rate_dps      REAL,
  status        INTEGER NOT NULL,
  temperature_c REAL,
  suspect       INTEGER NOT NULL,
  PRIMARY KEY (run_id, sample_index)
) WITHOUT ROWID;

CREATE TABLE filtered_samples (
  run_id       INTEGER NOT NULL REFERENCES runs (run_id),
  filter       TEXT NOT NULL,
  sample_index INTEGER NOT NULL,
  value        REAL,
  flag         INTEGER NOT NULL DEFAULT 0,
  PRIMARY KEY (run_id, filter, sample_index)
) WITHOUT ROWID;

CREATE TABLE table_telemetry (
  run_id              INTEGER NOT NULL REFERENCES runs (run_id),
  t_ns                INTEGER NOT NULL,
  sample_index        INTEGER,
  axis                INTEGER NOT NULL,
  mode                TEXT NOT NULL,
  status              INTEGER NOT NULL,
  rate_dps            REAL,
  position_deg        REAL,
  accel_dps2          REAL,
  following_error_deg REAL,
  fault               TEXT NOT NULL,
  reject              TEXT NOT NULL,
  temperature_c       REAL,
  controller_counter  INTEGER,
  controller_time_us  INTEGER
);
CREATE INDEX table_telemetry_by_run ON table_telemetry (run_id, t_ns);

CREATE TABLE events (
  event_id     INTEGER PRIMARY KEY,
  run_id       INTEGER NOT NULL REFERENCES runs (run_id),
  t_ns         INTEGER NOT NULL,
  sample_index INTEGER,
  kind         TEXT NOT NULL,
  severity     TEXT NOT NULL CHECK (severity IN ('info', 'warning', 'error')),
  message      TEXT NOT NULL,
  details_json TEXT CHECK (details_json IS NULL OR json_valid(details_json))
);
CREATE INDEX events_by_run ON events (run_id, t_ns);

CREATE TABLE analysis_results (
  result_id        INTEGER PRIMARY KEY,
  run_id           INTEGER REFERENCES runs (run_id),
  campaign         TEXT,
  kind             TEXT NOT NULL,
  filter           TEXT,
  segment_index    INTEGER,
  created_at       TEXT NOT NULL,
  software_version TEXT,
  params_json      TEXT NOT NULL CHECK (json_valid(params_json)),
  result_json      TEXT NOT NULL CHECK (json_valid(result_json))
);
CREATE INDEX analysis_results_by_run ON analysis_results (run_id, kind);
)sql";

// Version 2: gaps (frames lost, where, and what the runner did about them) so that analyses can
// respect them; per-segment counts of the gaps in its dwell; what the recorder could not store.
// Existing databases are migrated by their next writer (`fogrig run`, `recover`, `refilter`):
// the v1 runner recorded every gap as a `gap` event with {frames_missed, before_sample}; those
// become rows, with action `extend` inside a dwell (a v1 dwell counted received samples, so a
// gap lengthened it) and `none` outside one. Readers never migrate: they read v1 as it is.
constexpr const char* kV2 = R"sql(
ALTER TABLE runs ADD COLUMN samples_not_stored INTEGER NOT NULL DEFAULT 0;
ALTER TABLE runs ADD COLUMN rows_not_stored INTEGER NOT NULL DEFAULT 0;
ALTER TABLE segments ADD COLUMN dwell_gaps INTEGER NOT NULL DEFAULT 0;
ALTER TABLE segments ADD COLUMN dwell_gap_frames INTEGER NOT NULL DEFAULT 0;

CREATE TABLE gaps (
  run_id            INTEGER NOT NULL REFERENCES runs (run_id),
  gap_index         INTEGER NOT NULL,
  segment_index     INTEGER,
  sample_index      INTEGER NOT NULL,
  frames_missed     INTEGER NOT NULL CHECK (frames_missed > 0),
  device_start_t_ns INTEGER NOT NULL,
  device_end_t_ns   INTEGER NOT NULL,
  t_ns              INTEGER,
  phase             TEXT NOT NULL,
  action            TEXT NOT NULL
                    CHECK (action IN ('continue', 'extend', 'repeat', 'gyro_stall', 'none')),
  PRIMARY KEY (run_id, gap_index)
) WITHOUT ROWID;
CREATE INDEX gaps_by_sample ON gaps (run_id, sample_index);

INSERT INTO gaps (run_id, gap_index, segment_index, sample_index, frames_missed,
                  device_start_t_ns, device_end_t_ns, t_ns, phase, action)
SELECT g.run_id,
       row_number() OVER (PARTITION BY g.run_id ORDER BY g.event_id) - 1,
       (SELECT max(s.segment_index) FROM segments s
         WHERE s.run_id = g.run_id AND s.settle_start_index <= g.sample),
       g.sample, g.frames,
       x.device_t_ns - CAST(round(g.frames * 1e9 / r.gyro_rate_hz) AS INTEGER),
       x.device_t_ns, x.t_ns,
       CASE WHEN d.segment_index IS NOT NULL THEN 'dwell' ELSE 'unknown' END,
       CASE WHEN d.segment_index IS NOT NULL THEN 'extend' ELSE 'none' END
  FROM (SELECT event_id, run_id,
               CAST(json_extract(details_json, '$.before_sample') AS INTEGER) AS sample,
               CAST(json_extract(details_json, '$.frames_missed') AS INTEGER) AS frames
          FROM events
         WHERE kind = 'gap' AND json_valid(details_json)
           AND json_extract(details_json, '$.before_sample') IS NOT NULL
           AND json_extract(details_json, '$.frames_missed') > 0) g
  JOIN runs r ON r.run_id = g.run_id AND r.gyro_rate_hz > 0
  JOIN samples x ON x.run_id = g.run_id AND x.sample_index = g.sample
  LEFT JOIN segments d ON d.run_id = g.run_id AND d.dwell_start_index <= g.sample
       AND (d.dwell_end_index IS NULL OR g.sample < d.dwell_end_index)
       AND d.segment_index = (SELECT max(s.segment_index) FROM segments s
                               WHERE s.run_id = g.run_id AND s.settle_start_index <= g.sample);

UPDATE segments SET
  dwell_gaps = (SELECT count(*) FROM gaps g WHERE g.run_id = segments.run_id
                  AND g.segment_index = segments.segment_index AND g.phase = 'dwell'),
  dwell_gap_frames = (SELECT coalesce(sum(frames_missed), 0) FROM gaps g
                       WHERE g.run_id = segments.run_id
                         AND g.segment_index = segments.segment_index AND g.phase = 'dwell')
 WHERE EXISTS (SELECT 1 FROM gaps g WHERE g.run_id = segments.run_id
                 AND g.segment_index = segments.segment_index);
)sql";

// Version 3: counts kept, not counted (issue 20): what `fogrig show` reports about a run's
// samples, filter values and telemetry is kept beside the run and updated by the recorder (and
// refilter) in the same transaction as the rows it counts, so it is exact after any crash.
// fill_kept_counts() computes them for existing runs from their rows (sample_count and
// last_t_ns too, which counters() used to count), in chunks with progress: a day at 1 kHz
// with four filters is 432 M rows. Readers of an older file keep counting.
constexpr const char* kV3 = R"sql(
ALTER TABLE runs ADD COLUMN first_t_ns INTEGER;
ALTER TABLE runs ADD COLUMN first_device_t_ns INTEGER;
ALTER TABLE runs ADD COLUMN last_device_t_ns INTEGER;
ALTER TABLE runs ADD COLUMN invalid_count INTEGER NOT NULL DEFAULT 0;
ALTER TABLE runs ADD COLUMN suspect_count INTEGER NOT NULL DEFAULT 0;
ALTER TABLE runs ADD COLUMN telemetry_count INTEGER NOT NULL DEFAULT 0;
ALTER TABLE run_filters ADD COLUMN value_count INTEGER NOT NULL DEFAULT 0;
)sql";

// Rows per counting query: a chunk of the clustered key, so progress moves about once a second.
constexpr std::int64_t kCountChunk = 1 << 20;

void fill_kept_counts(SQLite::Database& db, const MigrationProgress& progress) {
  struct Run {
    std::int64_t id = 0, last_index = -1;
    std::vector<std::string> filters;
  };
  std::vector<Run> runs;
  {
    SQLite::Statement q(db,
                        "SELECT run_id, (SELECT max(sample_index) FROM samples s "
                        "WHERE s.run_id = runs.run_id) FROM runs ORDER BY run_id");
    while (q.executeStep())
      runs.push_back({q.getColumn(0).getInt64(),
                      q.getColumn(1).isNull() ? -1 : q.getColumn(1).getInt64(),
                      {}});
  }
  std::int64_t total = 0, done = 0;
  for (auto& r : runs) {
    SQLite::Statement q(db, "SELECT filter FROM run_filters WHERE run_id = ? ORDER BY filter");
    q.bind(1, r.id);
    while (q.executeStep()) r.filters.push_back(q.getColumn(0).getString());
    total += (r.last_index + 1) * static_cast<std::int64_t>(1 + r.filters.size());
  }
  const auto step = [&](std::int64_t rows) {
    done += rows;
    if (progress) progress(done, total);
  };
  SQLite::Statement samples(
      db,
      "SELECT count(*), min(t_ns), max(t_ns), min(device_t_ns), max(device_t_ns), "
      "total(status & 4 = 0), total(suspect) FROM samples "
      "WHERE run_id = ? AND sample_index BETWEEN ? AND ?");
  SQLite::Statement values(db,
                           "SELECT count(*) FROM filtered_samples WHERE run_id = ? AND "
                           "filter = ? AND sample_index BETWEEN ? AND ?");
  for (const auto& r : runs) {
    std::int64_t n = 0, invalid = 0, suspect = 0;
    std::optional<std::int64_t> t0, t1, d0, d1;
    const auto fold = [](std::optional<std::int64_t>& a, const SQLite::Column& c, bool min) {
      if (c.isNull()) return;
      const auto v = c.getInt64();
      a = !a ? v : min ? std::min(*a, v) : std::max(*a, v);
    };
    for (std::int64_t a = 0; a <= r.last_index; a += kCountChunk) {
      samples.reset();
      samples.bind(1, r.id);
      samples.bind(2, a);
      samples.bind(3, a + kCountChunk - 1);
      samples.executeStep();
      n += samples.getColumn(0).getInt64();
      fold(t0, samples.getColumn(1), true);
      fold(t1, samples.getColumn(2), false);
      fold(d0, samples.getColumn(3), true);
      fold(d1, samples.getColumn(4), false);
      invalid += static_cast<std::int64_t>(samples.getColumn(5).getDouble());
      suspect += static_cast<std::int64_t>(samples.getColumn(6).getDouble());
      step(std::min(kCountChunk, r.last_index + 1 - a));
    }
    SQLite::Statement up(db,
                         "UPDATE runs SET sample_count = ?, first_t_ns = ?, last_t_ns = ?, "
                         "first_device_t_ns = ?, last_device_t_ns = ?, invalid_count = ?, "
                         "suspect_count = ?, telemetry_count = (SELECT count(*) FROM "
                         "table_telemetry t WHERE t.run_id = ?8) WHERE run_id = ?8");
    up.bind(1, n);
    bind_opt(up, 2, t0);
    bind_opt(up, 3, t1);
    bind_opt(up, 4, d0);
    bind_opt(up, 5, d1);
    up.bind(6, invalid);
    up.bind(7, suspect);
    up.bind(8, r.id);
    up.exec();
    for (const auto& f : r.filters) {
      std::int64_t count = 0;
      for (std::int64_t a = 0; a <= r.last_index; a += kCountChunk) {
        values.reset();
        values.bind(1, r.id);
        values.bind(2, f);
        values.bind(3, a);
        values.bind(4, a + kCountChunk - 1);
        values.executeStep();
        count += values.getColumn(0).getInt64();
        step(std::min(kCountChunk, r.last_index + 1 - a));
      }
      SQLite::Statement vc(db,
                           "UPDATE run_filters SET value_count = ? WHERE run_id = ? AND "
                           "filter = ?");
      vc.bind(1, count);
      vc.bind(2, r.id);
      vc.bind(3, f);
      vc.exec();
    }
  }
}

constexpr std::array<Migration, 3> kMigrations{
    {{1, kV1, nullptr}, {2, kV2, nullptr}, {3, kV3, fill_kept_counts}}};

}  // namespace

std::span<const Migration> migrations() noexcept {
  return kMigrations;
}

}  // namespace fogrig::rig::store::detail
