// Export of a run: one CSV file per table holding the run's rows.
#include <SQLiteCpp/Database.h>
#include <SQLiteCpp/Statement.h>
#include <sqlite3.h>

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
  const fs::path d(dir);
  std::error_code ec;
  if (fs::exists(d, ec)) {
    if (!fs::is_directory(d, ec))
      fail(store_errc::bad_input, "'" + dir + "' exists and is not a directory");
  } else {
    const fs::path parent = d.has_parent_path() ? d.parent_path() : fs::path(".");
    if (!fs::is_directory(parent, ec))
      fail(store_errc::bad_input,
           "cannot create '" + dir + "': '" + parent.string() + "' is not a directory");
    if (!fs::create_directory(d, ec) && ec)
      throw std::system_error(ec, "cannot create '" + dir + "'");
  }
  // Check every target before writing any, so a refused export leaves nothing half-written.
  std::vector<std::string> targets;
  std::vector<const ExportTable*> tables;
  for (const auto& t : kExportTables) {
    if (t.since_version > version_) continue;  // a reader of an older schema: not there
    tables.push_back(&t);
    const std::string path = (d / (std::string(t.name) + ".csv")).string();
    if (!overwrite && fs::exists(path, ec))
      fail(store_errc::export_exists,
           "'" + path + "' exists; remove it, choose another directory, or use --force");
    targets.push_back(path);
  }
  std::vector<ExportedFile> out;
  std::lock_guard lk(mutex_);
  for (std::size_t i = 0; i < targets.size(); ++i) {
    // Write beside the target and rename: a failure never leaves a truncated CSV under its name.
    const std::string partial = targets[i] + ".partial";
    const std::int64_t rows = write_csv(*db_, tables[i]->sql, run, partial);
    fs::rename(partial, targets[i]);
    out.push_back({targets[i], rows});
  }
  return out;
}
}  // namespace fogrig::rig::store
