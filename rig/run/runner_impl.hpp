#pragma once
// The Runner's Asio shell (runner.hpp), private to rig/run: the step machine
// (step_machine.hpp) decides, this carries out its commands and feeds it. runner.cpp holds the
// lifecycle, the machine's commands and the sample stream; runner_devices.cpp the devices'
// sequences (connect, pause and resume, the safe stop, finishing) and the live progress.
// Recording is run_recording.hpp's, the backlog gate sample_gate.hpp's, stalls
// stall_watch.hpp's, command hints command_hints.hpp's.
#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>
#include <boost/asio/steady_timer.hpp>
#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <utility>  // before Asio: GCC 12 + C++20
#include <vector>

#include "command_hints.hpp"
#include "filter_pipeline.hpp"
#include "fogrig/rig/plan_timeline.hpp"
#include "fogrig/rig/runner.hpp"
#include "run_recording.hpp"
#include "sample_gate.hpp"
#include "stall_watch.hpp"
#include "step_machine.hpp"

namespace fogrig::rig {

// The names the shell's two files (runner.cpp, runner_devices.cpp) use.
namespace asio = boost::asio;
namespace tt = protocols::turntable;
using store::RunStatus;
using store::Severity;
using Clock = std::chrono::steady_clock;

class Runner::Impl : public std::enable_shared_from_this<Runner::Impl> {
 public:
  Impl(boost::asio::io_context& io, const plan::Plan& p, drivers::Turntable& table,
       drivers::Gyroscope& gyro, store::RunStore& st, RunnerOptions o);

  // ---- lifecycle ----------------------------------------------------------------------------

  store::RunId start(std::function<void(const RunOutcome&)> done);

  void request_abort(const std::string& reason) {
    run(m_.finish(store::RunStatus::aborted, reason));
  }

  [[nodiscard]] bool finished() const noexcept { return finished_; }
  [[nodiscard]] store::RunId run_id() const noexcept { return run_id_; }

  void detach() noexcept;

 private:
  using Op = std::function<void(drivers::Turntable::Done)>;

  /// A device-time timeout as wall time: divided by the speed, never below 50 ms (units.hpp).
  [[nodiscard]] Clock::duration timeout_wall(Seconds device) const;

  /// Runs ops in order; `done` gets the first error (the rest are skipped) or success.
  void chain(std::shared_ptr<std::vector<Op>> ops, std::size_t i, drivers::Turntable::Done done);
  void chain(std::vector<Op> ops, drivers::Turntable::Done done);

  // ---- the machine's commands -----------------------------------------------------------------

  void run(const Commands& cs);

  void execute(const Command& c);

  /// The table as the step machine sees it in telemetry `t`: the tickets of this run's commands.
  [[nodiscard]] TableView table_view(const drivers::TableTelemetry& t) const;

  /// The device time now on the sample index (SampleGate::position).
  [[nodiscard]] std::optional<double> position_now() const;

  void gate_now();

  void acknowledge(const CommandHints::Issued& h, bool acknowledged);

  /// Commands step `index` (generation `gen`) on the table; the machine hears how it went.
  void move(std::size_t index, std::uint64_t gen);

  void arm_step_timeout(Seconds device, std::uint64_t gen);

  // ---- connect and configure ------------------------------------------------------------------

  void connect();

  /// ENABLE is edge-triggered on the table: lower, then raise (also clears a latched disable).
  void add_enable_ops(std::vector<Op>& ops);

  // ---- samples --------------------------------------------------------------------------------

  void on_sample(const drivers::GyroReading& r);

  /// Frames `prev_dev`+1 .. `r`'s device index - 1 never arrived; `r` is stored as sample
  /// `sample_index`. Records the gap and gives it to the step machine.
  void on_gap(std::uint64_t missed, std::uint64_t prev_dev, const drivers::GyroReading& r,
              std::int64_t sample_index);

  void emit_filtered(std::span<const FilterPipeline::Output> outs);

  void recorder_fault();

  // ---- devices' events ------------------------------------------------------------------------

  void on_gyro_event(const drivers::GyroEvent& e);

  void on_table_event(const drivers::TableEvent& e);

  void on_telemetry(const drivers::TableTelemetry& t);

  // ---- pauses -----------------------------------------------------------------------------------

  /// The machine paused the run (on `cause`): stop the table, and give the pause `timeout`.
  void pause(Cause cause, Seconds timeout);

  /// While paused on a table fault: reset it once a second (it clears when its cause is gone).
  void try_fault_reset();

  /// Every cause cleared: the table is made ready again, then the machine repeats the step.
  void resume();

  void wait_signal();

  // ---- finishing ------------------------------------------------------------------------------

  /// The machine finished the run: stop the table (read back), close the devices, commit.
  void finish(store::RunStatus status, const std::string& reason);

  void stop_table();

  void verify_stopped();

  void close_devices();

  void finalize();

  // ---- progress -------------------------------------------------------------------------------

  void arm_progress();

  void publish_progress();

  void publish_counters();

  // ---- state ----------------------------------------------------------------------------------

  boost::asio::io_context& io_;
  const plan::Plan& plan_;
  drivers::Turntable& table_;
  drivers::Gyroscope& gyro_;
  store::RunStore& store_;
  RunnerOptions opt_;
  plan::Timeline timeline_;
  double rate_hz_;
  FilterPipeline pipeline_;
  StepMachine m_;
  RunRecording rec_;
  SampleGate gate_;
  CommandHints hints_;
  StallWatch stalls_watch_;
  boost::asio::steady_timer step_timer_, pause_timer_, progress_timer_, stop_timer_;
  boost::asio::signal_set signals_;
  std::vector<int> axes_;
  std::function<void(const RunOutcome&)> done_;
  Clock::time_point t0_{};
  Clock::time_point stop_deadline_{};
  Clock::time_point last_sample_at_{};

  store::RunId run_id_ = 0;
  std::int64_t step_start_index_ = 0;  // the current step's first sample (progress)
  bool have_device_index_ = false;
  std::uint64_t last_device_index_ = 0;
  std::uint64_t frames_lost_ = 0;
  bool filters_started_ = false;
  double measured_dps_ = 0.0;
  bool have_measured_ = false;
  bool gyro_link_up_ = true;
  bool closing_ = false;
  bool stop_verified_ = false;
  bool finished_ = false;
  store::RunStatus status_ = store::RunStatus::running;
  std::string reason_;
  std::uint64_t stalls_ = 0, unplugs_ = 0, table_errors_ = 0, gaps_ = 0;
  bool status_written_ = true;
  std::uint64_t ticks_ = 0;
  std::string stage_;
  bool table_connected_ = false;

  friend class Runner;
};

}  // namespace fogrig::rig
