#include "stall_watch.hpp"

#include <algorithm>
#include <cstdio>

#include "event_json.hpp"

namespace fogrig::rig {

namespace {

constexpr std::chrono::milliseconds kStallConfirm{10};
constexpr int kStallConfirms = 3;

}  // namespace

StallWatch::StallWatch(boost::asio::io_context& io, RunRecording& rec, double speed,
                       std::chrono::milliseconds gap_max,
                       std::chrono::milliseconds long_stall_min_wall, OnLong on_long,
                       Stopping stopping)
    : rec_(rec),
      speed_(speed),
      gap_max_(gap_max),
      long_stall_min_wall_(long_stall_min_wall),
      on_long_(std::move(on_long)),
      stopping_(std::move(stopping)),
      stall_timer_(io),
      quiet_timer_(io) {}

StallWatch::~StallWatch() {
  state_->finished = true;
}

void StallWatch::open(Timestamp from) {
  auto& s = *state_;
  if (s.open || stopping_()) return;
  s.open = true;
  s.tripped = false;
  s.confirms = 0;
  s.from = from;
  const auto wait =
      std::max<Clock::duration>(device_to_wall(Seconds(gap_max_), speed_), long_stall_min_wall_);
  arm_long(s.from + wait);
}

StallWatch::Closed StallWatch::close() {
  auto& s = *state_;
  const Closed was{s.open, s.tripped, s.from};
  if (!s.open) return was;
  s.open = false;
  ++s.gen;
  stall_timer_.cancel();
  return was;
}

void StallWatch::arm_long(Clock::time_point deadline) {
  const auto gen = ++state_->gen;
  stall_timer_.expires_at(deadline);
  std::weak_ptr<State> w = state_;
  stall_timer_.async_wait([this, w, gen, deadline](boost::system::error_code ec) {
    auto s = w.lock();
    if (!s || s->finished || ec || gen != s->gen || !s->open) return;
    const auto now = Clock::now();
    if (s->confirms < kStallConfirms && (s->confirms == 0 || now - deadline > kStallConfirm)) {
      ++s->confirms;
      return arm_long(now + kStallConfirm);
    }
    long_stall();
  });
}

void StallWatch::long_stall() {
  if (stopping_()) return;
  state_->tripped = true;
  const double device_ms =
      std::chrono::duration<double, std::milli>(Clock::now() - state_->from).count() * speed_;
  const std::string msg = "gyro stall: no frame for " + format_ms(device_ms) +
                          " ms of device time (gap_max_ms = " + std::to_string(gap_max_.count()) +
                          ")";
  rec_.event("stall", store::Severity::error, msg,
             details_text(DetailsJson{{"device_ms", fixed_decimals(device_ms, 1)},
                                      {"gap_max_ms", gap_max_.count()}}));
  on_long_(msg);
}

void StallWatch::quiet(double wall_ms) {
  auto& s = *state_;
  ++s.quiet_stalls;
  ++s.quiet_pending;
  s.quiet_longest_ms = std::max(s.quiet_longest_ms, wall_ms);
  report_quiet(false);
}

void StallWatch::report_quiet(bool now_anyway) {
  auto& s = *state_;
  if (s.quiet_pending == 0) return;
  const auto now = Clock::now();
  if (!now_anyway && s.have_quiet_report && now - s.quiet_reported_at < std::chrono::seconds(1)) {
    if (s.quiet_armed) return;
    s.quiet_armed = true;
    quiet_timer_.expires_at(s.quiet_reported_at + std::chrono::seconds(1));
    std::weak_ptr<State> w = state_;
    quiet_timer_.async_wait([this, w](boost::system::error_code ec) {
      auto st = w.lock();
      if (!st || st->finished) return;
      st->quiet_armed = false;
      if (!ec && !rec_.closed()) report_quiet(true);
    });
    return;
  }
  const std::string n = std::to_string(s.quiet_pending);
  rec_.event("stall", store::Severity::info,
             (s.quiet_pending == 1 ? std::string("gyro: no frame for ") +
                                         format_ms(s.quiet_longest_ms) + " ms (wall)"
                                   : "gyro: " + n + " stalls, the longest " +
                                         format_ms(s.quiet_longest_ms) + " ms (wall)") +
                 ", no frame missed: frames were late (a busy host or link), none lost; the "
                 "step goes on",
             details_text(DetailsJson{{"stalls", s.quiet_pending},
                                      {"frames_missed", 0},
                                      {"longest_wall_ms", fixed_decimals(s.quiet_longest_ms, 1)}}));
  s.quiet_pending = 0;
  s.quiet_longest_ms = 0.0;
  s.quiet_reported_at = now;
  s.have_quiet_report = true;
}

void StallWatch::finish() {
  close();
  quiet_timer_.cancel();
  report_quiet(true);
}

}  // namespace fogrig::rig
