#include "fogrig/rig/run_recorder.hpp"

#include <SQLiteCpp/Database.h>
#include <SQLiteCpp/Statement.h>
#include <SQLiteCpp/Transaction.h>
#include <sqlite3.h>

#include <nlohmann/json.hpp>

#include <time.h>

#include <algorithm>
#include <optional>

#include "bulk_insert.hpp"
#include "fogrig/protocols/turntable_map.hpp"
#include "store_sql.hpp"

namespace fogrig::rig::store {

namespace {

std::chrono::microseconds thread_cpu() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return std::chrono::microseconds(static_cast<std::int64_t>(ts.tv_sec) * 1000000 +
                                   ts.tv_nsec / 1000);
}

struct FilteredRow {
  std::size_t filter;
  FilteredValue v;
};

struct SegmentOp {
  enum class Kind : std::uint8_t { begin, dwell_start, dwell_end, end } kind;
  std::int64_t segment = 0;
  SegmentStart start;  // begin
  std::int64_t sample_index = 0;
  std::int64_t t_ns = 0;
  SegmentStatus status = SegmentStatus::open;
};

// What a queued row costs in memory (the batch vectors' elements, plus an event's texts).
std::size_t event_bytes(const Event& e) {
  return sizeof(Event) + e.kind.capacity() + e.message.capacity() + e.details_json.capacity();
}
std::size_t gap_bytes(const Gap& g) {
  return sizeof(Gap) + g.phase.capacity() + g.action.capacity();
}

bool is_lock_error(const SQLite::Exception& e) {
  const int primary = e.getErrorCode() & 0xff;
  return primary == SQLITE_BUSY || primary == SQLITE_LOCKED;
}

}  // namespace

struct RunRecorder::Batch {
  std::vector<Sample> samples;
  std::vector<FilteredRow> filtered;
  std::vector<TableTelemetry> telemetry;
  std::vector<Event> events;
  std::vector<Gap> gaps;
  std::vector<SegmentOp> segment_ops;
  std::optional<std::pair<RunStatus, std::string>> finish;
  std::int64_t samples_not_stored = 0, rows_not_stored = 0;  // with finish
  std::optional<Event> lock_note;  // set by the writer when this commit waited for a lock
  std::size_t rows = 0;  // samples + filtered + telemetry + events + gaps
  std::size_t bytes = 0;
  std::uint64_t seq = 0;
  std::vector<FilteredRow> scratch;  // the writer's, for grouping filtered rows

  [[nodiscard]] bool empty() const noexcept { return rows == 0 && segment_ops.empty() && !finish; }
  void clear() {
    samples.clear();
    filtered.clear();
    telemetry.clear();
    events.clear();
    gaps.clear();
    segment_ops.clear();
    finish.reset();
    lock_note.reset();
    samples_not_stored = rows_not_stored = 0;
    rows = 0;
    bytes = 0;
    seq = 0;
  }
};

class RunRecorder::Checkpointer {
 public:
  /// SQLite's own automatic checkpoint threshold, restored when recording ends.
  static constexpr int kAutoCheckpointFrames = 1000;

  Checkpointer(RunStore& store, int threshold_frames)
      : threshold_(threshold_frames),
        store_(store),
        db_(store.path(), SQLite::OPEN_READWRITE | SQLite::OPEN_NOMUTEX, 5000) {
    {
      // Replaces the automatic checkpoint on the store's connection with a request to us.
      std::lock_guard lk(store_.mutex_);
      sqlite3_wal_hook(store_.db_->getHandle(), &Checkpointer::hook, this);
    }
    thread_ = std::thread([this] { loop(); });
  }
  ~Checkpointer() {
    {
      std::lock_guard lk(mutex_);
      stop_ = true;
    }
    cv_.notify_all();
    thread_.join();
    std::lock_guard lk(store_.mutex_);
    sqlite3_wal_autocheckpoint(store_.db_->getHandle(), kAutoCheckpointFrames);  // back to SQLite's
  }
  Checkpointer(const Checkpointer&) = delete;
  Checkpointer& operator=(const Checkpointer&) = delete;

  [[nodiscard]] std::uint64_t count() const {
    std::lock_guard lk(mutex_);
    return done_;
  }

