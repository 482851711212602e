// The monitor (monitor.hpp; docs/monitor.md): the public object and its LiveSink side. The
// LiveSink side (Monitor::Feed) stays on the caller's thread: it buckets samples and filter
// outputs and hands them to the server (server.hpp, on its own thread) through a lock it only
// tries.
#include <utility>  // before Asio: GCC 12 + C++20

#include "fogrig/rig/monitor.hpp"

#include <pthread.h>

#include <boost/asio/io_context.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>

#include <cmath>
#include <future>

#include "server.hpp"

namespace fogrig::rig {

using namespace serve;  // NOLINT: the monitor's parts (live_data.hpp, server.hpp)

// ---- the producer side (the caller's thread) ----------------------------------------------------

class Monitor::Feed : public std::enable_shared_from_this<Feed> {
 public:
  Feed(net::io_context& io, const MonitorOptions& o, std::shared_ptr<Handoff> h,
       std::shared_ptr<SharedStats> st)
      : timer(io),
        period(o.update_period),
        live_points_per_s(o.live_points_per_s),
        max_buckets(std::max<std::size_t>(
            1000, static_cast<std::size_t>(2.0 * o.history_s * o.live_points_per_s))),
        handoff(std::move(h)),
        stats(std::move(st)) {}

  void start() {
    if (stopped) return;
    arm();
  }

  void stop() {
    if (stopped) return;
    stopped = true;
    timer.cancel();
    flush_all();
    hand_off(true);  // the run is over: the last status may wait for the server's O(1) swap
  }

  /// Moves `pending` into the hand-off; without `wait`, only if the lock is free right now.
  void hand_off(bool wait) {
    if (pending.empty()) return;
    std::unique_lock l(handoff->m, std::defer_lock);
    if (wait) {
      l.lock();
    } else if (!l.try_lock()) {
      ++stats->live_handoffs_deferred;
      // Bounded while the server holds on: the oldest buckets go first.
      stats->live_buckets_dropped += keep_newest(pending.raw, max_buckets);
      for (auto& f : pending.filters) keep_newest(f.buckets, max_buckets);
      keep_newest(pending.events, kMaxEvents);
      return;
    }
    stats->live_buckets_dropped += merge(handoff->batch, std::move(pending), max_buckets);
    l.unlock();
    pending = LiveBatch{};
    for (const auto& f : filters) pending.filters.push_back(FilterBatch{f.label, {}});
  }

  void flush_raw() {
    if (!cur_raw) return;
    pending.raw.push_back(*cur_raw);
    cur_raw.reset();
  }
  void flush_filter(std::size_t i) {
    auto& f = filters[i];
    if (!f.cur) return;
    pending.filters[i].buckets.push_back(*f.cur);
    f.cur.reset();
  }
  void flush_all() {
    flush_raw();
    for (std::size_t i = 0; i < filters.size(); ++i) flush_filter(i);
  }

  struct Track {
    std::string label;
    std::optional<FiltBucket> cur;
  };

  net::steady_timer timer;
  std::chrono::milliseconds period;
  double live_points_per_s;
  std::size_t max_buckets;
  std::shared_ptr<Handoff> handoff;
  std::shared_ptr<SharedStats> stats;
  bool stopped = false;

  std::int64_t bucket_samples = 1;
  std::optional<RawBucket> cur_raw;
  std::vector<Track> filters;  ///< parallel to pending.filters
  std::size_t last_filter = 0;
  std::vector<LiveAxis> table;
  LiveBatch pending;

