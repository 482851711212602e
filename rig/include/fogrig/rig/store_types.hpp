#pragma once
/// Row types of the run store (docs/schema.md). Units are in the names: _ns nanoseconds, _dps
/// deg/s, _deg degrees, _c degC. Host times `t_ns` count from the run's start on the monotonic
/// clock; wall-clock times are ISO 8601 UTC text.
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

namespace fogrig::rig::store {

using RunId = std::int64_t;

/// Schema version written to PRAGMA user_version (docs/schema.md, "Migrations").
inline constexpr int kSchemaVersion = 3;
/// PRAGMA application_id of a fogrig run database ("FRIG").
inline constexpr std::int32_t kApplicationId = 0x46524947;

enum class RunStatus : std::uint8_t { running, completed, aborted, interrupted };
[[nodiscard]] const char* to_string(RunStatus s) noexcept;
[[nodiscard]] std::optional<RunStatus> parse_run_status(std::string_view s) noexcept;

enum class SegmentStatus : std::uint8_t {
  open,         ///< being recorded
  complete,     ///< the dwell ended as planned
  aborted,      ///< the run stopped (or paused) before the dwell ended
  interrupted,  ///< the writer died while it was open (set by recover)
};
[[nodiscard]] const char* to_string(SegmentStatus s) noexcept;

enum class Severity : std::uint8_t { info, warning, error };
[[nodiscard]] const char* to_string(Severity s) noexcept;

/// Errors of the store that are not SQLite's own (those are SQLite::Exception).
enum class store_errc {
  missing_database = 1,  ///< opening an existing database that is not there
  not_a_run_database,    ///< a SQLite file that fogrig did not create
  schema_too_new,        ///< written by a newer fogrig (user_version > kSchemaVersion)
  unknown_run,           ///< no run with that id
  bad_input,             ///< invalid argument (e.g. finishing a run that is not running)
  export_exists,         ///< an export would overwrite a file
};
[[nodiscard]] const std::error_category& store_category() noexcept;
[[nodiscard]] std::error_code make_error_code(store_errc e) noexcept;

/// A filter whose values a run holds (table run_filters).
struct FilterInfo {
  std::string filter;              ///< label: filtered_samples.filter
  std::string type;                ///< registry name (ckf, dfakf, ...)
  std::string params_json = "{}";  ///< parameters as a JSON object of strings
  std::string source = "live";     ///< "live" (during the run) or "refilter"
  std::string created_at;          ///< set by the store
};

/// What the runner knows when a run starts (table runs).
struct NewRun {
  std::string plan_name;
  std::string plan_path;
  std::string plan_text;  ///< verbatim
  std::string profile_path;
  std::string profile_text;
  std::string campaign;
  std::string devices_json = "{}";  ///< resolved device configuration (endpoints, links, limits)
  std::string software_version;
  std::string git_revision;
  double gyro_rate_hz = 0.0;
  std::int64_t step_count = 0;
  std::optional<RunId> resume_of;  ///< the aborted run this one continues
  std::vector<FilterInfo> filters;
};

/// The process that writes a run, to tell later whether it is still alive.
struct WriterIdentity {
  std::string host;
  std::int64_t pid = 0;
  std::string boot_id;          ///< /proc/sys/kernel/random/boot_id
  std::int64_t start_time = 0;  ///< process start, clock ticks since boot (/proc/PID/stat)
};

struct RunInfo {
  RunId run_id = 0;
  std::string campaign;
  std::string plan_name;
  std::string plan_path;
  std::string plan_text;
  std::string profile_path;
  std::string profile_text;
  std::string devices_json;
  std::string software_version;
  std::string git_revision;
  double gyro_rate_hz = 0.0;
  std::int64_t step_count = 0;
  std::string started_at;
  std::string ended_at;  ///< "" while running
  RunStatus status = RunStatus::running;
  std::string status_reason;
  std::optional<RunId> resume_of;
  WriterIdentity writer;
  std::int64_t sample_count = 0;          ///< committed samples
  std::optional<std::int64_t> last_t_ns;  ///< of the last committed sample
  /// Received but not stored (the recorder's queue was full): samples, and every other row
  /// (filtered values, telemetry, events, gaps). Written with the run's final status (v2).
  std::int64_t samples_not_stored = 0;
  std::int64_t rows_not_stored = 0;
};

/// The stored status's validity bit (samples.status & 4): KVH Format A's Z_VALID bit, the
/// meaning every database written so far has. For any frame format, bit 2 of the stored status
/// is the reading's validity (every validity bit of its description good) and the other bits
/// are the frame's status field as sent (its low byte); for Format A that is the status byte
/// unchanged (docs/store.md, "samples").
inline constexpr std::uint8_t kStatusValidBit = 0x04;
[[nodiscard]] constexpr std::uint8_t stored_status(std::uint64_t status_as_sent, bool valid) noexcept {
  return static_cast<std::uint8_t>((status_as_sent & 0xFFu & ~std::uint64_t{kStatusValidBit}) |
                                   (valid ? kStatusValidBit : 0u));
}

/// One raw gyro sample (table samples).
struct Sample {
  std::int64_t sample_index = 0;  ///< 0-based, consecutive good frames of the run
  std::int64_t t_ns = 0;          ///< host arrival time since the run start (monotonic)
  std::int64_t device_t_ns = 0;   ///< device time from the sequence counter (counts missed frames)
  std::uint8_t device_seq = 0;    ///< the frame counter's low byte (Format A: 0..127)
  std::uint8_t status = 0;        ///< stored_status(): bit 2 the validity, else as sent
  bool suspect = false;           ///< first frames after a configuration change
  double rate_dps = 0.0;          ///< not finite: stored as NULL (read back as NaN)
  double temperature_c = 0.0;     ///< idem
};

/// One filtered value (table filtered_samples), keyed by the raw sample it belongs to.
struct FilteredValue {
  std::int64_t sample_index = 0;
  double value = 0.0;     ///< NaN is stored as NULL (no value)
  std::int32_t flag = 0;  ///< filter-defined, 0 = nominal (e.g. detector flag, gated out)
};

/// One telemetry poll of one table axis (table table_telemetry).
struct TableTelemetry {
  std::int64_t t_ns = 0;
  std::optional<std::int64_t> sample_index;  ///< latest gyro sample at the poll
  int axis = 1;
  std::uint16_t mode = 0;    ///< register MODE_ACTUAL; stored by name
  std::uint16_t status = 0;  ///< axis STATUS bits
  double rate_dps = 0.0;
  double position_deg = 0.0;
  double accel_dps2 = 0.0;
  double following_error_deg = 0.0;
  std::uint16_t fault_code = 0;   ///< stored by name
  std::uint16_t reject_code = 0;  ///< stored by name
  double temperature_c = 0.0;
  std::uint32_t controller_counter = 0;
  std::uint32_t controller_time_us = 0;
};

/// Something that happened (table events): faults, gaps, rejects, reconnects, user actions.
struct Event {
  std::int64_t t_ns = 0;
  std::optional<std::int64_t> sample_index;
  std::string kind;  ///< e.g. gap, fault, reject, reconnect, stall, unplug, interlock, user, info
  Severity severity = Severity::info;
  std::string message;
  /// A JSON value, or "" for none. Text that is not JSON is stored as a JSON string (so a bad
  /// event never costs the batch of samples it travels with).
  std::string details_json;
};

/// A segment as the runner opens it: when the step's command is sent (settling starts).
struct SegmentStart {
  std::int64_t step_index = 0;  ///< 0-based index into the expanded plan
  std::string kind;             ///< rate, position, sine, rest, dwell, wait
  std::optional<int> axis;
  std::optional<double> commanded_rate_dps;
  std::optional<double> commanded_position_deg;
  std::optional<double> input_axis_rate_dps;  ///< commanded rate of the gyro's axis
  std::string label;
  std::string description;
  std::int64_t settle_start_index = 0;  ///< first sample after the command
  std::int64_t settle_start_t_ns = 0;
};

struct Segment {
  RunId run_id = 0;
  std::int64_t segment_index = 0;
  std::int64_t step_index = 0;
  std::string kind;
  std::optional<int> axis;
  std::optional<double> commanded_rate_dps;
  std::optional<double> commanded_position_deg;
  std::optional<double> input_axis_rate_dps;
  std::string label;
  std::string description;
  std::optional<std::int64_t> settle_start_index, settle_start_t_ns;
  std::optional<std::int64_t> dwell_start_index, dwell_start_t_ns;
  std::optional<std::int64_t> dwell_end_index, dwell_end_t_ns;  ///< end is exclusive
  SegmentStatus status = SegmentStatus::open;
  /// Gaps inside the dwell and the frames they lost (table gaps has each; 0 before schema v2).
  std::int64_t dwell_gaps = 0;
  std::int64_t dwell_gap_frames = 0;
};

/// Frames the gyro sent that never arrived, at one place of the sample stream (table gaps).
struct Gap {
  std::int64_t gap_index = 0;                 ///< 0, 1, ... in the run (set by the recorder)
  std::optional<std::int64_t> segment_index;  ///< the segment open at the time (none between)
  std::int64_t sample_index = 0;              ///< the first sample after the gap
  std::int64_t frames_missed = 0;
  std::int64_t device_start_t_ns = 0;  ///< device time of the first missing frame
  std::int64_t device_end_t_ns = 0;    ///< device time of the first frame after the gap
  std::int64_t t_ns = 0;               ///< host arrival of the first frame after the gap
  /// Where the step was: command, settle, hold, dwell, wait, between, paused, connect.
  std::string phase;
  /// What the runner did: continue, extend, repeat (the on_gap policy, in a dwell), gyro_stall
  /// (the gap reached gap_max), none (outside a dwell, or while paused).
  std::string action;
};

struct StoredEvent : Event {
  std::int64_t event_id = 0;
};

/// Raw samples as columns (what analysis wants: spans of doubles).
struct SampleColumns {
  std::vector<std::int64_t> sample_index, t_ns, device_t_ns;
  std::vector<std::uint8_t> device_seq, status, suspect;
  std::vector<double> rate_dps, temperature_c;  ///< temperature NaN where NULL
  [[nodiscard]] std::size_t size() const noexcept { return sample_index.size(); }
};

struct FilteredColumns {
  std::vector<std::int64_t> sample_index;
  std::vector<double> value;  ///< NaN where NULL
  std::vector<std::int32_t> flag;
  [[nodiscard]] std::size_t size() const noexcept { return sample_index.size(); }
};

/// Inclusive range of sample indices.
struct SampleRange {
  std::int64_t first = 0;
  std::int64_t last = INT64_MAX;
};

/// A min/max envelope of one series over equal runs of `bucket_samples` sample indices (the
/// monitor's plots): bucket b covers sample indices [first + b*bucket_samples, first +
/// (b+1)*bucket_samples). Buckets without a value are absent.
struct Envelope {
  std::int64_t first = 0;           ///< first sample index of bucket 0
  std::int64_t bucket_samples = 1;  ///< sample indices per bucket (>= 1)
  std::vector<std::int64_t> bucket;
  std::vector<std::int64_t> t_ns;   ///< host time of the bucket's first sample (raw only)
  std::vector<std::int64_t> device_t_ns;  ///< device time of the bucket's first sample (raw only)
  std::vector<std::int64_t> count;  ///< non-NULL values in the bucket
  std::vector<double> min, max, mean;
  [[nodiscard]] std::size_t size() const noexcept { return bucket.size(); }
};

/// Counts over a stored run (`fogrig show`).
struct RunCounters {
  std::int64_t samples = 0;
  std::optional<std::int64_t> first_t_ns, last_t_ns;
  std::int64_t missed_frames = 0;  ///< from device time: frames the device sent that are absent
  std::int64_t invalid = 0;        ///< status bit 2 (Z valid) clear
  std::int64_t suspect = 0;
  std::int64_t telemetry_rows = 0;
  std::int64_t segments = 0;
  std::int64_t segments_complete = 0;
  std::map<std::string, std::int64_t> filtered;  ///< rows per filter label
  std::map<std::string, std::int64_t> events;    ///< events per kind
  std::int64_t gaps = 0;                         ///< rows of table gaps
  std::int64_t gap_frames = 0;                   ///< frames they lost
  std::int64_t samples_not_stored = 0;           ///< runs.samples_not_stored
  std::int64_t rows_not_stored = 0;              ///< runs.rows_not_stored
};

/// A stored analysis result (table analysis_results).
struct AnalysisResult {
  std::int64_t result_id = 0;   ///< set by the store
  std::optional<RunId> run_id;  ///< nullopt for a campaign-wide result
  std::string campaign;
  std::string kind;    ///< allan, calibration, segment_metrics, ...
  std::string filter;  ///< "" = the raw signal
  std::optional<std::int64_t> segment_index;
  std::string software_version;
  std::string params_json = "{}";
  std::string result_json = "{}";
  std::string created_at;  ///< set by the store
};

}  // namespace fogrig::rig::store

template <>
struct std::is_error_code_enum<fogrig::rig::store::store_errc> : std::true_type {};
