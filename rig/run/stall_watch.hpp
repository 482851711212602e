#pragma once
/// Gyro stalls (docs/plans.md "Stalls and gaps"), on the runner's io_context.
///
/// A stall (the driver's "no frame for stall_timeout_ms") is not an interruption by itself: a
/// starved host, a SIGSTOP or a busy monitor delays frames without losing any. How it ends
/// decides, by the device index (the runner's on_sample): no frame missed is a `stall` event
/// (coalesced, at most one a second: quiet()); frames missed are a gap (the step machine's).
/// A stall still going on (no frame yet) is acted on (interlocks.gyro_stall) after gap_max /
/// speed of wall time, but at least RunnerOptions::long_stall_min_wall: until frames come, a
/// stopped gyro and late frames look the same. Before acting the watch waits once more,
/// briefly: after the host itself did not run us, the frames of that time are queued behind
/// the timer's handler.
#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <utility>  // before Asio: GCC 12 + C++20

#include "fogrig/drivers/units.hpp"
#include "run_recording.hpp"

namespace fogrig::rig {

class StallWatch {
 public:
  using Clock = std::chrono::steady_clock;
  /// Called when a stall reached its limit, with the interlock's message (after its event).
  using OnLong = std::function<void(const std::string& message)>;
  /// True while the run is stopping: a stall reaching its limit then does nothing.
  using Stopping = std::function<bool()>;

  StallWatch(boost::asio::io_context& io, RunRecording& rec, double speed,
             std::chrono::milliseconds gap_max, std::chrono::milliseconds long_stall_min_wall,
             OnLong on_long, Stopping stopping);
  ~StallWatch();
  StallWatch(const StallWatch&) = delete;
  StallWatch& operator=(const StallWatch&) = delete;

  /// A stall began after the frame at `from` (the driver's, or the newest sample's).
  void open(Timestamp from);
  /// What the stall closed now was (none open: open = false).
  struct Closed {
    bool open = false;
    bool tripped = false;  ///< it reached its limit (the interlock has acted)
    Timestamp from{};
  };
  Closed close();
  [[nodiscard]] bool is_open() const noexcept { return state_->open; }
  /// A stall that ended with no frame missed (`wall_ms` long): counted, reported at most once
  /// a second.
  void quiet(double wall_ms);
  /// The run ends: the pending quiet stalls are reported now, the timers stop.
  void finish();
  [[nodiscard]] std::uint64_t quiet_stalls() const noexcept { return state_->quiet_stalls; }

 private:
  // Timer handlers hold this weakly: the watch may go before they run.
  struct State {
    bool open = false, tripped = false;
    int confirms = 0;
    std::uint64_t gen = 0;
    Timestamp from{};
    std::uint64_t quiet_stalls = 0, quiet_pending = 0;
    double quiet_longest_ms = 0.0;
    bool quiet_armed = false, have_quiet_report = false, finished = false;
    Clock::time_point quiet_reported_at{};
  };
  void arm_long(Clock::time_point deadline);
  void long_stall();
  void report_quiet(bool now_anyway);

  RunRecording& rec_;
  double speed_;
  std::chrono::milliseconds gap_max_, long_stall_min_wall_;
  OnLong on_long_;
  Stopping stopping_;
  boost::asio::steady_timer stall_timer_, quiet_timer_;
  std::shared_ptr<State> state_ = std::make_shared<State>();
};

}  // namespace fogrig::rig
