#pragma once
/// The runner: executes a validated plan (plan.hpp) on a turntable and a gyro (driver_api),
/// recording everything into the run store (run_recorder.hpp) and publishing it to live views
/// (live_feed.hpp). Everything runs on ONE io_context, taken by reference, so that other actors
/// (the web monitor) can share it; the runner adds no threads of its own (the recorder's writer
/// thread and the drivers' workers are theirs).
///
///   connect --> configure gyro --> configure + activate table --> limits, tolerances, enable,
///   watchdog --> gyro active --> step 1 .. n --> stop --> close --> recorder.finish --> done
///                                    |
///          per step: command --> settle (criterion, then hold) --> dwell (N samples) --> next
///
/// Every sample is recorded from the moment the gyro is active until the table is stopped, and
/// run through every plan filter (live mode, fs from the gyro rate); segment marks (settle start,
/// dwell start/end) name sample indices. Missing frames (a jump of the gyro's device index) are
/// pushed to the filters as NaN and recorded as `gap` events and rows of the store's `gaps`.
///
/// Time: dwells, holds and `time` criteria count gyro frames (rate_hz x seconds) in device time,
/// so a run against an accelerated mock (RunnerOptions::speed) stores the same samples as at
/// speed 1; a lost frame counts as time passed (in a dwell: interlocks.on_gap). Timeouts that
/// are device-time quantities (settle and wait timeouts, gap_max, the pause timeout, the stop
/// verification) are divided by `speed`, never below 50 ms of wall time (device_to_wall); link
/// timeouts and the table watchdog are wall-clock and are not.
///
/// Stalls and gaps (docs/plans.md): a gyro stall that ends with no frame missed is a coalesced
/// event; frames lost for less than interlocks.gap_max are a gap the dwell rides through
/// (on_gap: continue, extend, repeat), the table running on; only a longer stall trips
/// gyro_stall (a stall still going on: after gap_max, but at least long_stall_min_wall).
///
/// Interlocks (Plan::interlocks): table fault, table link loss, gyro stall (gap_max reached),
/// gyro unplug, temperature out of range, and (always abort) recorder queue full / writer
/// failure (another connection's lock is waited out, not a failure), a failed
/// command or settle timeout, SIGINT/SIGTERM (handle_signals) and request_abort(). On every abort
/// path the table is commanded to stop (stop_all) and read back until no axis moves (when the
/// link allows; otherwise the event says so and the table's watchdog stops it), the run is
/// finished `aborted` with the reason, an `abort` event is recorded and the recorder is flushed.
/// `pause` stops the table, ends the step's segment `aborted`, waits for the condition to clear
/// (at most interlocks.pause_timeout, then abort) and repeats the step.
///
/// Threading: construct, start() and request_abort() on the io_context's thread (or before it
/// runs). The drivers, sinks and store must outlive the runner.
#include <boost/asio/io_context.hpp>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <utility>  // before Asio: GCC 12 + C++20
#include <vector>

#include "fogrig/drivers/endpoints.hpp"
#include "fogrig/drivers/gyroscope.hpp"
#include "fogrig/drivers/turntable.hpp"
#include "fogrig/rig/live_feed.hpp"
#include "fogrig/rig/plan.hpp"
#include "fogrig/rig/run_recorder.hpp"
#include "fogrig/rig/run_store.hpp"

