#pragma once
// Multi-row INSERT: one prepared statement binding `rows_per_statement` rows at a time, plus a
// single-row statement for the tail. SQLite's per-statement cost (VDBE setup, b-tree seek)
// dominates single-row inserts; 256 rows a statement is what reaches the ingest target
// (BENCHMARKS.md). Values are always bound, never formatted into SQL.
#include <SQLiteCpp/Database.h>
#include <SQLiteCpp/Statement.h>

#include <span>
#include <string>

namespace fogrig::rig::store::detail {

class BulkInsert {
 public:
  /// `head` is "INSERT INTO t (a, b, c) VALUES "; `columns` the number of values a row binds.
  BulkInsert(SQLite::Database& db, const std::string& head, int columns,
             int rows_per_statement = 256)
      : columns_(columns),
        rows_(rows_per_statement),
        multi_(db, head + placeholders(columns, rows_per_statement)),
        single_(db, head + placeholders(columns, 1)) {}

  /// Inserts `rows`; `bind(stmt, first_index, row)` binds one row's values from parameter
  /// `first_index` (1-based) on.
  template <class T, class Bind>
  void insert(std::span<const T> rows, Bind&& bind) {
    // A statement kept from an earlier batch may have failed mid-step (a full disk): start clean.
    multi_.tryReset();
    single_.tryReset();
    std::size_t i = 0;
    const auto r = static_cast<std::size_t>(rows_);
    for (; rows.size() - i >= r; i += r) {
      for (std::size_t k = 0; k < r; ++k)
        bind(multi_, static_cast<int>(k) * columns_ + 1, rows[i + k]);
      multi_.exec();
      multi_.reset();
    }
    for (; i < rows.size(); ++i) {
      bind(single_, 1, rows[i]);
      single_.exec();
      single_.reset();
    }
  }

 private:
  static std::string placeholders(int columns, int rows) {
    std::string one = "(";
    for (int c = 0; c < columns; ++c) one += c == 0 ? "?" : ",?";
    one += ")";
    std::string all;
    all.reserve(static_cast<std::size_t>(rows) * (one.size() + 1));
    for (int r = 0; r < rows; ++r) {
      if (r > 0) all += ',';
      all += one;
    }
    return all;
  }

  int columns_;
  int rows_;
  SQLite::Statement multi_;
  SQLite::Statement single_;
};

}  // namespace fogrig::rig::store::detail
