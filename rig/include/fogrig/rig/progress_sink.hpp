#pragma once
/// The terminal view of a run (a LiveSink): on a tty one status line rewritten in place (step
/// i/n, commanded and measured rate, time left in the step and in the run, live counters) with
/// warnings and errors printed above it; elsewhere (a log file, CI) plain lines: one per step,
/// one every `log_period` of wall time, and every warning and error. Called on the runner's
/// thread; it only formats and writes to its FILE*, at most every `tty_period`.
#include <chrono>
#include <cstdio>
#include <string>

#include "fogrig/rig/live_feed.hpp"

namespace fogrig::rig {

class ProgressSink : public LiveSink {
 public:
  /// `tty`: rewrite one line in place (pass isatty(fileno(out))).
  ProgressSink(std::FILE* out, bool tty,
               std::chrono::milliseconds log_period = std::chrono::seconds(5),
               std::chrono::milliseconds tty_period = std::chrono::milliseconds(200));
  void on_run_started(const LiveRunInfo& info) override;
  void on_sample(const LiveSample&) override {}
  void on_filtered(const LiveFiltered&) override {}
  void on_table(std::span<const LiveAxis>) override {}
  void on_progress(const LiveProgress& p) override;
  void on_counters(const LiveCounters& c) override { counters_ = c; }
  void on_event(const LiveEvent& e) override;
  void on_run_finished(const std::string& status, const std::string& reason) override;

  /// The status line for `p` and the last counters (what the tty shows; for tests).
  [[nodiscard]] std::string line(const LiveProgress& p) const;

 private:
  void clear_line();
  std::FILE* out_;
  bool tty_;
  std::chrono::milliseconds log_period_, tty_period_;
  std::chrono::steady_clock::time_point last_print_{};
  LiveRunInfo info_;
  LiveCounters counters_;
  std::size_t last_step_ = static_cast<std::size_t>(-1);
  std::string last_phase_;
  bool line_shown_ = false;
};

}  // namespace fogrig::rig