namespace fogrig::rig {

struct RunnerOptions {
  /// Simulated-time factor of the devices (fogrig-mock --speed); 1 for real hardware.
  double speed = 1.0;
  /// Live views (terminal progress, monitor, tests); called on the io_context thread.
  std::vector<LiveSink*> sinks;
  /// Abort on SIGINT / SIGTERM (an asio::signal_set on the io_context). Tests turn it off.
  bool handle_signals = true;
  /// First step to execute (0-based; `fogrig run --resume`: the step after the last one
  /// completed by the aborted run).
  std::size_t first_step = 0;
  /// The aborted run this one continues (runs.resume_of).
  std::optional<store::RunId> resume_of;
  std::string software_version = "unknown";
  std::string git_revision = "unknown";
  store::RecorderOptions recorder;
  /// How often progress and counters go to the sinks (wall clock).
  std::chrono::milliseconds progress_period{100};
  /// A gyro stall still going on is acted on (interlocks.gyro_stall) after gap_max of device
  /// time, but never before this much wall time: until its frames come, nobody can tell a
  /// stopped gyro from frames a busy host (or an accelerated mock running behind) delivers late,
  /// and a pause throws the step's dwell away. A stall that has ended is judged by its frames.
  std::chrono::milliseconds long_stall_min_wall{1000};
};

/// What a finished run did.
struct RunOutcome {
  store::RunId run_id = 0;
  store::RunStatus status = store::RunStatus::running;
  std::string reason;                ///< why it aborted ("" when completed)
  std::uint64_t samples_stored = 0;  ///< committed raw samples
  std::uint64_t frames_lost = 0;     ///< frames the device sent that never arrived (gaps)
  /// Received but not stored (the recorder's queue was full): samples, and other rows.
  std::uint64_t samples_not_stored = 0;
  std::uint64_t rows_not_stored = 0;
  std::uint64_t gaps = 0;                 ///< rows of table gaps
  std::uint64_t stalls_without_loss = 0;  ///< stalls that ended with no frame missed
  /// The run's final status is in the database (false: it could not be written, e.g. the
  /// database stayed locked; the run is left `running` for `fogrig recover`).
  bool status_written = true;
  std::uint64_t steps_completed = 0;
  /// Index of the last step whose dwell completed (nullopt: none) — where a resume continues.
  std::optional<std::size_t> last_completed_step;
  double wall_s = 0.0;
  /// The table was read back stopped at the end (false: the link did not allow it).
  bool table_stopped_verified = false;
  /// The table's link was opened (false: the run ended before it was, nothing moved).
  bool table_connected = false;
};

class Runner {
 public:
  /// Prepares a run of `plan` (valid: plan_loader ok()). Nothing is opened or recorded yet.
  /// Throws filters::ParamError / std::invalid_argument for a filter the registry refuses.
  Runner(boost::asio::io_context& io, const plan::Plan& plan, drivers::Turntable& table,
         drivers::Gyroscope& gyro, store::RunStore& store, RunnerOptions options = {});
  ~Runner();
  Runner(const Runner&) = delete;
  Runner& operator=(const Runner&) = delete;

  /// Creates the run in the store (status `running`), starts the recorder and the state machine;
  /// returns the run id at once. `done` is called once, on the io_context thread, when the run
  /// has finished (completed or aborted) and everything is committed. Throws store errors.
  store::RunId start(std::function<void(const RunOutcome&)> done);
  /// Aborts the run (as an interlock would): stop the table, finish `aborted` with `reason`.
  void request_abort(const std::string& reason);
  /// start(), then runs `io` until the run is done; returns the outcome.
  RunOutcome run();

  [[nodiscard]] bool finished() const noexcept;
  [[nodiscard]] store::RunId run_id() const noexcept;

  class Impl;

 private:
  std::shared_ptr<Impl> impl_;
};

/// Where a resume of `run` continues: the step after the last segment recorded `complete`
/// (0 when none). Throws store_errc::unknown_run; std::invalid_argument when the run is not
/// `aborted` or `interrupted`, or its plan has a different name than `plan`.
[[nodiscard]] std::size_t resume_step(store::RunStore& store, store::RunId run,
                                      const plan::Plan& plan);

/// The driver's endpoint of a plan's table link: what `fogrig run` opens and what the runner's
/// messages name (TurntableEndpoint::describe(), "rtu:/dev/ttyUSB0 115200 8E1").
[[nodiscard]] drivers::TurntableEndpoint table_endpoint(const plan::TableLink& link);

}  // namespace fogrig::rig