 private:
  void arm() {
    timer.expires_after(period);
    timer.async_wait([w = weak_from_this()](const boost::system::error_code& ec) {
      auto self = w.lock();
      if (ec || !self || self->stopped) return;
      self->hand_off(false);
      self->arm();
    });
  }
};

// ---- Monitor ------------------------------------------------------------------------------------

Monitor::Monitor(net::io_context& io, MonitorOptions options)
    : server_io_(std::make_unique<net::io_context>(1)) {
  auto handoff = std::make_shared<Handoff>();
  auto stats = std::make_shared<SharedStats>();
  feed_ = std::make_shared<Feed>(io, options, handoff, stats);
  impl_ = std::make_shared<Impl>(*server_io_, std::move(options), handoff, stats);
}

Monitor::~Monitor() {
  stop();
  // Running API work ends fast (its queries are interrupted); then the server thread, once its
  // connections are closed (live clients get at most 250 ms to take what was queued). A
  // connection that would hold it longer does not hold the exit: after 1 s the io_context stops.
  impl_->pool->join();
  if (thread_.joinable()) {
    if (done_.wait_for(std::chrono::seconds(1)) != std::future_status::ready) server_io_->stop();
    thread_.join();
  }
  feed_.reset();
  impl_.reset();
  server_io_.reset();  // what a stopped io_context still holds goes with it
}

void Monitor::start() {
  if (thread_.joinable() || stopping_) return;
  std::promise<void> done;
  done_ = done.get_future();
  auto* io = server_io_.get();
  const int nice = impl_->opt.thread_nice;
  net::post(*io, [impl = impl_] { impl->start(); });
  thread_ = std::thread([io, nice, done = std::move(done)]() mutable {
    (void)pthread_setname_np(pthread_self(), "fogrig-monitor");
    lower_thread_priority(nice);
    io->run();
    done.set_value();
  });
  feed_->start();
}

void Monitor::stop() {
  if (stopping_) return;
  stopping_ = true;
  feed_->stop();
  impl_->pool->stop();
  if (thread_.joinable()) net::post(*server_io_, [impl = impl_] { impl->stop_net(); });
}

std::uint16_t Monitor::port() const {
  return impl_->local.port();
}

std::string Monitor::url() const {
  const auto a = impl_->local.address();
  const std::string host = a.is_v6() ? "[" + a.to_string() + "]" : a.to_string();
  return "http://" + host + ":" + std::to_string(impl_->local.port()) + "/";
}

MonitorStats Monitor::stats() const {
  return impl_->read_stats();
}

void Monitor::post_to_server(std::function<void()> fn) {
  net::post(*server_io_, std::move(fn));
}

// ---- LiveSink (the caller's thread: cheap, never waits) -----------------------------------------

void Monitor::on_run_started(const LiveRunInfo& info) {
  auto& f = *feed_;
  f.cur_raw.reset();
  f.filters.clear();
  f.last_filter = 0;
  f.table.clear();
  f.pending = LiveBatch{};
  f.pending.reset = true;
  f.pending.run = info;
  f.pending.status = std::make_pair(std::string("running"), std::string());
  // About live_points_per_s buckets per wall second, whatever the device speed: at --speed 100
  // a bucket per sample would be 100x the messages and 60 s of history 600 000 buckets.
  const double speed = info.speed > 0.0 && std::isfinite(info.speed) ? info.speed : 1.0;
  f.bucket_samples = std::max<std::int64_t>(
      1, std::llround(info.gyro_rate_hz * speed / std::max(1.0, f.live_points_per_s)));
  f.pending.bucket_samples = f.bucket_samples;
  for (const auto& label : info.filters) {
    f.filters.push_back({label, {}});
    f.pending.filters.push_back(FilterBatch{label, {}});
  }
  f.hand_off(false);
}

void Monitor::on_sample(const LiveSample& s) {
  auto& f = *feed_;
  const std::int64_t b = static_cast<std::int64_t>(s.index) / f.bucket_samples;
  if (f.cur_raw && f.cur_raw->b != b) f.flush_raw();
  if (!f.cur_raw) {
    f.cur_raw = RawBucket{};
    f.cur_raw->b = b;
    f.cur_raw->t_s = s.t_s;
    f.cur_raw->device_t_s = s.device_t_s;
  }
  auto& r = *f.cur_raw;
  r.cmd = s.commanded_dps;
  if (std::isfinite(s.temperature_c)) {
    r.temp_sum += s.temperature_c;
    ++r.temp_n;
  }
  if (s.valid && std::isfinite(s.rate_dps)) {
    if (r.n == 0) {
      r.min = r.max = s.rate_dps;
    } else {
      r.min = std::min(r.min, s.rate_dps);
      r.max = std::max(r.max, s.rate_dps);
    }
    r.sum += s.rate_dps;
    ++r.n;
  }
  // A bucket is complete at its last index: flush now rather than at the next sample.
  if ((static_cast<std::int64_t>(s.index) + 1) % f.bucket_samples == 0) f.flush_raw();
}

void Monitor::on_filtered(const LiveFiltered& x) {
  auto& f = *feed_;
  if (f.filters.empty()) return;
  if (f.last_filter >= f.filters.size() || f.filters[f.last_filter].label != x.filter) {
    f.last_filter = f.filters.size();
    for (std::size_t i = 0; i < f.filters.size(); ++i)
      if (f.filters[i].label == x.filter) f.last_filter = i;
    if (f.last_filter == f.filters.size()) {  // a label the run did not announce: track it too
      f.filters.push_back({std::string(x.filter), {}});
      f.pending.filters.push_back(FilterBatch{std::string(x.filter), {}});
    }
  }
  const std::size_t i = f.last_filter;
  auto& t = f.filters[i];
  const std::int64_t b = static_cast<std::int64_t>(x.index) / f.bucket_samples;
  if (t.cur && t.cur->b != b) f.flush_filter(i);
  if (!t.cur) t.cur = FiltBucket{b, 0.0, 0, false};
  if (std::isfinite(x.value_dps)) {
    t.cur->sum += x.value_dps;
    ++t.cur->n;
  }
  t.cur->flag = t.cur->flag || x.flag;
  if ((static_cast<std::int64_t>(x.index) + 1) % f.bucket_samples == 0) f.flush_filter(i);
}

void Monitor::on_table(std::span<const LiveAxis> axes) {
  auto& f = *feed_;
  for (const auto& a : axes) {
    bool found = false;
    for (auto& x : f.table)
      if (x.axis == a.axis) {
        x = a;
        found = true;
      }
    if (!found) f.table.push_back(a);
  }
  f.pending.table = f.table;
}

void Monitor::on_progress(const LiveProgress& p) {
  feed_->pending.progress = p;
}

void Monitor::on_counters(const LiveCounters& c) {
  feed_->pending.counters = c;
}

void Monitor::on_event(const LiveEvent& e) {
  auto& q = feed_->pending.events;
  q.push_back(e);
  keep_newest(q, kMaxEvents);
}

void Monitor::on_run_finished(const std::string& status, const std::string& reason) {
  auto& f = *feed_;
  f.flush_all();
  f.pending.status = std::make_pair(status, reason);
  f.hand_off(false);
}

}  // namespace fogrig::rig
