#pragma once
// What the recorder queues (run_recorder.cpp) and its writer commits (recorder_write.cpp): one
// batch of rows, and the writer's prepared statements. Internal to rig/store.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "bulk_insert.hpp"
#include "fogrig/rig/run_recorder.hpp"

namespace fogrig::rig::store {

namespace detail {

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

}  // namespace detail

struct RunRecorder::Batch {
  std::vector<Sample> samples;
  std::vector<detail::FilteredRow> filtered;
  std::vector<TableTelemetry> telemetry;
  std::vector<Event> events;
  std::vector<Gap> gaps;
  std::vector<detail::SegmentOp> segment_ops;
  std::optional<std::pair<RunStatus, std::string>> finish;
  std::int64_t samples_not_stored = 0, rows_not_stored = 0;  // with finish
  std::optional<Event> lock_note;  // set by the writer when this commit waited for a lock
  std::size_t rows = 0;  // samples + filtered + telemetry + events + gaps
  std::size_t bytes = 0;
  std::uint64_t seq = 0;
  std::vector<detail::FilteredRow> scratch;  // the writer's, for grouping filtered rows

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

// Prepared once per recorder, not per batch: a 1024-row INSERT has 9 216 parameters, and in a
// live run the writer commits a small batch every commit_interval.
struct RunRecorder::Statements {
  std::unique_ptr<detail::BulkInsert> samples, filtered;
};

}  // namespace fogrig::rig::store
