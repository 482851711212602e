#pragma once
// Test helper: turns a run database of the current schema back into an older one, as an older
// fogrig wrote it, to test that readers read it and writers (`fogrig migrate`) migrate it.
#include <SQLiteCpp/Database.h>

#include <string>

namespace fogrig::test {

/// Schema 3 -> 2: drops the kept counts (docs/schema.md, "Migrations").
inline void downgrade_to_v2(SQLite::Database& db) {
  for (const char* c : {"runs DROP COLUMN first_t_ns", "runs DROP COLUMN first_device_t_ns",
                        "runs DROP COLUMN last_device_t_ns", "runs DROP COLUMN invalid_count",
                        "runs DROP COLUMN suspect_count", "runs DROP COLUMN telemetry_count",
                        "run_filters DROP COLUMN value_count"})
    db.exec(std::string("ALTER TABLE ") + c);
  db.exec("PRAGMA user_version = 2");
}

}  // namespace fogrig::test
