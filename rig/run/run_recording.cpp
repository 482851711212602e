#include "run_recording.hpp"

#include <cmath>
#include <cstdio>
#include <iterator>
#include <limits>

#include "event_json.hpp"

namespace fogrig::rig {

using store::Severity;

void RunRecording::open(store::RunId id, const std::vector<std::string>& filter_labels,
                        const store::RecorderOptions& options, Clock::time_point t0) {
  run_id_ = id;
  recorder_ = std::make_unique<store::RunRecorder>(store_, id, filter_labels, options);
  t0_ = t0;
}

std::int64_t RunRecording::now_ns() const {
  return ns_of(Clock::now());
}

std::int64_t RunRecording::ns_of(Timestamp t) const {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t - t0_).count();
}

double RunRecording::device_elapsed_s() const noexcept {
  return first_device_t_ns_ ? static_cast<double>(last_device_t_ns_ - *first_device_t_ns_) * 1e-9
                            : 0.0;
}

void RunRecording::event(const std::string& kind, Severity sev, const std::string& message,
                         std::string details) {
  store::Event e;
  e.t_ns = now_ns();
  if (next_index_ > 0) e.sample_index = next_index_ - 1;
  e.kind = kind;
  e.severity = sev;
  e.message = message;
  e.details_json = std::move(details);
  if (recorder_ && !closed_ && !recorder_->add_event(e)) {
    rejected_ = true;
    // Kept for finish(): after a flush there is room again, and what happened must be said.
    if (sev != Severity::info && deferred_events_.size() < 1000) deferred_events_.push_back(e);
  }
  LiveEvent le{static_cast<double>(e.t_ns) * 1e-9, kind, store::to_string(sev), message};
  if (first_device_t_ns_) le.device_t_s = device_elapsed_s();
  for (auto* s : sinks_) s->on_event(le);
}

std::optional<store::Sample> RunRecording::add_sample(const drivers::GyroReading& r) {
  store::Sample s;
  s.sample_index = next_index_;
  s.t_ns = ns_of(r.host_arrival());
  s.device_t_ns = static_cast<std::int64_t>(std::llround(r.device_time.count() * 1e9));
  if (!first_device_t_ns_) first_device_t_ns_ = s.device_t_ns;
  last_device_t_ns_ = s.device_t_ns;
  s.device_seq = static_cast<std::uint8_t>(r.sequence & 0xFFu);
  s.status = store::stored_status(r.status, r.valid());
  s.suspect = r.suspect();
  s.rate_dps = r.rate().value;  // the mounting's channel ([mounting] channel)
  s.temperature_c = r.temperature_c.value_or(std::numeric_limits<double>::quiet_NaN());
  if (!recorder_->add_sample(s)) {
    rejected_ = true;
    return std::nullopt;
  }
  ++next_index_;
  return s;
}

bool RunRecording::add_filtered(std::span<const FilterPipeline::Output> outs,
                                const std::vector<std::string>& labels) {
  for (const auto& o : outs) {
    store::FilteredValue v{o.sample_index, o.value_dps, o.flags};
    if (!recorder_->add_filtered(o.filter, v)) {
      rejected_ = true;
      return false;
    }
    LiveFiltered lf{static_cast<std::uint64_t>(o.sample_index), labels[o.filter], o.value_dps,
                    (o.flags & 1) != 0};
    for (auto* k : sinks_) k->on_filtered(lf);
  }
  return true;
}

bool RunRecording::add_telemetry(const drivers::TableTelemetry& t, const std::vector<int>& axes) {
  for (const int a : axes) {
    const auto& ax = t.axis(a);
    store::TableTelemetry row;
    row.t_ns = ns_of(t.read_at);
    if (next_index_ > 0) row.sample_index = next_index_ - 1;
    row.axis = a;
    row.mode = ax.raw.mode_actual;
    row.status = ax.raw.status;
    row.rate_dps = ax.raw.rate_dps;
    row.position_deg = ax.raw.position_deg();
    row.accel_dps2 = ax.raw.accel_dps2;
    row.following_error_deg = ax.raw.following_error_deg;
    row.fault_code = ax.raw.fault_code;
    row.reject_code = ax.raw.reject_code;
    row.temperature_c = ax.raw.temperature_c;
    row.controller_counter = ax.raw.sample_counter;
    row.controller_time_us = ax.raw.timestamp_us;
    if (!recorder_->add_telemetry(row)) {
      rejected_ = true;
      return false;
    }
  }
  return true;
}

bool RunRecording::add_gap(store::Gap g) {
  if (segment_open_) g.segment_index = segment_;
  if (!recorder_->add_gap(g)) {
    rejected_ = true;
    return false;
  }
  return true;
}

void RunRecording::begin_segment(store::SegmentStart seg) {
  seg.settle_start_index = next_index_;
  seg.settle_start_t_ns = now_ns();
  segment_ = recorder_->begin_segment(seg);
  segment_open_ = true;
}

void RunRecording::mark_dwell_start(std::int64_t first) {
  recorder_->mark_dwell_start(segment_, first, now_ns());
}

