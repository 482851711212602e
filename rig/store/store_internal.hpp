#pragma once
// What the run store's translation units share: database.cpp (opening, schema, errors),
// runs.cpp (runs and their small tables), samples.cpp (sample and filter series),
// export.cpp (CSV), liveness.cpp (writers' liveness, recover). Not part of the public API.
#include <SQLiteCpp/Database.h>
#include <SQLiteCpp/Statement.h>

#include <string>

#include "fogrig/rig/store_types.hpp"

namespace fogrig::rig::store::detail {

[[noreturn]] void fail(store_errc e, const std::string& what);
[[nodiscard]] bool run_exists(SQLite::Database& db, RunId run);
/// Throws store_errc::unknown_run.
void require_run(SQLite::Database& db, RunId run);
/// The column list read_run() reads, for a database of schema `version`.
[[nodiscard]] std::string run_columns(int version);
/// One row of `SELECT run_columns(...) FROM runs`.
[[nodiscard]] RunInfo read_run(SQLite::Statement& q);

}  // namespace fogrig::rig::store::detail