 private:
  // Called by SQLite on the committing thread (store mutex held): only signals.
  static int hook(void* self, sqlite3*, const char*, int frames) {
    auto* c = static_cast<Checkpointer*>(self);
    if (frames >= c->threshold_) {
      {
        std::lock_guard lk(c->mutex_);
        c->requested_ = true;
      }
      c->cv_.notify_one();
    }
    return SQLITE_OK;
  }
  void loop() {
    std::unique_lock lk(mutex_);
    for (;;) {
      cv_.wait(lk, [&] { return stop_ || requested_; });
      if (stop_) return;
      requested_ = false;
      lk.unlock();
      // PASSIVE: copies what it can without blocking the writer or readers; a busy file is
      // simply tried again at the next request. (Through SQL: with Debian's SQLite 3.40 the C
      // call sqlite3_wal_checkpoint_v2() on this connection reported "not in WAL mode", -1.)
      bool copied = false;
      try {
        SQLite::Statement q(db_, "PRAGMA wal_checkpoint(PASSIVE)");
        copied = q.executeStep() && q.getColumn(2).getInt() > 0;  // busy, log frames, copied
      } catch (const SQLite::Exception&) {
        // e.g. SQLITE_BUSY: the next commit asks again
      }
      lk.lock();
      if (copied) ++done_;
    }
  }

  const int threshold_;
  RunStore& store_;
  SQLite::Database db_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  bool requested_ = false;
  bool stop_ = false;
  std::uint64_t done_ = 0;
  std::thread thread_;
};

// Prepared once per recorder, not per batch: a 1024-row INSERT has 9 216 parameters, and in a
// live run the writer commits a small batch every commit_interval.
struct RunRecorder::Statements {
  std::unique_ptr<detail::BulkInsert> samples, filtered;
};

RunRecorder::RunRecorder(RunStore& store, RunId run, std::vector<std::string> filter_labels,
                         RecorderOptions options)
    : store_(store),
      run_(run),
      filter_labels_(std::move(filter_labels)),
      opt_(options),
      filling_(new_batch()),
      last_filtered_(filter_labels_.size(), -1) {
  // Every label must be one of the run's filters (run_filters), or its rows would be orphans.
  const auto known = store_.filters(run_);  // throws unknown_run
  for (const auto& label : filter_labels_) {
    if (std::none_of(known.begin(), known.end(),
                     [&](const FilterInfo& f) { return f.filter == label; }))
      throw std::system_error(make_error_code(store_errc::bad_input),
                              "run " + std::to_string(run_) + " has no filter '" + label + "'");
  }
  if (opt_.commit_rows == 0) opt_.commit_rows = 1;
  // Rank of each label in the table's key order (text order), for write_batch's grouping.
  std::vector<std::size_t> order(filter_labels_.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(),
            [this](std::size_t a, std::size_t b) { return filter_labels_[a] < filter_labels_[b]; });
  filter_rank_.resize(order.size());
  for (std::size_t r = 0; r < order.size(); ++r) filter_rank_[order[r]] = r;
  stats_.capacity_rows = opt_.max_queued_rows;
  stats_.capacity_bytes = opt_.max_queued_bytes;
  if (store_.path() != ":memory:")
    checkpointer_ = std::make_unique<Checkpointer>(store_, opt_.checkpoint_frames);
  writer_ = std::thread([this] { writer_loop(); });
}

RunRecorder::~RunRecorder() {
  stop_writer();
  checkpointer_.reset();  // after the writer: no commit can call its hook any more
}

void RunRecorder::stop_writer() {
  {
    std::lock_guard lk(mutex_);
    stop_ = true;
    if (!closing_since_) closing_since_ = std::chrono::steady_clock::now();
  }
  wake_.notify_all();
  if (writer_.joinable()) writer_.join();
}

// Room for a full batch of samples and of filtered rows from the start: a vector grown by doubling
// to 65 536 rows copies every row once more and touches twice the memory. Reserved pages are
// not resident until written, so small live batches cost no memory for it.
std::unique_ptr<RunRecorder::Batch> RunRecorder::new_batch() const {
  auto b = std::make_unique<Batch>();
  b->samples.reserve(opt_.commit_rows);
  b->filtered.reserve(opt_.commit_rows);
  return b;
}

