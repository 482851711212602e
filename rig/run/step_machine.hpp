#pragma once
/// The run's step machine: what the runner does with a plan's steps, as a pure state machine.
///
///   start_step --> move (command) --> command_done --> settle (criterion, then hold)
///              --> dwell (N samples) --> next_step --> start_step ... --> finish
///
/// Events go in (the table's state after a command and at each poll, gyro samples and gaps,
/// timers firing, interlocks tripping and clearing, the operator's stop) and commands come out,
/// in order (table commands, segment marks, gates, pauses, events, finish). Time is device time:
/// holds, dwells and `time` waits count samples (rate_hz x seconds), timeouts are device-time
/// durations the shell turns into wall time. No Asio, no clock, no I/O: the Runner (runner.cpp)
/// is the shell that feeds it and carries out its commands; tests/rig/step_machine_test.cpp
/// drives it without sockets or threads.
///
/// Interlocks (InterlockSupervisor): a trip while connecting aborts; `abort` finishes the run;
/// `pause` ends the step's segment `aborted`, asks for a table stop and waits for every cause to
/// clear (then `resume`, and the step repeats) or for pause_timeout (then abort). Gaps (frames
/// lost): the shell records one with gap_action() and gap_phase(), then gives it to gap():
/// longer than gap_max is gyro_stall's; in a dwell interlocks.on_gap decides (continue, extend,
/// repeat); in a hold or a `time` wait the lost frames count as time passed.
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "fogrig/rig/plan.hpp"
#include "fogrig/rig/store_types.hpp"
#include "interlock_supervisor.hpp"

namespace fogrig::rig {

/// One thing the machine asks its shell to do. Commands are carried out in the order given.
struct Command {
  enum class Kind : std::uint8_t {
    event,           ///< record and publish an event: event_kind, severity, message, details
    begin_segment,   ///< open the step's segment (segment; its settle starts at the next sample)
    dwell_start,     ///< the open segment's dwell starts at sample `sample`
    dwell_end,       ///< the open segment's dwell ends before sample `sample` (exclusive)
    end_segment,     ///< close the open segment with segment_status
    move,            ///< command step `step` on the table; answer command_done / command_failed
    arm_timeout,     ///< call step_timeout(generation) after `timeout` of device time
    cancel_timeout,  ///< the armed step timeout is no longer wanted
    gate,            ///< from now on only samples produced from now count (SampleGate::gate)
    confirm_hint,    ///< AT_RATE settled the step's hinted command
    start_filters,   ///< the live filters start (plan filters_start = first_dwell)
    next_step,       ///< call start_step() from the event loop, not from inside this call
    pause,           ///< stop the table; call pause_timed_out() after interlocks.pause_timeout
    resume,          ///< re-activate and enable the table, then call resumed()
    finish,          ///< stop the table, close the devices and end the run: run_status, reason
  };
  Kind kind = Kind::event;
  std::string event_kind;
  store::Severity severity = store::Severity::info;
  std::string message;
  std::string details;  ///< JSON, or "" (event_json.hpp)
  store::SegmentStart segment;
  store::SegmentStatus segment_status = store::SegmentStatus::complete;
  std::int64_t sample = 0;
  std::size_t step = 0;
  std::uint64_t generation = 0;
  Seconds timeout{0.0};  ///< device time
  Cause cause = Cause::table_fault;
  store::RunStatus run_status = store::RunStatus::running;
  std::string reason;
};
using Commands = std::vector<Command>;

/// The table as the machine sees it, per axis (index 1..3): whether the telemetry confirms the
/// command this run last sent on it (drivers::confirms: a controller update after the GO, RATE
/// at the demand / the position at the target), and whether the axis is faulted.
/// The axes a run drives: those with limits in the plan that the table has (limits of axes its
/// description lacks are ignored).
[[nodiscard]] std::vector<int> table_axes(const plan::Plan& p);

struct TableView {
  std::uint64_t poll = 0;  ///< the telemetry's poll counter
  std::array<bool, 4> confirmed{};
  std::array<bool, 4> faulted{};
  std::array<std::string, 4> fault;  ///< the fault's name (FaultCode), for the trip's message
};

/// What a gap does (the `action` of table gaps).
enum class GapAction : std::uint8_t { none, gyro_stall, continue_, extend, repeat };
[[nodiscard]] const char* to_string(GapAction a) noexcept;

class StepMachine {
 public:
  /// `plan` is valid (plan_loader ok()) and outlives the machine; execution starts at
  /// `first_step` (a resumption).
  explicit StepMachine(const plan::Plan& plan, std::size_t first_step = 0);

  // ---- events in --------------------------------------------------------------------------

