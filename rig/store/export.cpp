// Export of a run: one CSV file per table holding the run's rows.
#include <SQLiteCpp/Database.h>
#include <SQLiteCpp/Statement.h>
#include <fcntl.h>
#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>

#include <charconv>
#include <filesystem>
#include <fstream>
#include <mutex>

#include "fogrig/rig/run_store.hpp"
#include "store_internal.hpp"

namespace fogrig::rig::store {

using detail::fail;
using detail::require_run;

namespace {

void csv_field(std::string& out, std::string_view s) {
  const bool quote = s.find_first_of(",\"\r\n") != std::string_view::npos;
  if (!quote) {
    out += s;
    return;
  }
  out += '"';
  for (const char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  out += '"';
}

// One table's rows of a run as CSV; returns the row count.
std::int64_t write_csv(SQLite::Database& db, const std::string& sql, RunId run,
                       const std::string& path) {
  SQLite::Statement q(db, sql);
  q.bind(1, static_cast<std::int64_t>(run));
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) throw std::system_error(errno, std::generic_category(), "cannot create '" + path + "'");
  std::string buf;
  const int n = q.getColumnCount();
  for (int c = 0; c < n; ++c) {
    if (c) buf += ',';
    csv_field(buf, q.getColumnName(c));
  }
  buf += '\n';
  std::int64_t rows = 0;
  char num[40];
  while (q.executeStep()) {
    for (int c = 0; c < n; ++c) {
      if (c) buf += ',';
      const SQLite::Column col = q.getColumn(c);
      switch (col.getType()) {
        case SQLITE_INTEGER: {
          const auto r = std::to_chars(num, num + sizeof num, col.getInt64());
          buf.append(num, r.ptr);
          break;
        }
        case SQLITE_FLOAT: {
          const auto r =
              std::to_chars(num, num + sizeof num, col.getDouble());  // shortest round-trip
          buf.append(num, r.ptr);
          break;
        }
        case SQLITE_NULL:
          break;
        default:
          csv_field(buf, col.getString());
          break;
      }
    }
    buf += '\n';
    ++rows;
    if (buf.size() > (1u << 20)) {
      f.write(buf.data(), static_cast<std::streamsize>(buf.size()));
      buf.clear();
    }
  }
  f.write(buf.data(), static_cast<std::streamsize>(buf.size()));
  f.close();
  if (!f) throw std::system_error(errno, std::generic_category(), "error writing '" + path + "'");
  return rows;
}

struct ExportTable {
  const char* name;
  const char* sql;
  int since_version = 1;  ///< the schema version that added the table
};
// Table names are constants: only the run id is a parameter.
constexpr ExportTable kExportTables[] = {
    {"runs", "SELECT * FROM runs WHERE run_id = ?"},
    {"run_filters", "SELECT * FROM run_filters WHERE run_id = ? ORDER BY filter_index"},
    {"segments", "SELECT * FROM segments WHERE run_id = ? ORDER BY segment_index"},
    {"samples", "SELECT * FROM samples WHERE run_id = ? ORDER BY sample_index"},
    {"filtered_samples",
     "SELECT * FROM filtered_samples WHERE run_id = ? ORDER BY filter, sample_index"},
    {"table_telemetry", "SELECT * FROM table_telemetry WHERE run_id = ? ORDER BY t_ns, axis"},
    {"events", "SELECT * FROM events WHERE run_id = ? ORDER BY t_ns, event_id"},
    {"gaps", "SELECT * FROM gaps WHERE run_id = ? ORDER BY gap_index", 2},
    {"analysis_results", "SELECT * FROM analysis_results WHERE run_id = ? ORDER BY result_id"},
};
}  // namespace

// ---- export ------------------------------------------------------------------------------------

std::vector<ExportedFile> RunStore::export_csv(RunId run, const std::string& dir, bool overwrite) {
  namespace fs = std::filesystem;
  {
    std::lock_guard lk(mutex_);
    require_run(*db_, run);
  }
  fs::path d = fs::path(dir).lexically_normal();
  if (d.has_filename() == false && d.has_parent_path()) d = d.parent_path();  // "out/" -> "out"
  std::error_code ec;
  const bool existed = fs::exists(d, ec);
  if (existed && !fs::is_directory(d, ec))
    fail(store_errc::bad_input, "'" + dir + "' exists and is not a directory");
  const fs::path parent = d.has_parent_path() ? d.parent_path() : fs::path(".");
  if (!existed && !fs::is_directory(parent, ec))
    fail(store_errc::bad_input,
         "cannot create '" + dir + "': '" + parent.string() + "' is not a directory");
  // Check every target before writing any, so a refused export leaves nothing half-written.
  std::vector<fs::path> targets;
  std::vector<const ExportTable*> tables;
  for (const auto& t : kExportTables) {
    if (t.since_version > version_) continue;  // a reader of an older schema: not there
    tables.push_back(&t);
    const fs::path path = d / (std::string(t.name) + ".csv");
    if (!overwrite && fs::exists(path, ec))
      fail(store_errc::export_exists,
           "'" + path.string() + "' exists; remove it, choose another directory, or use --force");
    targets.push_back(path);
  }
  // Everything is written into a temporary folder on the same file system (inside DIR when it
  // exists, beside it otherwise) and moved into place only once every file is complete: a
  // database that fails half-way (corrupt pages, I/O error) leaves nothing behind.
  // The name by append, not "." + string: GCC 12's -O3 -Wrestrict false positive (PR105329).
  std::string hidden = ".";
  hidden.append(d.filename().string()).append(".fogrig-export-XXXXXX");
  std::string tmpl = (existed ? d / ".fogrig-export-XXXXXX" : parent / hidden).string();
  if (::mkdtemp(tmpl.data()) == nullptr)
    throw std::system_error(errno, std::generic_category(),
                            "cannot create a temporary folder beside '" + dir + "'");
  const fs::path tmp(tmpl);
  const auto discard = [&tmp] {
    std::error_code ignored;
    fs::remove_all(tmp, ignored);
  };
  // rename(2) that refuses to replace (RENAME_NOREPLACE) unless `replace`.
  const auto place = [](const fs::path& from, const fs::path& to, bool replace) {
    const int rc = replace ? ::rename(from.c_str(), to.c_str())
                           : ::renameat2(AT_FDCWD, from.c_str(), AT_FDCWD, to.c_str(),
                                         RENAME_NOREPLACE);
    if (rc == 0) return;
    if (errno == EEXIST || errno == ENOTEMPTY)
      fail(store_errc::export_exists,
           "'" + to.string() + "' appeared while the export was written; nothing was replaced");
    throw std::system_error(errno, std::generic_category(),
                            "cannot move the export into '" + to.string() + "'");
  };
  std::vector<ExportedFile> out;
  try {
    std::lock_guard lk(mutex_);
    for (std::size_t i = 0; i < targets.size(); ++i) {
      const fs::path staged = tmp / targets[i].filename();
      const std::int64_t rows = write_csv(*db_, tables[i]->sql, run, staged.string());
      out.push_back({targets[i].string(), rows});
    }
    if (!existed) {
      place(tmp, d, false);  // one atomic rename: DIR appears complete or not at all
    } else {
      for (const auto& t : targets) place(tmp / t.filename(), t, overwrite);
      fs::remove(tmp, ec);
    }
  } catch (...) {
    discard();
    throw;
  }
  return out;
}
}  // namespace fogrig::rig::store
