#pragma once
// Multi-row INSERT: prepared statements binding 1024, 128, 16 and 1 rows at a time, each used for
// as many whole groups as the rows left allow. SQLite's per-statement cost (VDBE setup, b-tree
// seek) dominates single-row inserts: 1024 rows a statement is what reaches the ingest target
// (BENCHMARKS.md), and the smaller sizes keep a live run's small batches (a few hundred rows
// every commit interval) off the one-row statement. Each size is prepared on first use. Values
// are always bound, never formatted into SQL.
#include <SQLiteCpp/Database.h>
#include <SQLiteCpp/Statement.h>

#include <array>
#include <memory>
#include <span>
#include <string>

namespace fogrig::rig::store::detail {

class BulkInsert {
 public:
  /// `head` is "INSERT INTO t (a, b, c) VALUES "; `columns` the number of values a row binds.
  /// 1024 rows of at most 31 columns stay under SQLite's 32 766 parameters.
  BulkInsert(SQLite::Database& db, std::string head, int columns)
      : db_(db), head_(std::move(head)), columns_(columns) {}

  /// Inserts `rows`; `bind(stmt, first_index, row)` binds one row's values from parameter
  /// `first_index` (1-based) on.
  template <class T, class Bind>
  void insert(std::span<const T> rows, Bind&& bind) {
    std::size_t i = 0;
    for (std::size_t k = 0; k < kSizes.size(); ++k) {
      const std::size_t size = kSizes[k];
      if (rows.size() - i < size) continue;
      SQLite::Statement& st = statement(k);
      // Kept from an earlier batch, it may have failed mid-step (a full disk): start clean.
      st.tryReset();
      for (; rows.size() - i >= size; i += size) {
        for (std::size_t r = 0; r < size; ++r)
          bind(st, static_cast<int>(r) * columns_ + 1, rows[i + r]);
        st.exec();
        st.reset();
      }
    }
  }

 private:
  static constexpr std::array<std::size_t, 4> kSizes{1024, 128, 16, 1};

  SQLite::Statement& statement(std::size_t k) {
    if (!statements_[k])
      statements_[k] =
          std::make_unique<SQLite::Statement>(db_, head_ + placeholders(columns_, kSizes[k]));
    return *statements_[k];
  }

  static std::string placeholders(int columns, std::size_t rows) {
    std::string one = "(";
    for (int c = 0; c < columns; ++c) one += c == 0 ? "?" : ",?";
    one += ")";
    std::string all;
    all.reserve(rows * (one.size() + 1));
    for (std::size_t r = 0; r < rows; ++r) {
      if (r > 0) all += ',';
      all += one;
    }
    return all;
  }

  SQLite::Database& db_;
  std::string head_;
  int columns_;
  std::array<std::unique_ptr<SQLite::Statement>, kSizes.size()> statements_;
};

}  // namespace fogrig::rig::store::detail
