#include "step_machine.hpp"

#include <algorithm>
#include <cmath>

#include "event_json.hpp"
#include "fogrig/rig/plan_timeline.hpp"

namespace fogrig::rig {

using plan::Reaction;
using plan::SettleCriterion;
using plan::StepKind;
using store::RunStatus;
using store::SegmentStatus;
using store::Severity;
using K = Command::Kind;

const char* to_string(GapAction a) noexcept {
  switch (a) {
    case GapAction::none:
      return "none";
    case GapAction::gyro_stall:
      return "gyro_stall";
    case GapAction::continue_:
      return "continue";
    case GapAction::extend:
      return "extend";
    case GapAction::repeat:
      return "repeat";
  }
  return "?";
}

std::vector<int> table_axes(const plan::Plan& p) {
  std::vector<int> out;
  const auto& map = p.devices.table.map;
  for (int a = 1; a <= protocols::turntable::kAxisCount; ++a)
    if (p.axis_limits(a).configured && (!map || a <= map->axes)) out.push_back(a);
  return out;
}

StepMachine::StepMachine(const plan::Plan& p, std::size_t first_step)
    : plan_(p), rate_hz_(p.devices.gyro.link.rate_hz), axes_(table_axes(p)), step_index_(first_step) {}

Commands StepMachine::take() {
  Commands c;
  c.swap(out_);
  return c;
}

std::int64_t StepMachine::samples_for(Seconds s) const {
  return static_cast<std::int64_t>(std::llround(std::max(0.0, s.count()) * rate_hz_));
}

void StepMachine::event(std::string kind, Severity sev, std::string message, std::string details) {
  Command c;
  c.kind = K::event;
  c.event_kind = std::move(kind);
  c.severity = sev;
  c.message = std::move(message);
  c.details = std::move(details);
  emit(std::move(c));
}

// ---- phases ---------------------------------------------------------------------------------

const char* StepMachine::phase_text(Phase p) const noexcept {
  switch (p) {
    case Phase::command:
      return "command";
    case Phase::settle:
    case Phase::dwell_pending:
      return "settle";
    case Phase::hold:
      return "hold";
    case Phase::dwell:
      return "dwell";
    case Phase::wait:
      return "wait";
    case Phase::between:
      return "between";
  }
  return "?";
}

const char* StepMachine::gap_phase() const noexcept {
  if (state_ == RunState::connecting) return "connect";
  if (state_ == RunState::paused) return "paused";
  if (stopping()) return "stopping";
  return phase_text(phase_);
}

const char* StepMachine::progress_phase() const noexcept {
  switch (state_) {
    case RunState::connecting:
      return "connect";
    case RunState::paused:
      return "paused";
    case RunState::stopping:
      return "stopping";
    case RunState::done:
      return "done";
    case RunState::running:
      break;
  }
  // The progress names a hold "settle" and a pending dwell "dwell" (the gaps table is exact).
  const Phase p = phase_ == Phase::between ? ended_in_ : phase_;
  switch (p) {
    case Phase::hold:
      return "settle";
    case Phase::dwell_pending:
      return "dwell";
    default:
      return phase_text(p);
  }
}

// ---- steps ----------------------------------------------------------------------------------

Commands StepMachine::connected() {
  if (stopping()) return take();
  event("connect", Severity::info, "table active, axes enabled, gyro streaming");
  state_ = RunState::running;
  do_start_step();
  return take();
}

Commands StepMachine::start_step() {
  do_start_step();
  return take();
}

void StepMachine::do_start_step() {
  if (stopping() || state_ == RunState::paused) return;
  if (step_index_ >= plan_.steps.size()) return do_finish(RunStatus::completed, {});
  const auto& s = step();
  ++generation_;
  if (s.kind != StepKind::dwell && s.kind != StepKind::wait)
    commanded_dps_ = s.input_axis_rate.value;
  phase_ = Phase::command;

  Command seg;
  seg.kind = K::begin_segment;
  auto& g = seg.segment;
  g.step_index = static_cast<std::int64_t>(step_index_);
  g.kind = plan::to_string(s.kind);
  if (s.axis != 0) g.axis = s.axis;
  if (s.kind == StepKind::rate || s.kind == StepKind::position) g.commanded_rate_dps = s.rate.value;
  if (s.kind == StepKind::rest) g.commanded_rate_dps = 0.0;
  if (s.kind == StepKind::position) g.commanded_position_deg = s.position.value;
  g.input_axis_rate_dps = s.input_axis_rate.value;
  g.label = s.label;
  g.description = plan::describe(s);
  const std::string what =
      step_no() + "/" + std::to_string(plan_.steps.size()) + ": " + g.description;
  emit(std::move(seg));
  segment_open_ = true;
  event("step", Severity::info, what);

  Command mv;
  mv.kind = K::move;
  mv.step = step_index_;
  mv.generation = generation_;
  emit(std::move(mv));
}

Commands StepMachine::command_done(const TableView& t) {
  commanded_dps_ = step().input_axis_rate.value;
  poll_at_command_ = t.poll;
  start_settle(t);
  return take();
}

Commands StepMachine::command_failed(const std::string& error) {
  do_finish(RunStatus::aborted, step_no() + ": command failed: " + error);
  return take();
}

void StepMachine::start_settle(const TableView& t) {
  const auto& s = step();
  if (s.kind == StepKind::wait) return start_wait(t);
  if (s.kind == StepKind::dwell) return begin_dwell();
  if (s.kind == StepKind::sine) {
    // The settle cycles run before the dwell; counted in samples like any hold.
    const double f = s.sine.frequency_hz > 0 ? s.sine.frequency_hz : 1.0;
    return begin_hold(s.settle.hold + Seconds(s.sine.settle_cycles / f));
  }
  switch (s.settle.criterion) {
    case SettleCriterion::none:
      return begin_dwell();
    case SettleCriterion::time:
      return begin_hold(s.settle.hold);
    case SettleCriterion::at_rate:
    case SettleCriterion::in_position:
      phase_ = Phase::settle;
      arm_timeout(s.settle.timeout,
                  "settle criterion " + std::string(plan::to_string(s.settle.criterion)) +
                      " not reached within " + plan::format_duration(s.settle.timeout));
      check_settled(t);
      return;
  }
}

void StepMachine::arm_timeout(Seconds device, std::string what, bool abort) {
  timeout_what_ = std::move(what);
  timeout_aborts_ = abort;
  Command c;
  c.kind = K::arm_timeout;
  c.timeout = device;
  c.generation = generation_;
  emit(std::move(c));
}

Commands StepMachine::step_timeout(std::uint64_t generation) {
  if (!current(generation)) return take();
  const std::string msg = step_no() + ": " + timeout_what_;
  if (timeout_aborts_) {
    do_finish(RunStatus::aborted, msg);
  } else {
    event("timeout", Severity::warning, msg + " (on_timeout = continue)");
    end_step(SegmentStatus::complete);
  }
  return take();
}

/// True when the telemetry shows the criterion, from a poll after the command, for the command
/// this run sent (each axis's ticket), never a flag the table showed for an earlier demand.
bool StepMachine::criterion_met(const TableView& t, SettleCriterion c, int axis) const {
  if (t.poll <= poll_at_command_) return false;
  auto confirmed = [&](int a) {
    return a >= 1 && a <= 3 && t.confirmed[static_cast<std::size_t>(a)];
  };
  if (c == SettleCriterion::in_position) return axis != 0 && confirmed(axis);
  if (step().kind == StepKind::rest || axis == 0) {
    for (const int a : axes_)
      if (!confirmed(a)) return false;
    return true;
  }
  return confirmed(axis);
}

void StepMachine::check_settled(const TableView& t) {
  if (state_ != RunState::running || step_index_ >= plan_.steps.size()) return;
  if (phase_ != Phase::settle && phase_ != Phase::wait) return;
  const auto& s = step();
  if (phase_ == Phase::settle && criterion_met(t, s.settle.criterion, s.axis)) {
    emit(K::cancel_timeout);
    if (s.settle.criterion == SettleCriterion::at_rate) emit(K::confirm_hint);
    begin_hold(s.settle.hold);
  } else if (phase_ == Phase::wait && s.wait.until == plan::WaitUntil::at_rate &&
             criterion_met(t, SettleCriterion::at_rate, s.axis)) {
    emit(K::cancel_timeout);
    emit(K::confirm_hint);
    end_step(SegmentStatus::complete);
  }
}

/// A hold begun on a table event (never from the sample stream).
void StepMachine::begin_hold(Seconds hold) {
  emit(K::gate);
  const auto n = samples_for(hold);
  if (n == 0) return begin_dwell();
  phase_ = Phase::hold;
  samples_left_ = n;
}

/// A dwell begun on a table event: it starts at the first sample produced from now on.
void StepMachine::begin_dwell() {
  emit(K::gate);
  phase_ = Phase::dwell_pending;
}

/// The dwell's first sample is `first` (the current sample, or the next one after a hold).
void StepMachine::start_dwell(std::int64_t first) {
  const auto& s = step();
  Seconds d = s.dwell;
  if (s.kind == StepKind::sine) {
    const double f = s.sine.frequency_hz > 0 ? s.sine.frequency_hz : 1.0;
    d = Seconds(s.sine.cycles / f);
  }
  if (!filters_started_ && plan_.filters_start == plan::FilterStart::first_dwell) {
    filters_started_ = true;  // from the dwell's first sample on
    emit(K::start_filters);
  }
  Command c;
  c.kind = K::dwell_start;
  c.sample = first;
  emit(std::move(c));
  phase_ = Phase::dwell;
  samples_left_ = samples_for(d);
  if (samples_left_ == 0) end_dwell(first);
}

void StepMachine::end_dwell(std::int64_t end) {
  Command c;
  c.kind = K::dwell_end;
  c.sample = end;
  emit(std::move(c));
  last_completed_step_ = step_index_;
  ++steps_completed_;
  end_step(SegmentStatus::complete);
}

void StepMachine::end_segment(SegmentStatus status) {
  if (segment_open_) {
    Command c;
    c.kind = K::end_segment;
    c.segment_status = status;
    emit(std::move(c));
  }
  segment_open_ = false;
}

void StepMachine::end_step(SegmentStatus status) {
  end_segment(status);
  ended_in_ = phase_;
  phase_ = Phase::between;
  ++step_index_;
  ++generation_;
  emit(K::next_step);  // from the event loop, not from inside the sample handler
}

void StepMachine::start_wait(const TableView& t) {
  const auto& s = step();
  phase_ = Phase::wait;
  switch (s.wait.until) {
    case plan::WaitUntil::time:
      emit(K::gate);
      samples_left_ = samples_for(s.wait.duration);
      if (samples_left_ == 0) end_step(SegmentStatus::complete);
      return;
    case plan::WaitUntil::at_rate:
      arm_timeout(s.wait.timeout,
                  "AT_RATE not reached within " + plan::format_duration(s.wait.timeout),
                  !s.wait.continue_on_timeout);
      check_settled(t);
      return;
    case plan::WaitUntil::temperature:
      emit(K::gate);
      temp_hold_left_ = samples_for(s.wait.hold);
      arm_timeout(s.wait.timeout,
                  "temperature " + plan::format_number(s.wait.temperature_c) +
                      " degC not reached within " + plan::format_duration(s.wait.timeout),
                  !s.wait.continue_on_timeout);
      return;
  }
}

// ---- samples --------------------------------------------------------------------------------

Commands StepMachine::sample_recorded(std::int64_t index, bool before_gate) {
  if (state_ == RunState::running && phase_ == Phase::dwell_pending && !before_gate)
    start_dwell(index);
  return take();
}

Commands StepMachine::sample_seen(std::int64_t index, bool before_gate, double T,
                                  bool gyro_link_up) {
  // Interlocks on the sample itself, and what a pause waits for.
  const auto& range = plan_.interlocks.temperature_range_c;
  const bool temp_bad = range && std::isfinite(T) && (T < range->first || T > range->second);
  if (temp_bad && !stopping()) {
    do_trip(Cause::temperature, plan_.interlocks.temperature,
            "gyro temperature " + plan::format_number(T) + " degC outside [" +
                plan::format_number(range->first) + ", " + plan::format_number(range->second) +
                "] degC");
  }
  if (state_ == RunState::paused) {
    do_clear(Cause::gyro_stall);
    if (gyro_link_up) do_clear(Cause::gyro_unplug);
    if (!temp_bad) do_clear(Cause::temperature);
  }
  advance(index, before_gate, T);
  return take();
}

/// The step's view of one recorded sample.
void StepMachine::advance(std::int64_t index, bool before_gate, double T) {
  if (state_ != RunState::running || before_gate) return;
  switch (phase_) {
    case Phase::hold:
      // The dwell follows the hold's last sample directly.
      if (--samples_left_ <= 0) start_dwell(index + 1);
      break;
    case Phase::dwell:
      if (--samples_left_ <= 0) end_dwell(index + 1);
      break;
    case Phase::wait: {
      const auto& s = step();
      if (s.wait.until == plan::WaitUntil::time) {
        if (--samples_left_ <= 0) end_step(SegmentStatus::complete);
      } else if (s.wait.until == plan::WaitUntil::temperature) {
        if (std::isfinite(T) && std::abs(T - s.wait.temperature_c) <= s.wait.tolerance_c) {
          if (--temp_hold_left_ <= 0) {
            emit(K::cancel_timeout);
            end_step(SegmentStatus::complete);
          }
        } else {
          temp_hold_left_ = samples_for(s.wait.hold);
        }
      }
      break;
    }
    default:
      break;
  }
}

GapAction StepMachine::gap_action(std::uint64_t missed) const {
  const auto& il = plan_.interlocks;
  const double gap_ms = static_cast<double>(missed) / rate_hz_ * 1e3;
  const bool running = state_ == RunState::running;
  const bool long_gap = gap_ms >= static_cast<double>(il.gap_max.count());
  if (running && long_gap) return GapAction::gyro_stall;
  if (running && phase_ == Phase::dwell) {
    switch (il.on_gap) {
      case plan::GapPolicy::continue_:
        return GapAction::continue_;
      case plan::GapPolicy::extend:
        return GapAction::extend;
      case plan::GapPolicy::repeat:
        return GapAction::repeat;
    }
  }
  const bool timed =
      running && (phase_ == Phase::hold ||
                  (phase_ == Phase::wait && step().wait.until == plan::WaitUntil::time));
  return timed ? GapAction::continue_ : GapAction::none;
}

Commands StepMachine::gap(GapAction action, std::uint64_t missed, std::int64_t counted,
                          std::int64_t sample_index) {
  const auto& il = plan_.interlocks;
  const double gap_ms = static_cast<double>(missed) / rate_hz_ * 1e3;
  switch (action) {
    case GapAction::none:
      break;
    case GapAction::gyro_stall:
      do_trip(Cause::gyro_stall, il.gyro_stall,
              "gyro stall: " + std::to_string(missed) + " frames lost (" + format_ms(gap_ms) +
                  " ms of device time, gap_max_ms = " + std::to_string(il.gap_max.count()) + ")");
      break;
    case GapAction::repeat:
      // The step's segment ends `aborted` and the step starts again, the table running on (no
      // pause: the gap is over).
      event("repeat", Severity::warning,
            step_no() + ": " + std::to_string(missed) +
                " frames lost in the dwell (on_gap = repeat): the step starts again");
      ++generation_;
      emit(K::cancel_timeout);
      end_segment(SegmentStatus::aborted);
      ended_in_ = phase_;
      phase_ = Phase::between;
      ++repeats_;
      emit(K::next_step);
      break;
    case GapAction::extend:
      event(
          "gap", Severity::info,
          step_no() + ": the dwell is extended by " + format_ms(gap_ms) + " ms (on_gap = extend)");
      break;
    case GapAction::continue_:
      // Device time went on through the gap: the frames produced after the phase began count.
      samples_left_ -= counted;
      if (samples_left_ > 0) break;
      // The phase ended inside the gap: the sample after it belongs to what follows.
      if (phase_ == Phase::hold)
        start_dwell(sample_index);
      else if (phase_ == Phase::dwell)
        end_dwell(sample_index);
      else if (phase_ == Phase::wait)
        end_step(SegmentStatus::complete);
      break;
  }
  return take();
}

// ---- the table ------------------------------------------------------------------------------

Commands StepMachine::telemetry(const TableView& t) {
  if (state_ == RunState::running) {
    for (const int a : axes_)
      if (t.faulted[static_cast<std::size_t>(a)]) {
        do_trip(
            Cause::table_fault, plan_.interlocks.table_fault,
            "table axis " + std::to_string(a) + " FAULT " + t.fault[static_cast<std::size_t>(a)]);
        return take();
      }
    check_settled(t);
  } else if (paused_on(Cause::table_fault)) {
    bool faulted = false;
    for (const int a : axes_) faulted = faulted || t.faulted[static_cast<std::size_t>(a)];
    if (!faulted) do_clear(Cause::table_fault);
  }
  return take();
}

// ---- interlocks -----------------------------------------------------------------------------

Commands StepMachine::trip(Cause cause, Reaction reaction, const std::string& message) {
  do_trip(cause, reaction, message);
  return take();
}

void StepMachine::do_trip(Cause c, Reaction r, const std::string& message) {
  using V = InterlockSupervisor::Verdict;
  const auto v = il_.judge(c, r, state_);
  if (v == V::abort_connect) return do_finish(RunStatus::aborted, message);
  if (v == V::ignore || v == V::already_paused) return;
  event("interlock", Severity::error,
        std::string(cause_name(c)) + " -> " + plan::to_string(r) + ": " + message,
        details_text(DetailsJson{{"interlock", cause_name(c)}, {"reaction", plan::to_string(r)}}));
  if (v == V::abort) return do_finish(RunStatus::aborted, message);
  pause(c, message);
}

void StepMachine::pause(Cause c, const std::string& message) {
  il_.hold(c);
  if (state_ == RunState::paused) return;
  state_ = RunState::paused;
  ++generation_;
  emit(K::cancel_timeout);
  end_segment(SegmentStatus::aborted);
  event("pause", Severity::warning,
        "run paused at " + step_no() + " (" + message +
            "); the step repeats when it clears, at most " +
            plan::format_duration(plan_.interlocks.pause_timeout));
  Command p;
  p.kind = K::pause;
  p.cause = c;
  p.timeout = plan_.interlocks.pause_timeout;
  emit(std::move(p));
}

Commands StepMachine::clear(Cause cause) {
  do_clear(cause);
  return take();
}

void StepMachine::do_clear(Cause c) {
  if (state_ != RunState::paused || !il_.clear(c)) return;
  event("interlock", Severity::info, std::string(cause_name(c)) + " cleared");
  if (!il_.clear_of_all() || resuming_) return;
  resuming_ = true;
  emit(K::resume);
}

Commands StepMachine::pause_timed_out() {
  if (state_ == RunState::paused)
    do_finish(RunStatus::aborted, "paused for longer than " +
                                      plan::format_duration(plan_.interlocks.pause_timeout) + " (" +
                                      il_.held_names() + ")");
  return take();
}

Commands StepMachine::resumed(const std::string& error) {
  resuming_ = false;
  if (stopping()) return take();
  if (!error.empty()) {
    do_finish(RunStatus::aborted, "resume after pause failed: " + error);
    return take();
  }
  if (!il_.clear_of_all()) return take();  // tripped again meanwhile
  event("resume", Severity::info, "run resumed: repeating " + step_no());
  state_ = RunState::running;
  do_start_step();
  return take();
}

// ---- finishing ------------------------------------------------------------------------------

Commands StepMachine::finish(RunStatus status, const std::string& reason) {
  do_finish(status, reason);
  return take();
}

void StepMachine::do_finish(RunStatus status, const std::string& reason) {
  if (stopping()) return;
  state_ = RunState::stopping;
  ++generation_;
  end_segment(status == RunStatus::completed ? SegmentStatus::complete : SegmentStatus::aborted);
  if (status == RunStatus::aborted)
    event("abort", Severity::error, "run aborted: " + reason + "; stopping the table");
  else
    event("finish", Severity::info, "all steps done; stopping the table");
  Command f;
  f.kind = K::finish;
  f.run_status = status;
  f.reason = reason;
  emit(std::move(f));
}

}  // namespace fogrig::rig