  /// The devices are connected and configured: the steps begin.
  Commands connected();
  /// Starts the current step (after next_step, or a resume).
  Commands start_step();
  /// The `move` of the current step was acknowledged; `table` is the telemetry as it is now.
  /// Only for a current() generation.
  Commands command_done(const TableView& table);
  Commands command_failed(const std::string& error);
  /// A telemetry poll.
  Commands telemetry(const TableView& table);
  /// The step timeout armed with `generation` fired.
  Commands step_timeout(std::uint64_t generation);
  /// Sample `index` was recorded; `before_gate`: it was produced before the current gate. A
  /// pending dwell starts with it (before the filters see it).
  Commands sample_recorded(std::int64_t index, bool before_gate);
  /// The sample's own interlocks (temperature), what a pause waits for, and the step's count.
  Commands sample_seen(std::int64_t index, bool before_gate, double temperature_c,
                       bool gyro_link_up);
  /// What a gap of `missed` frames does now, and the phase it is recorded in (table gaps).
  [[nodiscard]] GapAction gap_action(std::uint64_t missed) const;
  [[nodiscard]] const char* gap_phase() const noexcept;
  /// The recorded gap: `counted` of its frames came after the gate (SampleGate::counted_in_gap);
  /// `sample_index` is the sample that ended it.
  Commands gap(GapAction action, std::uint64_t missed, std::int64_t counted,
               std::int64_t sample_index);
  /// An interlock tripped (the plan's reaction `reaction`), or a paused-for condition cleared.
  Commands trip(Cause cause, plan::Reaction reaction, const std::string& message);
  Commands clear(Cause cause);
  Commands pause_timed_out();
  /// The `resume` ops finished (`error` empty: they succeeded).
  Commands resumed(const std::string& error);
  /// The run ends (the operator's stop, a failure, or every step done).
  Commands finish(store::RunStatus status, const std::string& reason);
  /// Everything is committed.
  void done() noexcept { state_ = RunState::done; }

  // ---- queries ----------------------------------------------------------------------------

  [[nodiscard]] RunState state() const noexcept { return state_; }
  [[nodiscard]] bool stopping() const noexcept {
    return state_ == RunState::stopping || state_ == RunState::done;
  }
  /// The answer to a move / timeout of `generation` still concerns the running step.
  [[nodiscard]] bool current(std::uint64_t generation) const noexcept {
    return !stopping() && generation == generation_ && state_ == RunState::running;
  }
  [[nodiscard]] std::uint64_t generation() const noexcept { return generation_; }
  [[nodiscard]] bool paused_on(Cause c) const { return state_ == RunState::paused && il_.holds(c); }
  [[nodiscard]] std::size_t step_index() const noexcept { return step_index_; }
  /// The input-axis rate commanded now (the live views' reference).
  [[nodiscard]] double commanded_dps() const noexcept { return commanded_dps_; }
  /// The phase the progress shows: connect, command, settle, dwell, wait, paused, stopping, done.
  [[nodiscard]] const char* progress_phase() const noexcept;
  [[nodiscard]] std::uint64_t steps_completed() const noexcept { return steps_completed_; }
  [[nodiscard]] std::optional<std::size_t> last_completed_step() const noexcept {
    return last_completed_step_;
  }
  [[nodiscard]] std::uint64_t repeats() const noexcept { return repeats_; }
  [[nodiscard]] bool segment_open() const noexcept { return segment_open_; }

 private:
  // dwell_pending: the dwell starts at the first sample the gyro produced after the moment it was
  // begun (the gate), not at the next sample to arrive, which may be a backlog's.
  enum class Phase : std::uint8_t { command, settle, hold, dwell_pending, dwell, wait, between };

  [[nodiscard]] const plan::Step& step() const { return plan_.steps.at(step_index_); }
  [[nodiscard]] std::int64_t samples_for(Seconds s) const;
  [[nodiscard]] std::string step_no() const { return "step " + std::to_string(step_index_ + 1); }
  [[nodiscard]] bool criterion_met(const TableView& t, plan::SettleCriterion c, int axis) const;
  [[nodiscard]] const char* phase_text(Phase p) const noexcept;
  Commands take();

  void emit(Command c) { out_.push_back(std::move(c)); }
  void emit(Command::Kind k) {
    Command c;
    c.kind = k;
    emit(std::move(c));
  }
  void event(std::string kind, store::Severity sev, std::string message, std::string details = {});

  void do_start_step();
  void start_settle(const TableView& t);
  void arm_timeout(Seconds device, std::string what, bool abort = true);
  void check_settled(const TableView& t);
  void begin_hold(Seconds hold);
  void begin_dwell();
  void start_dwell(std::int64_t first);
  void end_dwell(std::int64_t end);
  void end_step(store::SegmentStatus status);
  void end_segment(store::SegmentStatus status);
  void start_wait(const TableView& t);
  void advance(std::int64_t index, bool before_gate, double temperature_c);
  void do_trip(Cause cause, plan::Reaction reaction, const std::string& message);
  void pause(Cause cause, const std::string& message);
  void do_clear(Cause cause);
  void do_finish(store::RunStatus status, const std::string& reason);

  const plan::Plan& plan_;
  double rate_hz_;
  std::vector<int> axes_;  // configured axes
  InterlockSupervisor il_;
  Commands out_;

  RunState state_ = RunState::connecting;
  Phase phase_ = Phase::between;
  Phase ended_in_ = Phase::command;  // between steps the progress shows the phase that ended
  std::size_t step_index_ = 0;
  std::uint64_t generation_ = 0;
  bool segment_open_ = false;
  std::int64_t samples_left_ = 0;
  std::int64_t temp_hold_left_ = 0;
  std::uint64_t poll_at_command_ = 0;
  std::string timeout_what_;
  bool timeout_aborts_ = true;
  double commanded_dps_ = 0.0;
  bool resuming_ = false;
  bool filters_started_ = false;
  std::uint64_t steps_completed_ = 0;
  std::optional<std::size_t> last_completed_step_;
  std::uint64_t repeats_ = 0;
};

}  // namespace fogrig::rig
