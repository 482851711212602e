#pragma once
// The monitor's live data (monitor.hpp; docs/monitor.md, "Live"): the buckets the producer makes
// of samples and filter outputs, the batch it hands to the server through the one lock it only
// tries (Handoff), the counters both threads write, and the JSON of the live messages.
#include <nlohmann/json.hpp>

#include <atomic>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "fogrig/rig/live_feed.hpp"

namespace fogrig::rig::serve {

using ojson = nlohmann::ordered_json;

/// The value, or null when it is not finite (JSON has no NaN).
ojson finite(double v);

struct RawBucket {
  std::int64_t b = 0;
  double t_s = 0.0;
  double device_t_s = 0.0;  // device time of the bucket's first sample: the chart's x
  double min = 0.0, max = 0.0, sum = 0.0, cmd = 0.0;
  std::int64_t n = 0;
  double temp_sum = 0.0;  ///< gyro temperature [degC], averaged over the bucket
  std::int64_t temp_n = 0;
};

struct FiltBucket {
  std::int64_t b = 0;
  double sum = 0.0;
  std::int64_t n = 0;
  bool flag = false;
};

/// The live messages' parts: raw buckets (min/max/mean, command, temperature), filter buckets,
/// an axis, the progress, the counters, an event.
ojson raw_json(const auto& buckets) {
  ojson b = ojson::array(), t = ojson::array(), dev = ojson::array(), mn = ojson::array(),
        mx = ojson::array(), me = ojson::array(), cmd = ojson::array(), temp = ojson::array();
  for (const RawBucket& x : buckets) {
    b.push_back(x.b);
    t.push_back(x.t_s);
    dev.push_back(x.device_t_s);
    mn.push_back(x.n ? finite(x.min) : ojson(nullptr));
    mx.push_back(x.n ? finite(x.max) : ojson(nullptr));
    me.push_back(x.n ? finite(x.sum / static_cast<double>(x.n)) : ojson(nullptr));
    cmd.push_back(finite(x.cmd));
    temp.push_back(x.temp_n ? finite(x.temp_sum / static_cast<double>(x.temp_n)) : ojson(nullptr));
  }
  return ojson{{"b", b},     {"t_s", t},   {"device_t_s", dev}, {"min", mn},
               {"max", mx}, {"mean", me}, {"cmd", cmd},        {"temp_c", temp}};
}

ojson filt_json(const auto& buckets) {
  ojson b = ojson::array(), me = ojson::array(), fl = ojson::array();
  for (const FiltBucket& x : buckets) {
    b.push_back(x.b);
    me.push_back(x.n ? finite(x.sum / static_cast<double>(x.n)) : ojson(nullptr));
    fl.push_back(x.flag ? 1 : 0);
  }
  return ojson{{"b", b}, {"mean", me}, {"flag", fl}};
}

ojson axis_json(const LiveAxis& a);

ojson progress_json(const LiveProgress& p);

ojson counters_json(const LiveCounters& c);

ojson event_json(const LiveEvent& e);

/// A JSON document as sent (invalid UTF-8 replaced).
std::string dump(const ojson& j);

// ---- the producer -> server hand-off ------------------------------------------------------------

struct FilterBatch {
  std::string label;
  std::deque<FiltBucket> buckets;
};

/// What the producer made since the last hand-off (or, in the Handoff, what the server has not
/// taken yet). Samples are already bucketed, so its size is bounded by buckets, not samples.
struct LiveBatch {
  bool reset = false;  ///< a run started: `run` and `bucket_samples` are set, history restarts
  LiveRunInfo run;
  std::int64_t bucket_samples = 1;
  std::deque<RawBucket> raw;
  std::vector<FilterBatch> filters;
  std::deque<LiveEvent> events;
  std::optional<std::vector<LiveAxis>> table;
  std::optional<LiveProgress> progress;
  std::optional<LiveCounters> counters;
  std::optional<std::pair<std::string, std::string>> status;  ///< status, reason

  [[nodiscard]] bool empty() const {
    bool f = true;
    for (const auto& x : filters) f = f && x.buckets.empty();
    return !reset && raw.empty() && f && events.empty() && !table && !progress && !counters &&
           !status;
  }
};

constexpr std::size_t kMaxEvents = 200;  // an event storm must not grow memory

/// Keeps the newest `max` elements; returns how many were dropped.
template <class Q>
std::uint64_t keep_newest(Q& q, std::size_t max) {
  std::uint64_t n = 0;
  while (q.size() > max) {
    q.pop_front();
    ++n;
  }
  return n;
}

/// Appends `src` (newer) to `dst`; a reset in `src` replaces everything older.
std::uint64_t merge(LiveBatch& dst, LiveBatch&& src, std::size_t max_buckets);

/// The one place both threads touch: the producer only try_locks it.
struct Handoff {
  std::mutex m;
  LiveBatch batch;
};

/// Counters written by both threads and read by stats() from any.
struct SharedStats {
  std::atomic<std::uint64_t> clients{0}, updates_built{0}, messages_sent{0}, messages_dropped{0},
      http_requests{0}, connections{0}, accept_attempts{0}, accept_errors{0},
      connections_evicted{0}, connections_refused{0}, forbidden{0}, ws_too_big{0},
      live_handoffs_deferred{0}, live_buckets_dropped{0};
};

}  // namespace fogrig::rig::serve