bool RunRecorder::reserve_row(std::size_t bytes) {
  if (finished_ || !stats_.error.empty() ||
      pending_rows_ + in_flight_rows_ >= opt_.max_queued_rows ||
      pending_bytes_ + in_flight_bytes_ + bytes > opt_.max_queued_bytes) {
    ++stats_.rejected_rows;
    return false;
  }
  ++pending_rows_;
  pending_bytes_ += bytes;
  filling_->bytes += bytes;
  const std::size_t depth = pending_rows_ + in_flight_rows_;
  if (depth > stats_.high_water_rows) stats_.high_water_rows = depth;
  return true;
}

void RunRecorder::row_added() {
  if (++filling_->rows >= opt_.commit_rows) {
    seal();
    wake_.notify_one();
  }
}

std::uint64_t RunRecorder::seal() {
  if (filling_->empty()) return sealed_seq_;
  filling_->seq = ++sealed_seq_;
  sealed_.push_back(std::move(filling_));
  if (spare_.empty()) {
    filling_ = new_batch();
  } else {
    filling_ = std::move(spare_.back());
    spare_.pop_back();
  }
  return sealed_seq_;
}

bool RunRecorder::add_sample(const Sample& s) {
  std::lock_guard lk(mutex_);
  if (s.sample_index <= last_sample_) {
    ++stats_.rejected_rows;
    ++stats_.rejected_samples;
    return false;
  }
  if (!reserve_row(sizeof(Sample))) {
    ++stats_.rejected_samples;
    return false;
  }
  last_sample_ = s.sample_index;
  last_t_ns_ = s.t_ns;
  filling_->samples.push_back(s);
  row_added();
  return true;
}

bool RunRecorder::add_filtered(std::size_t filter, const FilteredValue& v) {
  std::lock_guard lk(mutex_);
  if (filter >= filter_labels_.size() || v.sample_index <= last_filtered_[filter]) {
    ++stats_.rejected_rows;
    return false;
  }
  if (!reserve_row(sizeof(FilteredRow))) return false;
  last_filtered_[filter] = v.sample_index;
  filling_->filtered.push_back({filter, v});
  row_added();
  return true;
}

bool RunRecorder::add_telemetry(const TableTelemetry& t) {
  std::lock_guard lk(mutex_);
  if (!reserve_row(sizeof(TableTelemetry))) return false;
  filling_->telemetry.push_back(t);
  row_added();
  return true;
}

bool RunRecorder::add_event(const Event& e, bool resubmit) {
  const bool json_ok = e.details_json.empty() || nlohmann::json::accept(e.details_json);
  std::lock_guard lk(mutex_);
  if (!reserve_row(event_bytes(e))) {
    if (resubmit && stats_.rejected_rows > 0) --stats_.rejected_rows;  // still the one row
    return false;
  }
  if (resubmit && stats_.rejected_rows > 0) --stats_.rejected_rows;  // stored after all
  filling_->events.push_back(e);
  if (!json_ok) filling_->events.back().details_json = nlohmann::json(e.details_json).dump();
  row_added();
  return true;
}

bool RunRecorder::add_gap(const Gap& g) {
  std::lock_guard lk(mutex_);
  if (!reserve_row(gap_bytes(g))) return false;
  filling_->gaps.push_back(g);
  filling_->gaps.back().gap_index = next_gap_++;
  row_added();
  return true;
}

std::int64_t RunRecorder::begin_segment(const SegmentStart& s) {
  std::lock_guard lk(mutex_);
  SegmentOp op{SegmentOp::Kind::begin, next_segment_, s, 0, 0, SegmentStatus::open};
  filling_->segment_ops.push_back(std::move(op));
  return next_segment_++;
}

void RunRecorder::mark_dwell_start(std::int64_t segment, std::int64_t sample_index,
                                   std::int64_t t_ns) {
  std::lock_guard lk(mutex_);
  filling_->segment_ops.push_back(
      {SegmentOp::Kind::dwell_start, segment, {}, sample_index, t_ns, {}});
}

