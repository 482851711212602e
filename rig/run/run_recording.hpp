#pragma once
/// The recording of one run: the run store's recorder (run_recorder.hpp) with what the runner
/// writes into it (samples, filtered values, table telemetry, gaps, segments, events), the live
/// views' events, and the recorder's health (queue warnings, the reason a full queue aborts,
/// the counters at the end, finishing the run in the store).
///
/// Time: rows carry host time since the run's start (t0) and the sample index they follow; the
/// views' events also the device time of the newest sample. Single-threaded (the runner's
/// io_context thread); the recorder's writer thread is its own.
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "filter_pipeline.hpp"
#include "fogrig/drivers/gyroscope.hpp"
#include "fogrig/drivers/turntable.hpp"
#include "fogrig/rig/live_feed.hpp"
#include "fogrig/rig/run_recorder.hpp"
#include "fogrig/rig/run_store.hpp"

namespace fogrig::rig {

class RunRecording {
 public:
  using Clock = std::chrono::steady_clock;

  RunRecording(store::RunStore& store, std::vector<LiveSink*> sinks)
      : store_(store), sinks_(std::move(sinks)) {}

  /// Starts the recorder of run `id` (created in the store); host times count from `t0`.
  void open(store::RunId id, const std::vector<std::string>& filter_labels,
            const store::RecorderOptions& options, Clock::time_point t0);
  [[nodiscard]] bool is_open() const noexcept { return recorder_ != nullptr; }
  /// The run is finished: nothing more is written.
  [[nodiscard]] bool closed() const noexcept { return closed_; }
  /// Some row was refused (the queue full, the writer failed): the run cannot be `completed`.
  [[nodiscard]] bool rejected() const noexcept { return rejected_; }
  [[nodiscard]] store::RecorderStats stats() const { return recorder_->stats(); }

  [[nodiscard]] std::int64_t now_ns() const;
  [[nodiscard]] std::int64_t ns_of(Timestamp t) const;
  /// Samples recorded so far (the next one's index).
  [[nodiscard]] std::int64_t next_index() const noexcept { return next_index_; }
  /// Device time of the newest sample since the first one [s]; 0 before a sample.
  [[nodiscard]] double device_elapsed_s() const noexcept;

  /// Records an event and publishes it to the live views. A warning or error the full queue
  /// refused is kept and written at finish(), after a flush.
  void event(const std::string& kind, store::Severity sev, const std::string& message,
             std::string details = {});

  /// Records a gyro reading as the next sample; nullopt when the recorder refused it.
  std::optional<store::Sample> add_sample(const drivers::GyroReading& r);
  /// Records filter outputs and publishes them; false when the recorder refused one.
  bool add_filtered(std::span<const FilterPipeline::Output> outs,
                    const std::vector<std::string>& labels);
  /// Records one poll of the `axes`; false when the recorder refused a row.
  bool add_telemetry(const drivers::TableTelemetry& t, const std::vector<int>& axes);
  /// Records a gap (in the open segment, if any); false when refused.
  bool add_gap(store::Gap g);

  /// Opens a segment; its settle starts at the next sample, now.
  void begin_segment(store::SegmentStart seg);
  void mark_dwell_start(std::int64_t first);
  void mark_dwell_end(std::int64_t end);
  void end_segment(store::SegmentStatus status);

  /// Warnings while the queue fills (another connection holding the database's write lock, a
  /// slow disk): at 25, 50, 75 and 90 %, and every 5 s while the database stays locked.
  void check_queue(Clock::time_point now);
  /// Why a refused row aborts the run (the writer's error, or the queue full and why).
  [[nodiscard]] std::string fault_reason() const;

  /// What the run counted, for its `counters` event.
  struct Counters {
    std::uint64_t frames = 0, crc_errors = 0, frames_lost = 0, stalls = 0;
    std::uint64_t stalls_without_loss = 0, gaps = 0, repeats = 0, unplugs = 0;
  };
  /// The `counters` event, the deferred events, and the run's end in the store: `status` and
  /// `reason` become what the store holds (a failing recorder aborts the run). Returns whether
  /// the status is in the database (false: left `running` for `fogrig recover`).
  bool finish(const Counters& c, store::RunStatus& status, std::string& reason);

 private:
  store::RunStore& store_;
  std::vector<LiveSink*> sinks_;
  std::unique_ptr<store::RunRecorder> recorder_;
  store::RunId run_id_ = 0;
  Clock::time_point t0_{};
  std::int64_t next_index_ = 0;
  // Device time of the run's first and newest sample (the views' clock).
  std::optional<std::int64_t> first_device_t_ns_;
  std::int64_t last_device_t_ns_ = 0;
  std::int64_t segment_ = -1;
  bool segment_open_ = false;
  bool rejected_ = false, closed_ = false;
  std::vector<store::Event> deferred_events_;
  // The queue's warnings: the fill level reported, and while the database is locked.
  std::size_t fill_level_ = 0;
  bool store_blocked_ = false;
  Clock::time_point next_lock_report_{};
};

}  // namespace fogrig::rig
