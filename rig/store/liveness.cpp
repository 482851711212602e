// Whether a run's writer still runs (host, boot id, pid and its start time from /proc), and
// recover(): runs left `running` by a dead writer become `interrupted`.
#include <SQLiteCpp/Database.h>
#include <SQLiteCpp/Statement.h>
#include <SQLiteCpp/Transaction.h>
#include <unistd.h>

#include <fstream>
#include <sstream>

#include "fogrig/rig/run_store.hpp"
#include "store_internal.hpp"

namespace fogrig::rig::store {
namespace {

std::string read_first_line(const std::string& path) {
  std::ifstream f(path);
  std::string line;
  if (f) std::getline(f, line);
  return line;
}

// /proc/PID/stat: "pid (comm) state ... starttime(22)": comm may hold spaces and parentheses,
// so fields are counted from the last ')'.
struct ProcStat {
  char state = '?';
  std::int64_t start_time = 0;
};
std::optional<ProcStat> proc_stat(std::int64_t pid) {
  const std::string line = read_first_line("/proc/" + std::to_string(pid) + "/stat");
  const auto close = line.rfind(')');
  if (close == std::string::npos) return std::nullopt;
  std::istringstream in(line.substr(close + 1));
  ProcStat st;
  in >> st.state;
  std::string field;
  for (int i = 4; i <= 21 && in >> field; ++i) {
  }
  in >> st.start_time;
  if (!in) return std::nullopt;
  return st;
}

std::string host_name() {
  char buf[256] = {};
  if (gethostname(buf, sizeof buf - 1) != 0) return "unknown";
  return buf;
}
}  // namespace

WriterIdentity current_writer() {
  WriterIdentity w;
  w.host = host_name();
  w.pid = static_cast<std::int64_t>(getpid());
  w.boot_id = read_first_line("/proc/sys/kernel/random/boot_id");
  if (auto st = proc_stat(w.pid)) w.start_time = st->start_time;
  return w;
}

Liveness writer_liveness(const WriterIdentity& w) {
  if (w.host != host_name()) return Liveness::unknown;
  const std::string boot = read_first_line("/proc/sys/kernel/random/boot_id");
  if (!w.boot_id.empty() && !boot.empty() && w.boot_id != boot) return Liveness::dead;  // rebooted
  if (w.pid <= 0) return Liveness::dead;
  const auto st = proc_stat(w.pid);
  if (!st) return Liveness::dead;
  if (st->state == 'Z' || st->state == 'X') return Liveness::dead;
  if (w.start_time != 0 && st->start_time != w.start_time) return Liveness::dead;  // pid reused
  return Liveness::alive;
}
RecoverReport RunStore::recover(const std::function<Liveness(const WriterIdentity&)>& liveness) {
  RecoverReport report;
  std::lock_guard lk(mutex_);
  std::vector<RunInfo> running;
  {
    SQLite::Statement q(*db_, "SELECT " + detail::run_columns(version_) +
                                  " FROM runs WHERE status = 'running' ORDER BY run_id");
    while (q.executeStep()) running.push_back(detail::read_run(q));
  }
  for (const RunInfo& r : running) {
    const Liveness l = liveness(r.writer);
    if (l == Liveness::alive) {
      report.still_running.push_back(r.run_id);
      continue;
    }
    if (l == Liveness::unknown) {
      report.unknown_writer.push_back(r.run_id);
      continue;
    }
    const std::string reason = "the writer (pid " + std::to_string(r.writer.pid) + " on " +
                               r.writer.host + ") died; " + std::to_string(r.sample_count) +
                               " samples were committed; marked by recover at " + utc_now_iso();
    SQLite::Transaction tx(*db_);
    // The run ended, as far as the data go, at its last committed sample.
    SQLite::Statement up(*db_,
                         "UPDATE runs SET status = 'interrupted', status_reason = ?, "
                         "ended_at = strftime('%Y-%m-%dT%H:%M:%fZ', started_at, "
                         "'+' || (coalesce(last_t_ns, 0) / 1e9) || ' seconds') "
                         "WHERE run_id = ? AND status = 'running'");
    up.bind(1, reason);
    up.bind(2, static_cast<std::int64_t>(r.run_id));
    if (up.exec() == 0) continue;  // another recover got there first
    SQLite::Statement seg(
        *db_, "UPDATE segments SET status = 'interrupted' WHERE run_id = ? AND status = 'open'");
    seg.bind(1, static_cast<std::int64_t>(r.run_id));
    seg.exec();
    SQLite::Statement ev(*db_,
                         "INSERT INTO events (run_id, t_ns, sample_index, kind, severity, message) "
                         "VALUES (?, ?, ?, 'interrupted', 'error', ?)");
    ev.bind(1, static_cast<std::int64_t>(r.run_id));
    ev.bind(2, static_cast<std::int64_t>(r.last_t_ns.value_or(0)));
    if (r.sample_count > 0)
      ev.bind(3, static_cast<std::int64_t>(r.sample_count - 1));
    else
      ev.bind(3);
    ev.bind(4, reason);
    ev.exec();
    tx.commit();
    report.interrupted.push_back({r.run_id, r.sample_count, reason});
  }
  return report;
}
}  // namespace fogrig::rig::store