void RunRecorder::mark_dwell_end(std::int64_t segment, std::int64_t sample_index,
                                 std::int64_t t_ns) {
  std::lock_guard lk(mutex_);
  filling_->segment_ops.push_back(
      {SegmentOp::Kind::dwell_end, segment, {}, sample_index, t_ns, {}});
}

void RunRecorder::end_segment(std::int64_t segment, SegmentStatus status) {
  std::lock_guard lk(mutex_);
  filling_->segment_ops.push_back({SegmentOp::Kind::end, segment, {}, 0, 0, status});
}

void RunRecorder::flush() {
  std::unique_lock lk(mutex_);
  const std::uint64_t target = seal();
  wake_.notify_one();
  done_.wait(lk, [&] { return committed_seq_ >= target || !stats_.error.empty() || writer_done_; });
}

bool RunRecorder::wait_for_room(std::size_t rows, std::chrono::milliseconds timeout) {
  std::unique_lock lk(mutex_);
  wake_.notify_one();  // whatever is queued may go now
  return done_.wait_for(lk, timeout,
                        [&] {
                          return pending_rows_ + in_flight_rows_ <= rows || !stats_.error.empty() ||
                                 writer_done_;
                        }) &&
         stats_.error.empty() && !writer_done_;
}

void RunRecorder::finish(RunStatus status, const std::string& reason) {
  std::string error;
  {
    std::unique_lock lk(mutex_);
    if (finished_) throw std::logic_error("RunRecorder::finish called twice");
    finished_ = true;
    closing_since_ = std::chrono::steady_clock::now();
    filling_->finish = std::make_pair(status, reason);
    filling_->samples_not_stored = static_cast<std::int64_t>(stats_.rejected_samples);
    filling_->rows_not_stored =
        static_cast<std::int64_t>(stats_.rejected_rows - stats_.rejected_samples);
    const std::uint64_t target = seal();
    wake_.notify_one();
    done_.wait(lk,
               [&] { return committed_seq_ >= target || !stats_.error.empty() || writer_done_; });
    error = stats_.error;
  }
  stop_writer();
  if (!error.empty()) {
    // The data path failed; still try to leave the run marked, with the failure as its reason.
    try {
      store_.finish_run(
          run_, RunStatus::aborted,
          reason.empty() ? "store error: " + error : reason + "; store error: " + error);
    } catch (...) {
    }
    throw std::runtime_error("recording run " + std::to_string(run_) + " failed: " + error);
  }
}

RecorderStats RunRecorder::stats() const {
  std::lock_guard lk(mutex_);
  RecorderStats s = stats_;
  s.queued_rows = pending_rows_ + in_flight_rows_;
  s.queued_bytes = pending_bytes_ + in_flight_bytes_;
  if (blocked_since_)
    s.blocked_for = std::chrono::duration_cast<std::chrono::milliseconds>(
        std::chrono::steady_clock::now() - *blocked_since_);
  if (checkpointer_) s.checkpoints = checkpointer_->count();
  return s;
}

void RunRecorder::set_commit_observer(std::function<void(const RecorderStats&)> fn) {
  std::lock_guard lk(mutex_);
  observer_ = std::move(fn);
}

