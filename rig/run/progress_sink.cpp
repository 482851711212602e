#include "fogrig/rig/progress_sink.hpp"

#include <cmath>

#include "fogrig/rig/plan_timeline.hpp"

namespace fogrig::rig {

namespace {
std::string clock_text(double s) {
  const auto t = static_cast<long long>(std::max(0.0, std::round(s)));
  char buf[32];
  if (t >= 3600)
    std::snprintf(buf, sizeof buf, "%lld:%02lld:%02lld", t / 3600, (t % 3600) / 60, t % 60);
  else
    std::snprintf(buf, sizeof buf, "%lld:%02lld", t / 60, t % 60);
  return buf;
}
}  // namespace

ProgressSink::ProgressSink(std::FILE* out, bool tty, std::chrono::milliseconds log_period,
                           std::chrono::milliseconds tty_period)
    : out_(out), tty_(tty), log_period_(log_period), tty_period_(tty_period) {}

void ProgressSink::on_run_started(const LiveRunInfo& info) {
  info_ = info;
  std::string filters;
  for (const auto& f : info.filters) filters.append(filters.empty() ? "" : ", ").append(f);
  // Times on the terminal are device time (the experiment's clock: step left, run left, the
  // events' [dev ...]); wall time is said as such, and only where --speed makes it differ.
  std::string wall;
  if (info.speed > 0.0 && info.speed != 1.0)
    wall = " (~" + plan::format_duration(Seconds(info.expected_duration_s / info.speed)) +
           " wall time at x" + plan::format_number(info.speed) + ")";
  std::fprintf(out_,
               "run %lld: plan '%s', %zu steps, expected %s of device time%s, gyro %.6g Hz, "
               "filters: %s\n",
               static_cast<long long>(info.run_id), info.plan_name.c_str(), info.step_count,
               plan::format_duration(Seconds(info.expected_duration_s)).c_str(), wall.c_str(),
               info.gyro_rate_hz, filters.empty() ? "none" : filters.c_str());
  std::fflush(out_);
}

std::string ProgressSink::line(const LiveProgress& p) const {
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "step %zu/%zu %-8s cmd %+9.3f deg/s  meas %+9.3f deg/s  step left %s  run left %s"
                "  | samples %llu stored %llu lost %llu crc %llu queue %llu",
                p.step_index + 1, p.step_count, p.phase.c_str(), p.commanded_dps, p.measured_dps,
                clock_text(p.step_left_s).c_str(), clock_text(p.run_left_s).c_str(),
                static_cast<unsigned long long>(counters_.frames),
                static_cast<unsigned long long>(counters_.samples_stored),
                static_cast<unsigned long long>(counters_.missed),
                static_cast<unsigned long long>(counters_.crc_errors),
                static_cast<unsigned long long>(counters_.store_queue_depth));
  return buf;
}

void ProgressSink::clear_line() {
  if (tty_ && line_shown_) {
    std::fputs("\r\x1b[K", out_);
    line_shown_ = false;
  }
}

void ProgressSink::on_progress(const LiveProgress& p) {
  const auto now = std::chrono::steady_clock::now();
  const bool new_step = p.step_index != last_step_ || p.phase != last_phase_;
  if (tty_) {
    if (!new_step && now - last_print_ < tty_period_) return;
    std::fputs("\r\x1b[K", out_);
    std::fputs(line(p).c_str(), out_);
    line_shown_ = true;
  } else {
    const bool step_changed = p.step_index != last_step_;
    if (!step_changed && now - last_print_ < log_period_) {
      last_phase_ = p.phase;
      return;
    }
    std::fprintf(out_, "%s\n", line(p).c_str());
  }
  std::fflush(out_);
  last_print_ = now;
  last_step_ = p.step_index;
  last_phase_ = p.phase;
}

void ProgressSink::on_event(const LiveEvent& e) {
  if (e.severity == "info" && e.kind != "abort" && e.kind != "pause" && e.kind != "resume")
    return;  // steps show in the status line; the store keeps every event
  clear_line();
  if (std::isfinite(e.device_t_s)) {
    std::fprintf(out_, "[dev %9.3f s] %s %s: %s\n", e.device_t_s, e.severity.c_str(),
                 e.kind.c_str(), e.message.c_str());
  } else {  // before the first sample: no device time yet
    std::fprintf(out_, "[dev         - s] %s %s: %s\n", e.severity.c_str(), e.kind.c_str(),
                 e.message.c_str());
  }
  std::fflush(out_);
}

void ProgressSink::on_run_finished(const std::string& status, const std::string& reason) {
  clear_line();
  std::fprintf(out_, "run %lld %s%s%s\n", static_cast<long long>(info_.run_id), status.c_str(),
               reason.empty() ? "" : ": ", reason.c_str());
  std::fflush(out_);
}

}  // namespace fogrig::rig
