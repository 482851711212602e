#pragma once
// Multi-row INSERT: prepared statements binding 1024, 128, 16 and 1 rows at a time, each used for
// as many whole groups as the rows left allow. SQLite's per-statement cost (VDBE setup, b-tree
// seek) dominates single-row inserts: 1024 rows a statement is what reaches the ingest target
// (BENCHMARKS.md), and the smaller sizes keep a live run's small batches (a few hundred rows
// every commit interval) off the one-row statement. Each size is prepared on first use.
//
// The first column is the run, the same in every row: all rows name parameter ?1, bound once
// when the statement is prepared (sqlite3_reset keeps bindings). Values are always bound, never
// formatted into SQL.
#include <SQLiteCpp/Database.h>
#include <SQLiteCpp/Exception.h>
#include <sqlite3.h>

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>

#include "store_sql.hpp"

namespace fogrig::rig::store::detail {

class BulkInsert {
 public:
  /// `head` is "INSERT INTO t (run_id, b, c) VALUES "; `columns` counts run_id. 1024 rows of at
  /// most 32 columns stay under SQLite's 32 766 parameters.
  BulkInsert(SQLite::Database& db, std::string head, int columns, std::int64_t run)
      : db_(db), head_(std::move(head)), columns_(columns), run_(run) {}

  /// Inserts `rows`; `bind(binder, first_index, row)` binds one row's values after the run, from
  /// parameter `first_index` on. Throws SQLite::Exception.
  template <class T, class Bind>
  void insert(std::span<const T> rows, Bind&& bind) {
    std::size_t i = 0;
    for (std::size_t k = 0; k < kSizes.size(); ++k) {
      const std::size_t size = kSizes[k];
      if (rows.size() - i < size) continue;
      sqlite3_stmt* st = statement(k);
      // Kept from an earlier batch, it may have failed mid-step (a full disk): start clean.
      (void)sqlite3_reset(st);
      RowBinder b(db_, st);
      const int per_row = columns_ - 1;
      for (; rows.size() - i >= size; i += size) {
        for (std::size_t r = 0; r < size; ++r)
          bind(b, static_cast<int>(r) * per_row + 2, rows[i + r]);
        if (const int rc = sqlite3_step(st); rc != SQLITE_DONE) {
          SQLite::Exception e(db_.getHandle(), rc);  // the message before reset clears it
          (void)sqlite3_reset(st);
          throw e;
        }
        (void)sqlite3_reset(st);
      }
    }
  }

 private:
  static constexpr std::array<std::size_t, 4> kSizes{1024, 128, 16, 1};
  struct Finalize {
    void operator()(sqlite3_stmt* st) const noexcept { (void)sqlite3_finalize(st); }
  };

  // The raw C API here: SQLiteCpp does not expose its statement handle, and a bind through its
  // wrapper costs a call more per value (the writer binds millions a second).
  sqlite3_stmt* statement(std::size_t k) {
    if (!statements_[k]) {
      const std::string sql = head_ + placeholders(columns_, kSizes[k]);
      sqlite3_stmt* raw = nullptr;
      const int rc = sqlite3_prepare_v3(db_.getHandle(), sql.c_str(), static_cast<int>(sql.size()),
                                        SQLITE_PREPARE_PERSISTENT, &raw, nullptr);
      std::unique_ptr<sqlite3_stmt, Finalize> st(raw);
      if (rc != SQLITE_OK) throw SQLite::Exception(db_.getHandle(), rc);
      RowBinder(db_, st.get()).i64(1, run_);
      statements_[k] = std::move(st);
    }
    return statements_[k].get();
  }

  // "(?1,?,?),(?1,?,?)": a bare ? takes the number after the largest so far, so row r's own
  // values are parameters 2 + r * (columns - 1) on.
  static std::string placeholders(int columns, std::size_t rows) {
    std::string one = "(?1";
    for (int c = 1; c < columns; ++c) one += ",?";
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
  std::int64_t run_;
  std::array<std::unique_ptr<sqlite3_stmt, Finalize>, kSizes.size()> statements_;
};

}  // namespace fogrig::rig::store::detail