void RunRecorder::writer_loop() {
  auto last_commit = std::chrono::steady_clock::now();
  Statements prepared;
  for (;;) {
    std::unique_ptr<Batch> batch;
    {
      std::unique_lock lk(mutex_);
      wake_.wait_until(lk, last_commit + opt_.commit_interval,
                       [&] { return stop_ || !sealed_.empty(); });
      // Time is up (or we are stopping): what has come meanwhile goes now, however little.
      if (sealed_.empty()) seal();
      if (sealed_.empty()) {
        if (stop_) break;
        last_commit = std::chrono::steady_clock::now();  // nothing to do: next deadline
        continue;
      }
      batch = std::move(sealed_.front());
      sealed_.pop_front();
      pending_rows_ -= batch->rows;
      pending_bytes_ -= batch->bytes;
      in_flight_rows_ = batch->rows;
      in_flight_bytes_ = batch->bytes;
      if (!stats_.error.empty()) batch->clear();  // nothing more is written after a failure
    }
    auto t0 = std::chrono::steady_clock::now();
    std::string error;
    if (!batch->empty()) {
      {
        std::lock_guard lk(mutex_);
        blocked_since_ = t0;  // a commit in progress: stats().blocked_for counts from here
      }
      std::optional<std::chrono::steady_clock::time_point> blocked;
      for (;;) {
        try {
          write_batch(*batch, prepared);
          break;
        } catch (const SQLite::Exception& e) {
          // Another connection holds the write lock beyond the busy timeout: the transaction
          // was rolled back; the same rows go again once it is released. Nothing is dropped.
          if (!is_lock_error(e)) {
            error = e.what();
            break;
          }
          const auto now = std::chrono::steady_clock::now();
          if (!blocked) blocked = t0;  // the first attempt already waited the busy timeout
          {
            // Said in the database itself, in the commit that finally goes through (the run
            // may have ended meanwhile: nobody else could write it).
            std::lock_guard lk(mutex_);
            Event note;
            note.t_ns = last_t_ns_;
            if (last_sample_ >= 0) note.sample_index = last_sample_;
            note.kind = "store";
            note.severity = Severity::warning;
            const auto waited =
                std::chrono::duration_cast<std::chrono::seconds>(now - *blocked).count();
            note.message = "the run database was locked by another connection: a commit of " +
                           std::to_string(batch->rows) + " rows waited " +
                           std::to_string(waited) + " s or more for it (" +
                           std::to_string(stats_.busy_retries + 1) +
                           " attempts so far); no row was lost";
            note.details_json = "{\"waited_s\":" + std::to_string(waited) +
                                ",\"rows\":" + std::to_string(batch->rows) + "}";
            batch->lock_note = std::move(note);
          }
          if (give_up(*blocked)) {
            error = std::string(e.what()) + " (the run database stayed locked by another " +
                    "connection for " +
                    std::to_string(std::chrono::duration_cast<std::chrono::seconds>(now - *blocked)
                                       .count()) +
                    " s; the recorder gave up)";
            break;
          }
          {
            std::lock_guard lk(mutex_);
            ++stats_.busy_retries;
          }
          // The lock is polled: SQLite has no notification for its release.
          std::this_thread::sleep_for(opt_.lock_retry_wait);
        } catch (const std::exception& e) {
          error = e.what();
          break;
        }
      }
      {
        std::lock_guard lk(mutex_);
        blocked_since_.reset();
        if (blocked) {
          stats_.blocked_total += std::chrono::duration_cast<std::chrono::milliseconds>(
              std::chrono::steady_clock::now() - *blocked);
          t0 = std::chrono::steady_clock::now();  // the commit's own time, not the wait
        }
      }
    }
    const auto t1 = std::chrono::steady_clock::now();
    std::function<void(const RecorderStats&)> observer;
    RecorderStats snapshot;
    bool wrote = false;
    {
      std::lock_guard lk(mutex_);
      if (!batch->empty() && error.empty()) {
        wrote = true;
        stats_.committed_samples += batch->samples.size();
        stats_.committed_filtered += batch->filtered.size();
        stats_.committed_rows += batch->rows;
        ++stats_.commits;
        stats_.last_commit = std::chrono::duration_cast<std::chrono::microseconds>(t1 - t0);
        if (stats_.last_commit > stats_.max_commit) stats_.max_commit = stats_.last_commit;
      }
      if (!error.empty() && stats_.error.empty()) stats_.error = error;
      in_flight_rows_ = 0;
      in_flight_bytes_ = 0;
      committed_seq_ = std::max(committed_seq_, batch->seq);
      stats_.writer_cpu = thread_cpu();
      observer = observer_;
      snapshot = stats_;
      snapshot.queued_rows = pending_rows_;
      batch->clear();
      // Keep written batches for their capacity (no allocation, no first-touch page faults when
      // the next ones fill): at most as many as the queue bound can hold, memory already used.
      if (spare_.size() < opt_.max_queued_rows / opt_.commit_rows + 2)
        spare_.push_back(std::move(batch));
    }
    done_.notify_all();
    if (wrote && observer) observer(snapshot);
    last_commit = t1;
  }
  {
    std::lock_guard lk(store_.mutex_);  // finalized on the connection's terms, like any use
    prepared = {};
  }
  {
    std::lock_guard lk(mutex_);
    writer_done_ = true;
  }
  done_.notify_all();
}

