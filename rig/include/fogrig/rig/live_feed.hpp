#pragma once
/// What a running experiment publishes for live views: the terminal progress line, the web
/// monitor's WebSocket (/api/live), tests. The runner calls every method on its io_context's
/// thread, for every sample; implementations must be cheap and never block (copy what they need,
/// decimate, queue, return). A slow consumer must drop data, never slow acquisition.
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace fogrig::rig {

/// Run metadata, once at the start.
struct LiveRunInfo {
  std::int64_t run_id = 0;
  std::string plan_name;             ///< e.g. "demo"
  std::string campaign;
  std::vector<std::string> filters;  ///< labels of the live filters, in column order
  double gyro_rate_hz = 0.0;
  /// Device time per wall second (fogrig-mock --speed; 1 with hardware): the monitor buckets
  /// the live stream per wall second, so an accelerated run is not 100x the data.
  double speed = 1.0;
  std::size_t step_count = 0;
  double expected_duration_s = 0.0;  ///< from the plan's timeline
};

/// One raw gyro sample as stored.
struct LiveSample {
  std::uint64_t index = 0;  ///< sample index in the run (samples.sample_index)
  double t_s = 0.0;         ///< host time since run start [s] (samples.t_ns / 1e9)
  double rate_dps = 0.0;
  double temperature_c = 0.0;
  bool valid = true;
  double commanded_dps = 0.0;  ///< the table rate commanded about the gyro's input axis now
  /// Device time since the run's first sample [s] (samples.device_t_ns minus the first one's):
  /// the experiment's clock, what the views show; t_s is the host's (wall) clock.
  double device_t_s = 0.0;
};

/// One filtered value (may arrive later than its raw sample: fixed-lag filters).
struct LiveFiltered {
  std::uint64_t index = 0;  ///< the raw sample it belongs to
  std::string_view filter;  ///< label, one of LiveRunInfo::filters (valid during the call)
  double value_dps = 0.0;
  bool flag = false;  ///< detector transition flag
};

/// One axis of the table, from a telemetry poll.
struct LiveAxis {
  int axis = 0;  ///< 1 inner, 2 middle, 3 outer
  std::string mode;        ///< "RATE", "POSITION", ...
  double rate_dps = 0.0;
  double position_deg = 0.0;
  std::uint16_t status = 0;  ///< STATUS bits (docs/protocols.md §2)
  std::string status_text;   ///< "ENABLED|MOVING|AT_RATE"
  std::string fault;         ///< fault code name, "NONE" when none
};

/// Where the run is.
struct LiveProgress {
  std::size_t step_index = 0;  ///< 0-based index in the expanded plan
  std::size_t step_count = 0;
  std::string step;    ///< what the step does, as `fogrig plan check` prints it
  std::string phase;   ///< "connect", "command", "settle", "dwell", "stopping", "done"
  int axis = 0;
  double commanded_dps = 0.0;
  double measured_dps = 0.0;     ///< gyro rate (recent mean)
  double step_left_s = 0.0;      ///< expected time left in the step (simulated/device time)
  double run_left_s = 0.0;       ///< expected time left in the run
  double run_elapsed_s = 0.0;    ///< device time since the run's first sample
};

/// Link and pipeline health.
struct LiveCounters {
  std::uint64_t frames = 0, crc_errors = 0, resync_bytes = 0, seq_gaps = 0, missed = 0, invalid = 0;
  std::uint64_t samples_stored = 0;
  std::uint64_t store_queue_depth = 0, store_queue_high_water = 0;
  std::uint64_t table_polls = 0, table_errors = 0;
  std::uint64_t stalls = 0, unplugs = 0, reconnects = 0;
};

/// Something that happened (also stored in the `events` table).
struct LiveEvent {
  double t_s = 0.0;      ///< host (wall) time since the run start [s] (events.t_ns / 1e9)
  std::string kind;      ///< e.g. "FAULT", "GAP", "RECONNECT", "STEP", "ABORT"
  std::string severity;  ///< "info", "warning", "error"
  std::string message;
  /// Device time [s] of the newest sample when it happened (as LiveSample::device_t_s); NaN
  /// before the first sample.
  double device_t_s = std::numeric_limits<double>::quiet_NaN();
};

class LiveSink {
 public:
  virtual ~LiveSink() = default;
  virtual void on_run_started(const LiveRunInfo& info) = 0;
  virtual void on_sample(const LiveSample& s) = 0;
  virtual void on_filtered(const LiveFiltered& f) = 0;
  virtual void on_table(std::span<const LiveAxis> axes) = 0;
  virtual void on_progress(const LiveProgress& p) = 0;
  virtual void on_counters(const LiveCounters& c) = 0;
  virtual void on_event(const LiveEvent& e) = 0;
  /// status: "completed", "aborted", "interrupted"; reason empty when completed.
  virtual void on_run_finished(const std::string& status, const std::string& reason) = 0;
};

}  // namespace fogrig::rig
