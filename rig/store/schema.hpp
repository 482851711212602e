#pragma once
// The run store's schema as an ordered list of migrations; migration N takes a database from
// user_version N-1 to N. docs/schema.md documents the result and must change with it.
#include <SQLiteCpp/Database.h>

#include <span>

#include "fogrig/rig/run_store.hpp"

namespace fogrig::rig::store::detail {

struct Migration {
  int version;      // user_version after it ran
  const char* sql;  // executed in one transaction
  /// Then, in the same transaction: data the SQL cannot fill with progress (nullptr: none).
  void (*fill)(SQLite::Database& db, const MigrationProgress& progress) = nullptr;
};

[[nodiscard]] std::span<const Migration> migrations() noexcept;

}  // namespace fogrig::rig::store::detail