bool RunRecorder::give_up(std::chrono::steady_clock::time_point blocked_since) {
  std::lock_guard lk(mutex_);
  if (!closing_since_) return false;  // recording: keep trying, the queue bound decides
  const auto from = std::max(*closing_since_, blocked_since);
  return std::chrono::steady_clock::now() - from >= opt_.give_up_after;
}

void RunRecorder::write_batch(Batch& b, Statements& prepared) {
  namespace tt = protocols::turntable;
  std::lock_guard lk(store_.mutex_);
  SQLite::Database& db = *store_.db_;
  SQLite::Transaction tx(db);
  if (!b.samples.empty()) {
    if (!prepared.samples)
      prepared.samples = std::make_unique<detail::BulkInsert>(db, detail::kSamplesInsert,
                                                              detail::kSamplesColumns, run_);
    detail::BulkInsert& ins = *prepared.samples;
    ins.insert(
        std::span<const Sample>(b.samples),
        [](detail::RowBinder& st, int i, const Sample& s) { detail::bind_sample(st, i, s); });
    // The kept counts (schema 3) of these rows, in their transaction: `fogrig show` reads them
    // instead of counting (docs/schema.md, "Kept counts"); min/max as the rows' would give.
    std::int64_t t0 = b.samples.front().t_ns, t1 = t0;
    std::int64_t d0 = b.samples.front().device_t_ns, d1 = d0;
    std::int64_t invalid = 0, suspect = 0;
    for (const Sample& s : b.samples) {
      t0 = std::min(t0, s.t_ns);
      t1 = std::max(t1, s.t_ns);
      d0 = std::min(d0, s.device_t_ns);
      d1 = std::max(d1, s.device_t_ns);
      invalid += (s.status & 4) == 0 ? 1 : 0;
      suspect += s.suspect ? 1 : 0;
    }
    SQLite::Statement up(db,
                         "UPDATE runs SET sample_count = sample_count + ?1, "
                         "first_t_ns = min(coalesce(first_t_ns, ?2), ?2), "
                         "last_t_ns = max(coalesce(last_t_ns, ?3), ?3), "
                         "first_device_t_ns = min(coalesce(first_device_t_ns, ?4), ?4), "
                         "last_device_t_ns = max(coalesce(last_device_t_ns, ?5), ?5), "
                         "invalid_count = invalid_count + ?6, suspect_count = suspect_count + ?7 "
                         "WHERE run_id = ?8");
    up.bind(1, static_cast<std::int64_t>(b.samples.size()));
    up.bind(2, t0);
    up.bind(3, t1);
    up.bind(4, d0);
    up.bind(5, d1);
    up.bind(6, invalid);
    up.bind(7, suspect);
    up.bind(8, static_cast<std::int64_t>(run_));
    up.exec();
  }
  if (!b.filtered.empty()) {
    // Rows arrive interleaved (f0 f1 f2 f0 f1 f2 ...); the table is keyed (run, filter, sample).
    // Inserting them grouped by filter, in key order, turns every filter's rows into a run of
    // appends at one place in the b-tree instead of a seek per row.
    if (filter_labels_.size() > 1) {
      std::vector<FilteredRow>& grouped = b.scratch;
      grouped.resize(b.filtered.size());
      std::vector<std::size_t> start(filter_labels_.size() + 1, 0);
      for (const auto& r : b.filtered) ++start[filter_rank_[r.filter] + 1];
      for (std::size_t k = 1; k < start.size(); ++k) start[k] += start[k - 1];
      for (const auto& r : b.filtered) grouped[start[filter_rank_[r.filter]]++] = r;
      b.filtered.swap(grouped);
    }
    if (!prepared.filtered)
      prepared.filtered = std::make_unique<detail::BulkInsert>(db, detail::kFilteredInsert,
                                                               detail::kFilteredColumns, run_);
    detail::BulkInsert& ins = *prepared.filtered;
    ins.insert(std::span<const FilteredRow>(b.filtered),
               [this](detail::RowBinder& st, int i, const FilteredRow& r) {
                 detail::bind_filtered(st, i, filter_labels_[r.filter], r.v);
               });
    std::vector<std::int64_t> per_filter(filter_labels_.size(), 0);
    for (const auto& r : b.filtered) ++per_filter[r.filter];
    SQLite::Statement up(db,
                         "UPDATE run_filters SET value_count = value_count + ? "
                         "WHERE run_id = ? AND filter = ?");
    for (std::size_t k = 0; k < per_filter.size(); ++k) {
      if (per_filter[k] == 0) continue;
      up.bind(1, per_filter[k]);
      up.bind(2, static_cast<std::int64_t>(run_));
      up.bind(3, filter_labels_[k]);
      up.exec();
      up.reset();
    }
  }
  if (!b.telemetry.empty()) {
    SQLite::Statement q(
        db,
        "INSERT INTO table_telemetry (run_id, t_ns, sample_index, axis, mode, status, "
        "rate_dps, position_deg, accel_dps2, following_error_deg, fault, reject, "
        "temperature_c, controller_counter, controller_time_us) "
        "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
    for (const auto& t : b.telemetry) {
      q.bind(1, static_cast<std::int64_t>(run_));
      q.bind(2, static_cast<std::int64_t>(t.t_ns));
      detail::bind_opt(q, 3, t.sample_index);
      q.bind(4, static_cast<std::int64_t>(t.axis));
      q.bind(5, std::string(tt::to_string(static_cast<tt::Mode>(t.mode))));
      q.bind(6, static_cast<std::int64_t>(t.status));
      detail::bind_real(q, 7, t.rate_dps);
      detail::bind_real(q, 8, t.position_deg);
      detail::bind_real(q, 9, t.accel_dps2);
      detail::bind_real(q, 10, t.following_error_deg);
      q.bind(11, std::string(tt::to_string(static_cast<tt::FaultCode>(t.fault_code))));
      q.bind(12, std::string(tt::to_string(static_cast<tt::RejectCode>(t.reject_code))));
      detail::bind_real(q, 13, t.temperature_c);
      q.bind(14, static_cast<std::int64_t>(t.controller_counter));
      q.bind(15, static_cast<std::int64_t>(t.controller_time_us));
      q.exec();
      q.reset();
    }
    SQLite::Statement up(db,
                         "UPDATE runs SET telemetry_count = telemetry_count + ? "
                         "WHERE run_id = ?");
    up.bind(1, static_cast<std::int64_t>(b.telemetry.size()));
    up.bind(2, static_cast<std::int64_t>(run_));
    up.exec();
  }
  if (!b.events.empty() || b.lock_note) {
    SQLite::Statement q(
        db,
        "INSERT INTO events (run_id, t_ns, sample_index, kind, severity, message, details_json) "
        "VALUES (?, ?, ?, ?, ?, ?, ?)");
    std::vector<const Event*> all;
    for (const auto& e : b.events) all.push_back(&e);
    if (b.lock_note) all.push_back(&*b.lock_note);
    for (const Event* ep : all) {
      const Event& e = *ep;
      q.bind(1, static_cast<std::int64_t>(run_));
      q.bind(2, static_cast<std::int64_t>(e.t_ns));
      detail::bind_opt(q, 3, e.sample_index);
      q.bind(4, e.kind);
      q.bind(5, std::string(to_string(e.severity)));
      q.bind(6, e.message);
      detail::bind_text_or_null(q, 7, e.details_json);
      q.exec();
      q.reset();
    }
  }
  if (!b.segment_ops.empty()) {
    SQLite::Statement begin(
        db,
        "INSERT INTO segments (run_id, segment_index, step_index, kind, axis, "
        "commanded_rate_dps, commanded_position_deg, input_axis_rate_dps, label, "
        "description, settle_start_index, settle_start_t_ns) "
        "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
    SQLite::Statement dwell_start(db,
                                  "UPDATE segments SET dwell_start_index = ?, dwell_start_t_ns = ? "
                                  "WHERE run_id = ? AND segment_index = ?");
    SQLite::Statement dwell_end(db,
                                "UPDATE segments SET dwell_end_index = ?, dwell_end_t_ns = ? "
                                "WHERE run_id = ? AND segment_index = ?");
    SQLite::Statement end(db,
                          "UPDATE segments SET status = ? WHERE run_id = ? AND segment_index = ?");
    for (const auto& op : b.segment_ops) {
      switch (op.kind) {
        case SegmentOp::Kind::begin: {
          const auto& s = op.start;
          begin.bind(1, static_cast<std::int64_t>(run_));
          begin.bind(2, static_cast<std::int64_t>(op.segment));
          begin.bind(3, static_cast<std::int64_t>(s.step_index));
          begin.bind(4, s.kind);
          detail::bind_opt(begin, 5, s.axis);
          detail::bind_opt(begin, 6, s.commanded_rate_dps);
          detail::bind_opt(begin, 7, s.commanded_position_deg);
          detail::bind_opt(begin, 8, s.input_axis_rate_dps);
          detail::bind_text_or_null(begin, 9, s.label);
          detail::bind_text_or_null(begin, 10, s.description);
          begin.bind(11, static_cast<std::int64_t>(s.settle_start_index));
          begin.bind(12, static_cast<std::int64_t>(s.settle_start_t_ns));
          begin.exec();
          begin.reset();
          break;
        }
        case SegmentOp::Kind::dwell_start:
        case SegmentOp::Kind::dwell_end: {
          auto& q = op.kind == SegmentOp::Kind::dwell_start ? dwell_start : dwell_end;
          q.bind(1, static_cast<std::int64_t>(op.sample_index));
          q.bind(2, static_cast<std::int64_t>(op.t_ns));
          q.bind(3, static_cast<std::int64_t>(run_));
          q.bind(4, static_cast<std::int64_t>(op.segment));
          q.exec();
          q.reset();
          break;
        }
        case SegmentOp::Kind::end:
          end.bind(1, std::string(to_string(op.status)));
          end.bind(2, static_cast<std::int64_t>(run_));
          end.bind(3, static_cast<std::int64_t>(op.segment));
          end.exec();
          end.reset();
          break;
      }
    }
  }
  if (!b.gaps.empty()) {
    // After the segment ops: a gap's segment may have begun in this batch.
    SQLite::Statement q(
        db,
        "INSERT INTO gaps (run_id, gap_index, segment_index, sample_index, frames_missed, "
        "device_start_t_ns, device_end_t_ns, t_ns, phase, action) "
        "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
    SQLite::Statement seg(db,
                          "UPDATE segments SET dwell_gaps = dwell_gaps + 1, "
                          "dwell_gap_frames = dwell_gap_frames + ? "
                          "WHERE run_id = ? AND segment_index = ?");
    for (const auto& g : b.gaps) {
      q.bind(1, static_cast<std::int64_t>(run_));
      q.bind(2, static_cast<std::int64_t>(g.gap_index));
      detail::bind_opt(q, 3, g.segment_index);
      q.bind(4, static_cast<std::int64_t>(g.sample_index));
      q.bind(5, static_cast<std::int64_t>(g.frames_missed));
      q.bind(6, static_cast<std::int64_t>(g.device_start_t_ns));
      q.bind(7, static_cast<std::int64_t>(g.device_end_t_ns));
      q.bind(8, static_cast<std::int64_t>(g.t_ns));
      q.bind(9, g.phase);
      q.bind(10, g.action);
      q.exec();
      q.reset();
      if (g.phase == "dwell" && g.segment_index) {
        seg.bind(1, static_cast<std::int64_t>(g.frames_missed));
        seg.bind(2, static_cast<std::int64_t>(run_));
        seg.bind(3, static_cast<std::int64_t>(*g.segment_index));
        seg.exec();
        seg.reset();
      }
    }
  }
  if (b.finish) {
    detail::finish_run_in(db, run_, b.finish->first, b.finish->second);
    SQLite::Statement up(
        db, "UPDATE runs SET samples_not_stored = ?, rows_not_stored = ? WHERE run_id = ?");
    up.bind(1, static_cast<std::int64_t>(b.samples_not_stored));
    up.bind(2, static_cast<std::int64_t>(b.rows_not_stored));
    up.bind(3, static_cast<std::int64_t>(run_));
    up.exec();
  }
  tx.commit();
}

}  // namespace fogrig::rig::store