void RunRecording::mark_dwell_end(std::int64_t end) {
  recorder_->mark_dwell_end(segment_, end, now_ns());
}

void RunRecording::end_segment(store::SegmentStatus status) {
  if (segment_open_) recorder_->end_segment(segment_, status);
  segment_open_ = false;
}

void RunRecording::check_queue(Clock::time_point now) {
  if (!recorder_ || closed_) return;
  const auto st = recorder_->stats();
  const double mib = 1.0 / (1024.0 * 1024.0);
  char queue[160];
  std::snprintf(queue, sizeof queue, "%zu rows (%.1f MiB) queued of %zu rows / %.0f MiB",
                st.queued_rows, static_cast<double>(st.queued_bytes) * mib, st.capacity_rows,
                static_cast<double>(st.capacity_bytes) * mib);
  if (st.blocked_for >= std::chrono::seconds(1)) {
    if (!store_blocked_ || now >= next_lock_report_) {
      store_blocked_ = true;
      next_lock_report_ = now + std::chrono::seconds(5);
      event("store", Severity::warning,
            "the run database has taken no commit for " +
                std::to_string(st.blocked_for.count() / 1000) + " s (" +
                (st.busy_retries > 0 ? "locked by another connection"
                                     : "another connection's lock, or a stalled disk") +
                "): recording goes on into the queue, " + queue + "; a full queue aborts the run");
    }
  } else if (store_blocked_ && st.blocked_for < std::chrono::seconds(1)) {
    store_blocked_ = false;
    event("store", Severity::info,
          "the run database takes commits again; " + std::string(queue) + " being written");
  }
  const double fill =
      std::max(st.capacity_rows ? static_cast<double>(st.queued_rows) / st.capacity_rows : 0.0,
               st.capacity_bytes ? static_cast<double>(st.queued_bytes) / st.capacity_bytes : 0.0);
  static constexpr double kLevels[] = {0.25, 0.5, 0.75, 0.9};
  if (fill < 0.1) fill_level_ = 0;
  while (fill_level_ < std::size(kLevels) && fill >= kLevels[fill_level_]) {
    event("store", Severity::warning,
          "recorder queue " + std::to_string(static_cast<int>(kLevels[fill_level_] * 100)) +
              " % full: " + queue + "; at 100 % the run is aborted");
    ++fill_level_;
  }
}

std::string RunRecording::fault_reason() const {
  const auto st = recorder_->stats();
  return !st.error.empty() ? "recorder writer failed: " + st.error
         : st.blocked_for >= std::chrono::seconds(1)
             ? "recorder queue full (" + std::to_string(st.queued_rows) + " rows, " +
                   std::to_string(st.queued_bytes >> 20) +
                   " MiB waiting): the run database has "
                   "taken no commit for " +
                   std::to_string(st.blocked_for.count() / 1000) + " s" +
                   (st.busy_retries > 0 ? " (locked by another connection)" : "")
             : "recorder queue full (" + std::to_string(st.queued_rows) + " of " +
                   std::to_string(st.capacity_rows) + " rows waiting): the disk cannot keep up";
}

bool RunRecording::finish(const Counters& c, store::RunStatus& status, std::string& reason) {
  const auto rs = recorder_->stats();
  const auto not_stored_rows = rs.rejected_rows - rs.rejected_samples;
  event("counters", Severity::info,
        "frames " + std::to_string(c.frames) + ", crc errors " + std::to_string(c.crc_errors) +
            ", frames lost " + std::to_string(c.frames_lost) + ", samples " +
            std::to_string(next_index_) + ", not stored " + std::to_string(rs.rejected_samples) +
            " samples and " + std::to_string(not_stored_rows) + " other rows",
        details_text(DetailsJson{{"frames", c.frames},
                                 {"crc_errors", c.crc_errors},
                                 {"frames_lost", c.frames_lost},
                                 {"samples", next_index_},
                                 {"stalls", c.stalls},
                                 {"stalls_without_loss", c.stalls_without_loss},
                                 {"gaps", c.gaps},
                                 {"repeats", c.repeats},
                                 {"unplugs", c.unplugs},
                                 {"samples_not_stored", rs.rejected_samples},
                                 {"rows_not_stored", not_stored_rows},
                                 {"store_blocked_ms", rs.blocked_total.count()},
                                 {"reason", reason}}));
  if (!deferred_events_.empty()) {
    recorder_->flush();
    for (const auto& e : deferred_events_) (void)recorder_->add_event(e, /*resubmit=*/true);
    deferred_events_.clear();
  }
  closed_ = true;
  try {
    recorder_->finish(status, reason);
  } catch (const std::exception& e) {
    // The recorder marks the run as far as it can before throwing.
    if (status == store::RunStatus::completed) status = store::RunStatus::aborted;
    reason += std::string(reason.empty() ? "" : "; ") + "recorder: " + e.what();
    try {
      store_.finish_run(run_id_, store::RunStatus::aborted, reason);
    } catch (...) {
      return false;  // it stays `running`: `fogrig recover` marks it interrupted
    }
  }
  return true;
}

}  // namespace fogrig::rig
