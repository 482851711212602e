// A run's sample and filter series: streaming and column reads, index lookups, the monitor's
// decimated envelopes, and filter values added after the run (refilter).
#include <SQLiteCpp/Database.h>
#include <SQLiteCpp/Statement.h>
#include <SQLiteCpp/Transaction.h>

#include <cstdint>

#include "bulk_insert.hpp"
#include "fogrig/rig/run_store.hpp"
#include "store_internal.hpp"
#include "store_sql.hpp"

namespace fogrig::rig::store {

using detail::bind_opt;
using detail::bind_text_or_null;
using detail::fail;
using detail::opt_f64;
using detail::opt_i64;
using detail::require_run;
using detail::text;

void RunStore::for_each_sample(RunId run, SampleRange range,
                               const std::function<bool(const Sample&)>& fn) {
  std::lock_guard lk(mutex_);
  require_run(*db_, run);
  SQLite::Statement q(
      *db_,
      "SELECT sample_index, t_ns, device_t_ns, device_seq, status, suspect, rate_dps, "
      "temperature_c FROM samples WHERE run_id = ? AND sample_index BETWEEN ? AND ? "
      "ORDER BY sample_index");
  q.bind(1, static_cast<std::int64_t>(run));
  q.bind(2, static_cast<std::int64_t>(range.first));
  q.bind(3, static_cast<std::int64_t>(range.last));
  Sample s;
  while (q.executeStep()) {
    s.sample_index = q.getColumn(0).getInt64();
    s.t_ns = q.getColumn(1).getInt64();
    s.device_t_ns = q.getColumn(2).getInt64();
    s.device_seq = static_cast<std::uint8_t>(q.getColumn(3).getInt());
    s.status = static_cast<std::uint8_t>(q.getColumn(4).getInt());
    s.suspect = q.getColumn(5).getInt() != 0;
    s.rate_dps = detail::real_or_nan(q.getColumn(6));
    s.temperature_c = detail::real_or_nan(q.getColumn(7));
    if (!fn(s)) break;
  }
}

SampleColumns RunStore::samples(RunId run, SampleRange range) {
  SampleColumns c;
  for_each_sample(run, range, [&c](const Sample& s) {
    c.sample_index.push_back(s.sample_index);
    c.t_ns.push_back(s.t_ns);
    c.device_t_ns.push_back(s.device_t_ns);
    c.device_seq.push_back(s.device_seq);
    c.status.push_back(s.status);
    c.suspect.push_back(s.suspect ? 1 : 0);
    c.rate_dps.push_back(s.rate_dps);
    c.temperature_c.push_back(s.temperature_c);
    return true;
  });
  return c;
}

FilteredColumns RunStore::filtered(RunId run, const std::string& filter, SampleRange range) {
  std::lock_guard lk(mutex_);
  require_run(*db_, run);
  SQLite::Statement q(*db_,
                      "SELECT sample_index, value, flag FROM filtered_samples WHERE run_id = ? AND "
                      "filter = ? AND sample_index BETWEEN ? AND ? ORDER BY sample_index");
  q.bind(1, static_cast<std::int64_t>(run));
  q.bind(2, filter);
  q.bind(3, static_cast<std::int64_t>(range.first));
  q.bind(4, static_cast<std::int64_t>(range.last));
  FilteredColumns c;
  while (q.executeStep()) {
    c.sample_index.push_back(q.getColumn(0).getInt64());
    c.value.push_back(detail::real_or_nan(q.getColumn(1)));
    c.flag.push_back(q.getColumn(2).getInt());
  }
  return c;
}

std::optional<std::int64_t> RunStore::last_sample_index(RunId run) {
  std::lock_guard lk(mutex_);
  require_run(*db_, run);
  SQLite::Statement q(*db_, "SELECT max(sample_index) FROM samples WHERE run_id = ?");
  q.bind(1, static_cast<std::int64_t>(run));
  if (!q.executeStep() || q.getColumn(0).isNull()) return std::nullopt;
  return q.getColumn(0).getInt64();
}

std::optional<std::int64_t> RunStore::first_sample_at(RunId run, std::int64_t t_ns) {
  const auto last = last_sample_index(run);
  if (!last) return std::nullopt;
  std::lock_guard lk(mutex_);
  SQLite::Statement q(*db_, "SELECT t_ns FROM samples WHERE run_id = ? AND sample_index = ?");
  const auto t_at = [&](std::int64_t i) {
    q.reset();
    q.bind(1, static_cast<std::int64_t>(run));
    q.bind(2, i);
    return q.executeStep() ? q.getColumn(0).getInt64() : INT64_MIN;  // holes: treat as early
  };
  if (t_at(*last) < t_ns) return std::nullopt;
  std::int64_t lo = 0, hi = *last;  // invariant: t(hi) >= t_ns
  while (lo < hi) {
    const std::int64_t mid = lo + (hi - lo) / 2;
    if (t_at(mid) >= t_ns)
      hi = mid;
    else
      lo = mid + 1;
  }
  return lo;
}

namespace {
Envelope read_envelope(SQLite::Statement& q, SampleRange range, std::int64_t w, bool with_t) {
  Envelope e;
  e.first = range.first;
  e.bucket_samples = w;
  while (q.executeStep()) {
    e.bucket.push_back(q.getColumn(0).getInt64());
    if (with_t) e.t_ns.push_back(q.getColumn(1).getInt64());
    if (with_t) e.device_t_ns.push_back(q.getColumn(6).getInt64());
    e.count.push_back(q.getColumn(2).getInt64());
    e.min.push_back(detail::real_or_nan(q.getColumn(3)));
    e.max.push_back(detail::real_or_nan(q.getColumn(4)));
    e.mean.push_back(detail::real_or_nan(q.getColumn(5)));
  }
  return e;
}
}  // namespace

namespace {
// The raw rate (filter null) or one filter's values, bucketed by SQLite.
Envelope envelope_query(SQLite::Database& db, RunId run, const std::string* filter,
                        SampleRange range, std::int64_t bucket_samples) {
  if (bucket_samples < 1) fail(store_errc::bad_input, "bucket_samples < 1");
  require_run(db, run);
  SQLite::Statement q(db, filter ? "SELECT (sample_index - ?1) / ?2 AS b, 0, count(value), "
                                   "min(value), max(value), avg(value) FROM filtered_samples "
                                   "WHERE run_id = ?3 AND filter = ?5 AND sample_index "
                                   "BETWEEN ?1 AND ?4 GROUP BY b ORDER BY b"
                                 : "SELECT (sample_index - ?1) / ?2 AS b, min(t_ns), "
                                   "count(rate_dps), min(rate_dps), max(rate_dps), "
                                   "avg(rate_dps), min(device_t_ns) FROM samples WHERE "
                                   "run_id = ?3 AND "
                                   "sample_index BETWEEN ?1 AND ?4 GROUP BY b ORDER BY b");
  q.bind(1, static_cast<std::int64_t>(range.first));
  q.bind(2, bucket_samples);
  q.bind(3, static_cast<std::int64_t>(run));
  q.bind(4, static_cast<std::int64_t>(range.last));
  if (filter) q.bind(5, *filter);
  return read_envelope(q, range, bucket_samples, filter == nullptr);
}
}  // namespace

Envelope RunStore::sample_envelope(RunId run, SampleRange range, std::int64_t bucket_samples) {
  std::lock_guard lk(mutex_);
  return envelope_query(*db_, run, nullptr, range, bucket_samples);
}

Envelope RunStore::filtered_envelope(RunId run, const std::string& filter, SampleRange range,
                                     std::int64_t bucket_samples) {
  std::lock_guard lk(mutex_);
  return envelope_query(*db_, run, &filter, range, bucket_samples);
}

// ---- writing after the run ---------------------------------------------------------------------

void RunStore::add_filtered(RunId run, const FilterInfo& filter,
                            std::span<const FilteredValue> values) {
  std::lock_guard lk(mutex_);
  SQLite::Transaction tx(*db_);
  require_run(*db_, run);
  {
    SQLite::Statement q(*db_, "SELECT 1 FROM run_filters WHERE run_id = ? AND filter = ?");
    q.bind(1, static_cast<std::int64_t>(run));
    q.bind(2, filter.filter);
    if (q.executeStep())
      fail(store_errc::bad_input,
           "run " + std::to_string(run) + " already has a filter '" + filter.filter + "'");
  }
  SQLite::Statement f(
      *db_,
      "INSERT INTO run_filters (run_id, filter, filter_index, type, params_json, source, "
      "created_at) VALUES (?, ?, (SELECT coalesce(max(filter_index) + 1, 0) FROM "
      "run_filters WHERE run_id = ?), ?, ?, ?, ?)");
  f.bind(1, static_cast<std::int64_t>(run));
  f.bind(2, filter.filter);
  f.bind(3, static_cast<std::int64_t>(run));
  f.bind(4, filter.type);
  f.bind(5, filter.params_json.empty() ? std::string("{}") : filter.params_json);
  f.bind(6, filter.source.empty() ? std::string("refilter") : filter.source);
  f.bind(7, utc_now_iso());
  f.exec();
  // The kept count (schema 3): every value given becomes a row.
  SQLite::Statement c(*db_,
                      "UPDATE run_filters SET value_count = ? WHERE run_id = ? AND filter = ?");
  c.bind(1, static_cast<std::int64_t>(values.size()));
  c.bind(2, static_cast<std::int64_t>(run));
  c.bind(3, filter.filter);
  c.exec();
  detail::BulkInsert ins(*db_, detail::kFilteredInsert, detail::kFilteredColumns, run);
  ins.insert(values, [&](detail::RowBinder& st, int i, const FilteredValue& v) {
    detail::bind_filtered(st, i, filter.filter, v);
  });
  tx.commit();
}
}  // namespace fogrig::rig::store
