// The queue of the recorder (run_recorder.hpp): the adds, sealing, flush and finish, and the
// writer thread's loop with its lock retries. The writer's transaction is recorder_write.cpp,
// the checkpointer recorder_checkpointer.cpp.
#include "fogrig/rig/run_recorder.hpp"

#include <SQLiteCpp/Exception.h>
#include <sqlite3.h>

#include <nlohmann/json.hpp>

#include <time.h>

#include <algorithm>
#include <optional>

#include "recorder_batch.hpp"
#include "recorder_checkpointer.hpp"

namespace fogrig::rig::store {

namespace {

std::chrono::microseconds thread_cpu() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return std::chrono::microseconds(static_cast<std::int64_t>(ts.tv_sec) * 1000000 +
                                   ts.tv_nsec / 1000);
}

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

using detail::FilteredRow;
using detail::SegmentOp;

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

}  // namespace fogrig::rig::store
