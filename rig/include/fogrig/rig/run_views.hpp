#pragma once
/// How stored runs are shown, wherever they are shown: the JSON forms `fogrig show --json` and
/// `fogrig runs --json` print and the monitor serves (/api/runs, /api/runs/{id}), the device clock
/// they give times in, and the text of a store error for people. Shapes: docs/schema.md and
/// docs/monitor.md (a contract: add keys, never rename).
#include <nlohmann/json.hpp>

#include <cstdint>
#include <optional>
#include <string>
#include <system_error>
#include <vector>

#include "fogrig/rig/run_store.hpp"

namespace fogrig::rig::analysis {

/// The value, or JSON null when there is none.
template <class T>
nlohmann::json or_null(const std::optional<T>& v) {
  return v ? nlohmann::json(*v) : nlohmann::json(nullptr);
}

/// Run metadata as JSON (without the plan and profile texts unless `with_texts`).
nlohmann::json run_json(const store::RunInfo& r, bool with_texts);

/// Device time [s] since a run's first sample, of its sample indices: the experiment's clock,
/// which `show`, the report and the live views show (host times `t_ns` are wall time since the
/// start; they differ from it by the arrival latency, and by the factor with --speed).
class DeviceClock {
 public:
  DeviceClock(store::RunStore& store, store::RunId run);
  /// The device time of the sample (an index one past the last: the last plus one period);
  /// empty without an index or samples.
  [[nodiscard]] std::optional<double> at(std::optional<std::int64_t> sample_index) const;
  /// The same for a device_t_ns read from the samples table.
  [[nodiscard]] double of(std::int64_t device_t_ns) const;
  [[nodiscard]] bool has_samples() const noexcept { return origin_ns_.has_value(); }

 private:
  store::RunStore* store_;
  store::RunId run_;
  std::optional<std::int64_t> origin_ns_, last_ns_;
  std::int64_t last_index_ = -1;
  double period_s_ = 0.0;
};

/// The JSON forms `fogrig show --json` prints (and the monitor's /api/runs/{id} serves): each
/// time has its host value (`*_t_ns`) and its device time (`*_device_s`, `device_t_s`).
nlohmann::json segment_json(const store::Segment& s, const DeviceClock& clock);
nlohmann::json event_json(const store::StoredEvent& e, const DeviceClock& clock);
/// A gap (table gaps) as JSON, with the device time of its first missing frame.
nlohmann::json gap_json(const store::Gap& g, const DeviceClock& clock);
nlohmann::json counters_json(const store::RunCounters& c);
nlohmann::json filters_json(const std::vector<store::FilterInfo>& filters);
/// {"root", "runs": [{"run_id", "status", "status_reason", "step_count", "first_step",
/// "segments", "segments_complete"}...]} of the logical run `run` belongs to (a run and its
/// resumptions, store::logical_run()).
nlohmann::json logical_run_json(store::RunStore& store, store::RunId run);
/// Everything `fogrig show RUN --json` prints and /api/runs/{id} serves: run, filters,
/// counters, segments, events, gaps, logical_run, time_base.
nlohmann::json run_detail_json(store::RunStore& store, store::RunId run);

/// The message of a store error without the category's text appended by std::system_error.
std::string store_message(const std::system_error& e);

}  // namespace fogrig::rig::analysis
