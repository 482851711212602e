// The run store's database: opening (writers and read-only readers), the schema's migrations,
// integrity checks and the store's error category.
#include <SQLiteCpp/Database.h>
#include <SQLiteCpp/Statement.h>
#include <sqlite3.h>

#include <filesystem>
#include <mutex>

#include "fogrig/rig/run_store.hpp"
#include "schema.hpp"
#include "store_internal.hpp"

namespace fogrig::rig::store {

void detail::fail(store_errc e, const std::string& what) {
  throw std::system_error(make_error_code(e), what);
}

namespace {
using detail::fail;

class StoreCategory : public std::error_category {
 public:
  const char* name() const noexcept override { return "fogrig.store"; }
  std::string message(int c) const override {
    switch (static_cast<store_errc>(c)) {
      case store_errc::missing_database:
        return "no such run database";
      case store_errc::not_a_run_database:
        return "not a fogrig run database";
      case store_errc::schema_too_new:
        return "database schema newer than this fogrig";
      case store_errc::unknown_run:
        return "no such run";
      case store_errc::bad_input:
        return "invalid request";
      case store_errc::export_exists:
        return "export would overwrite a file";
    }
    return "store error";
  }
};

}  // namespace

const std::error_category& store_category() noexcept {
  static const StoreCategory c;
  return c;
}
std::error_code make_error_code(store_errc e) noexcept {
  return {static_cast<int>(e), store_category()};
}

// ---- opening, schema -------------------------------------------------------------------------

RunStore::RunStore(const std::string& path, Open mode, MigrationProgress progress) : path_(path) {
  open(mode, progress);
}

RunStore::~RunStore() {
  if (read_only_ && db_) close_reader();
}

void RunStore::close_reader() noexcept {
  // The last connection to close a WAL database checkpoints the log into the file (and then
  // deletes it). A reader must not: a dead writer's log, or the tail of one that closed while
  // we read, stays where it is, and the file's bytes stay as they were. Only a log of 0 bytes
  // (made by this reader's open; nothing was ever written to it) may go, as SQLite does.
  std::error_code ec;
  const auto wal_size = std::filesystem::file_size(path_ + "-wal", ec);
  if (ec || wal_size > 0)
    (void)sqlite3_db_config(db_->getHandle(), SQLITE_DBCONFIG_NO_CKPT_ON_CLOSE, 1, nullptr);
  db_.reset();
}

void RunStore::set_abort_flag(const std::atomic<bool>* flag) {
  // SQLite calls the progress handler every N virtual-machine steps of a running statement; a
  // non-zero return aborts it with SQLITE_INTERRUPT. Unlike sqlite3_interrupt, it also stops
  // the statements a request starts after the flag went up.
  std::lock_guard l(mutex_);
  sqlite3_progress_handler(
      db_->getHandle(), flag ? 1000 : 0,
      [](void* f) -> int {
        return static_cast<const std::atomic<bool>*>(f)->load(std::memory_order_relaxed) ? 1 : 0;
      },
      const_cast<std::atomic<bool>*>(flag));
}

void RunStore::open(Open mode, const MigrationProgress& progress) {
  // SQLite's memory statistics take a global mutex on every allocation; fogrig never reads
  // them. Only possible before SQLite initialises; if something else did first, nothing changes.
  static std::once_flag memstatus_off;
  std::call_once(memstatus_off, [] { (void)sqlite3_config(SQLITE_CONFIG_MEMSTATUS, 0); });
  const bool memory = path_ == ":memory:";
  read_only_ = mode == Open::read_only && !memory;
  if (!memory) {
    std::error_code ec;
    const auto st = std::filesystem::status(path_, ec);
    if (mode != Open::create && !std::filesystem::exists(st))
      fail(store_errc::missing_database, "no run database at '" + path_ + "'");
    if (std::filesystem::is_directory(st))
      fail(store_errc::not_a_run_database, "'" + path_ + "' is a directory, not a run database");
    // SQLite reads an empty file as an empty database; a reader must not make it one.
    if (mode != Open::create && std::filesystem::is_regular_file(st) &&
        std::filesystem::file_size(path_, ec) == 0 && !ec)
      fail(store_errc::not_a_run_database,
           "'" + path_ + "' is an empty file, not a fogrig run database (`fogrig run --db " +
               path_ + "` records into it)");
  }
  int flags = SQLite::OPEN_NOMUTEX | SQLite::OPEN_READWRITE;  // our mutex_ serialises use
  if (mode == Open::create) flags |= SQLite::OPEN_CREATE;
  if (read_only_) {
    // A reader's connection is read-write only so that, as the last connection to close, it
    // may remove the empty write-ahead log and index it made (see close_reader()); query_only
    // refuses every write through it. Where the file cannot be written, it is opened read-only.
    try {
      db_ = std::make_unique<SQLite::Database>(path_, flags, 5000);
    } catch (const SQLite::Exception&) {
      db_ = std::make_unique<SQLite::Database>(path_, SQLite::OPEN_NOMUTEX | SQLite::OPEN_READONLY,
                                               5000);
    }
    db_->exec("PRAGMA query_only = 1");
  } else {
    db_ = std::make_unique<SQLite::Database>(path_, flags, 5000);
  }
  try {
    const int app = db_->execAndGet("PRAGMA application_id").getInt();
    const int version = db_->execAndGet("PRAGMA user_version").getInt();
    const int tables = db_->execAndGet("SELECT count(*) FROM sqlite_schema").getInt();
    if ((app != 0 && app != kApplicationId) || (app == 0 && tables > 0))
      fail(store_errc::not_a_run_database,
           "'" + path_ + "' is a SQLite database but not a fogrig run database");
    if (read_only_ && (app == 0 || version < 1))
      fail(store_errc::not_a_run_database,
           "'" + path_ + "' is an empty SQLite database, not a fogrig run database");
    if (version > kSchemaVersion)
      fail(store_errc::schema_too_new, "'" + path_ + "' has schema version " +
                                           std::to_string(version) + ", newer than this fogrig's " +
                                           std::to_string(kSchemaVersion) +
                                           "; use a newer fogrig to read it");
    version_ = version;
    if (tables == 0 && !memory && !read_only_)
      db_->exec("PRAGMA page_size = 65536");  // only before the first table
  } catch (const SQLite::Exception& e) {
    if (e.getErrorCode() == SQLITE_NOTADB)
      fail(store_errc::not_a_run_database, "'" + path_ + "' is not a SQLite database");
    throw;
  }
  if (read_only_) {
    // Per-connection settings only: nothing here writes to the file.
    db_->exec("PRAGMA temp_store = MEMORY");
    db_->exec("PRAGMA cache_size = -8192");
    return;
  }
  if (!memory) db_->exec("PRAGMA journal_mode = WAL");
  // NORMAL in WAL mode: a commit survives a crash or SIGKILL of fogrig (it is in the WAL file);
  // only a power loss can undo the last commits, never corrupt the file.
  db_->exec("PRAGMA synchronous = NORMAL");
  db_->exec("PRAGMA temp_store = MEMORY");
  // 8 MiB holds the dirty pages of a full 65 536-row commit several times over; the writer only
  // appends, so a bigger cache buys nothing and costs its first touch: a fresh 32 MiB cache was
  // 8 192 page faults, ~0.15 s of the writer's time per run on a VM (BENCHMARKS.md, ingest).
  db_->exec("PRAGMA cache_size = -8192");
  migrate(progress);
}

void RunStore::migrate(const MigrationProgress& progress) {
  const auto all = detail::migrations();
  // Up to date (the usual case): no write lock at all.
  if (db_->execAndGet("PRAGMA user_version").getInt() >= all.back().version) {
    version_ = all.back().version;
    return;
  }
  for (const auto& m : all) {
    // IMMEDIATE: a second process opening the same new file waits here, then sees the version.
    db_->exec("BEGIN IMMEDIATE");
    try {
      const int version = db_->execAndGet("PRAGMA user_version").getInt();
      if (version < m.version) {
        db_->exec(m.sql);
        if (m.fill) m.fill(*db_, progress);
        db_->exec("PRAGMA user_version = " + std::to_string(m.version));
        db_->exec("PRAGMA application_id = " + std::to_string(kApplicationId));
      }
      db_->exec("COMMIT");
    } catch (...) {
      db_->exec("ROLLBACK");
      throw;
    }
  }
  version_ = all.back().version;
}

int RunStore::schema_version() {
  std::lock_guard lk(mutex_);
  return db_->execAndGet("PRAGMA user_version").getInt();
}

std::string RunStore::integrity_check() {
  std::lock_guard lk(mutex_);
  SQLite::Statement q(*db_, "PRAGMA integrity_check");
  std::string out;
  while (q.executeStep()) out.append(out.empty() ? "" : "\n").append(q.getColumn(0).getString());
  return out;
}
}  // namespace fogrig::rig::store
