#include "live_data.hpp"

#include <cmath>

namespace fogrig::rig::serve {

ojson finite(double v) {
  return std::isfinite(v) ? ojson(v) : ojson(nullptr);
}

ojson axis_json(const LiveAxis& a) {
  return {{"axis", a.axis},
          {"mode", a.mode},
          {"rate_dps", finite(a.rate_dps)},
          {"position_deg", finite(a.position_deg)},
          {"status", a.status},
          {"status_text", a.status_text},
          {"at_rate", (a.status & 0x0004) != 0},
          {"fault", a.fault}};
}

ojson progress_json(const LiveProgress& p) {
  return {{"step_index", p.step_index},
          {"step_count", p.step_count},
          {"step", p.step},
          {"phase", p.phase},
          {"axis", p.axis},
          {"commanded_dps", finite(p.commanded_dps)},
          {"measured_dps", finite(p.measured_dps)},
          {"step_left_s", finite(p.step_left_s)},
          {"run_left_s", finite(p.run_left_s)},
          {"run_elapsed_s", finite(p.run_elapsed_s)}};
}

ojson counters_json(const LiveCounters& c) {
  return {{"frames", c.frames},
          {"crc_errors", c.crc_errors},
          {"resync_bytes", c.resync_bytes},
          {"seq_gaps", c.seq_gaps},
          {"missed", c.missed},
          {"invalid", c.invalid},
          {"samples_stored", c.samples_stored},
          {"store_queue_depth", c.store_queue_depth},
          {"store_queue_high_water", c.store_queue_high_water},
          {"table_polls", c.table_polls},
          {"table_errors", c.table_errors},
          {"stalls", c.stalls},
          {"unplugs", c.unplugs},
          {"reconnects", c.reconnects}};
}

ojson event_json(const LiveEvent& e) {
  return {{"t_s", finite(e.t_s)},
          {"device_t_s", finite(e.device_t_s)},
          {"kind", e.kind},
          {"severity", e.severity},
          {"message", e.message}};
}

std::string dump(const ojson& j) {
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

std::uint64_t merge(LiveBatch& dst, LiveBatch&& src, std::size_t max_buckets) {
  if (src.reset) {
    dst = std::move(src);
    return 0;
  }
  std::uint64_t dropped = 0;
  for (auto& b : src.raw) dst.raw.push_back(b);
  dropped += keep_newest(dst.raw, max_buckets);
  for (auto& f : src.filters) {
    if (f.buckets.empty()) continue;
    FilterBatch* d = nullptr;
    for (auto& x : dst.filters)
      if (x.label == f.label) d = &x;
    if (!d) d = &dst.filters.emplace_back(FilterBatch{f.label, {}});
    for (auto& b : f.buckets) d->buckets.push_back(b);
    keep_newest(d->buckets, max_buckets);
  }
  for (auto& e : src.events) dst.events.push_back(std::move(e));
  keep_newest(dst.events, kMaxEvents);
  if (src.table) dst.table = std::move(src.table);
  if (src.progress) dst.progress = std::move(src.progress);
  if (src.counters) dst.counters = std::move(src.counters);
  if (src.status) dst.status = std::move(src.status);
  return dropped;
}

}  // namespace fogrig::rig::serve
