#pragma once
// SQL helpers shared by the store's translation units: binding optionals and reading nullable
// columns, and the row binders of the bulk tables (the recorder and add_filtered share them).
#include <SQLiteCpp/Column.h>
#include <SQLiteCpp/Database.h>
#include <SQLiteCpp/Exception.h>
#include <SQLiteCpp/Statement.h>
#include <sqlite3.h>

#include <cmath>
#include <cstdint>
#include <optional>
#include <string>

#include "fogrig/rig/store_types.hpp"

namespace fogrig::rig::store::detail {

/// Ends a running run inside the caller's transaction (RunStore::finish_run and the recorder's
/// final commit). Throws store_errc::unknown_run / bad_input.
void finish_run_in(SQLite::Database& db, RunId run, RunStatus status, const std::string& reason);

inline void bind_opt(SQLite::Statement& st, int i, const std::optional<std::int64_t>& v) {
  if (v)
    st.bind(i, static_cast<std::int64_t>(*v));
  else
    st.bind(i);
}
inline void bind_opt(SQLite::Statement& st, int i, const std::optional<double>& v) {
  if (v && std::isfinite(*v))
    st.bind(i, *v);
  else
    st.bind(i);
}
inline void bind_opt(SQLite::Statement& st, int i, const std::optional<int>& v) {
  if (v)
    st.bind(i, static_cast<std::int64_t>(*v));
  else
    st.bind(i);
}
/// Text, or NULL for "".
inline void bind_text_or_null(SQLite::Statement& st, int i, const std::string& v) {
  if (v.empty())
    st.bind(i);
  else
    st.bind(i, v);
}
/// A double, or NULL when not finite (SQLite would store NaN as NULL anyway; be explicit).
inline void bind_real(SQLite::Statement& st, int i, double v) {
  if (std::isfinite(v))
    st.bind(i, v);
  else
    st.bind(i);
}

inline std::optional<std::int64_t> opt_i64(const SQLite::Column& c) {
  if (c.isNull()) return std::nullopt;
  return c.getInt64();
}
inline std::optional<double> opt_f64(const SQLite::Column& c) {
  if (c.isNull()) return std::nullopt;
  return c.getDouble();
}
inline std::string text(const SQLite::Column& c) {
  return c.isNull() ? std::string{} : c.getString();
}
inline double real_or_nan(const SQLite::Column& c) {
  return c.isNull() ? std::nan("") : c.getDouble();
}

/// The row binders' view of a statement: the raw handle (one bind is a handful of instructions;
/// the writer makes millions a second) and failures thrown as SQLite::Exception.
class RowBinder {
 public:
  RowBinder(SQLite::Database& db, sqlite3_stmt* st) : db_(db), st_(st) {}
  void i64(int i, std::int64_t v) { check(sqlite3_bind_int64(st_, i, v)); }
  /// A double, or NULL when not finite (SQLite would store NaN as NULL anyway; be explicit).
  void real(int i, double v) {
    check(std::isfinite(v) ? sqlite3_bind_double(st_, i, v) : sqlite3_bind_null(st_, i));
  }
  /// Bound without a copy: `v` must outlive the statement's execution.
  void text_no_copy(int i, const std::string& v) {
    check(sqlite3_bind_text(st_, i, v.data(), static_cast<int>(v.size()), SQLITE_STATIC));
  }

 private:
  void check(int rc) {
    if (rc != SQLITE_OK) throw SQLite::Exception(db_.getHandle(), rc);
  }
  SQLite::Database& db_;
  sqlite3_stmt* st_;
};

// Row binders: the column lists below and in the INSERT heads must agree. The run (the first
// column) is bound by BulkInsert; a binder binds the rest of a row from parameter `i` on.
inline constexpr const char* kSamplesInsert =
    "INSERT INTO samples (run_id, sample_index, t_ns, device_seq, device_t_ns, rate_dps, status, "
    "temperature_c, suspect) VALUES ";
inline constexpr int kSamplesColumns = 9;
inline void bind_sample(RowBinder& b, int i, const Sample& s) {
  b.i64(i, s.sample_index);
  b.i64(i + 1, s.t_ns);
  b.i64(i + 2, s.device_seq);
  b.i64(i + 3, s.device_t_ns);
  b.real(i + 4, s.rate_dps);  // a non-finite value off the wire is NULL, never a failed batch
  b.i64(i + 5, s.status);
  b.real(i + 6, s.temperature_c);
  b.i64(i + 7, s.suspect ? 1 : 0);
}

inline constexpr const char* kFilteredInsert =
    "INSERT INTO filtered_samples (run_id, filter, sample_index, value, flag) VALUES ";
inline constexpr int kFilteredColumns = 5;
/// `filter` must outlive the statement's execution (bound without a copy).
inline void bind_filtered(RowBinder& b, int i, const std::string& filter, const FilteredValue& v) {
  b.text_no_copy(i, filter);
  b.i64(i + 1, v.sample_index);
  b.real(i + 2, v.value);
  b.i64(i + 3, v.flag);
}

}  // namespace fogrig::rig::store::detail
