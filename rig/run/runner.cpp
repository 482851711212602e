#include "fogrig/rig/runner.hpp"

#include <boost/asio/post.hpp>
#include <boost/asio/signal_set.hpp>
#include <boost/asio/steady_timer.hpp>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <deque>
#include <limits>
#include <set>
#include <stdexcept>

#include "filter_pipeline.hpp"
#include "fogrig/rig/plan_timeline.hpp"

namespace fogrig::rig {

namespace asio = boost::asio;
namespace tt = protocols::turntable;
using plan::Reaction;
using plan::SettleCriterion;
using plan::StepKind;
using store::RunStatus;
using store::Severity;
using Clock = std::chrono::steady_clock;

namespace {

/// The conditions an interlock watches (and a pause waits to clear).
enum class Cause : std::uint8_t { table_fault, link_loss, gyro_stall, gyro_unplug, temperature };

const char* cause_name(Cause c) {
  switch (c) {
    case Cause::table_fault:
      return "table fault";
    case Cause::link_loss:
      return "table link loss";
    case Cause::gyro_stall:
      return "gyro stall";
    case Cause::gyro_unplug:
      return "gyro unplug";
    case Cause::temperature:
      return "temperature out of range";
  }
  return "?";
}

std::string json_escape(const std::string& s) {
  std::string o;
  for (const char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    if (static_cast<unsigned char>(c) < 0x20) continue;
    o += c;
  }
  return o;
}

std::string hz_text(double hz) {
  char b[32];
  std::snprintf(b, sizeof b, "%g Hz", hz);
  return b;
}

std::int64_t samples_for(Seconds s, double rate_hz) {
  return static_cast<std::int64_t>(std::llround(std::max(0.0, s.count()) * rate_hz));
}

}  // namespace

class Runner::Impl : public std::enable_shared_from_this<Runner::Impl> {
 public:
  Impl(asio::io_context& io, const plan::Plan& p, drivers::Turntable& table,
       drivers::Gyroscope& gyro, store::RunStore& st, RunnerOptions o)
      : io_(io),
        plan_(p),
        table_(table),
        gyro_(gyro),
        store_(st),
        opt_(std::move(o)),
        timeline_(plan::compute_timeline(p)),
        rate_hz_(p.devices.gyro.link.rate_hz),
        pipeline_(p.filters, rate_hz_),
        step_timer_(io),
        pause_timer_(io),
        progress_timer_(io),
        stop_timer_(io),
        stall_timer_(io),
        quiet_timer_(io),
        signals_(io) {
    if (opt_.speed <= 0.0 || !std::isfinite(opt_.speed))
      throw std::invalid_argument("runner: speed must be > 0");
    for (int a = 1; a <= tt::kAxisCount; ++a)
      if (plan_.axis_limits(a).configured) axes_.push_back(a);
    step_index_ = opt_.first_step;
  }

  // ---- lifecycle ----------------------------------------------------------------------------

  store::RunId start(std::function<void(const RunOutcome&)> done) {
    done_ = std::move(done);
    store::NewRun nr;
    nr.plan_name = plan_.name;
    nr.plan_path = plan_.path;
    nr.plan_text = plan_.text;
    nr.profile_path = plan_.devices.profile_path;
    nr.profile_text = plan_.devices.profile_text;
    nr.campaign = plan_.campaign;
    nr.devices_json = plan::devices_json(plan_);
    nr.software_version = opt_.software_version;
    nr.git_revision = opt_.git_revision;
    nr.gyro_rate_hz = rate_hz_;
    nr.step_count = static_cast<std::int64_t>(plan_.steps.size());
    nr.resume_of = opt_.resume_of;
    for (const auto& f : plan_.filters)
      nr.filters.push_back({f.label, f.type, plan::params_json(f), "live", {}});
    run_id_ = store_.create_run(nr);
    recorder_ =
        std::make_unique<store::RunRecorder>(store_, run_id_, pipeline_.labels(), opt_.recorder);
    t0_ = Clock::now();

    LiveRunInfo info;
    info.run_id = run_id_;
    info.plan_name = plan_.name;
    info.campaign = plan_.campaign;
    info.filters = pipeline_.labels();
    info.gyro_rate_hz = rate_hz_;
    info.speed = opt_.speed;
    info.step_count = plan_.steps.size();
    // A resumption runs the remaining steps only (from rest: the step's start is close enough).
    info.expected_duration_s = timeline_.remaining(opt_.first_step, Seconds{0.0}).count();
    for (auto* s : opt_.sinks) s->on_run_started(info);

    std::string msg = "run " + std::to_string(run_id_) + " of plan '" + plan_.name + "' started";
    if (opt_.resume_of)
      msg += ", resuming run " + std::to_string(*opt_.resume_of) + " at step " +
             std::to_string(opt_.first_step + 1);
    if (opt_.speed != 1.0) msg += ", device speed x" + plan::format_number(opt_.speed);
    event("start", Severity::info, msg);

    std::weak_ptr<Impl> w = weak_from_this();
    gyro_.subscribe_samples([w](const drivers::GyroReading& r) {
      if (auto s = w.lock()) s->on_sample(r);
    });
    gyro_.subscribe_events([w](const drivers::GyroEvent& e) {
      if (auto s = w.lock()) s->on_gyro_event(e);
    });
    table_.subscribe_telemetry([w](const drivers::TableTelemetry& t) {
      if (auto s = w.lock()) s->on_telemetry(t);
    });
    table_.subscribe_events([w](const drivers::TableEvent& e) {
      if (auto s = w.lock()) s->on_table_event(e);
    });
    if (opt_.handle_signals) {
      signals_.add(SIGINT);
      signals_.add(SIGTERM);
      wait_signal();
    }
    arm_progress();
    phase_ = "connect";
    connect();
    return run_id_;
  }

  void request_abort(const std::string& reason) { finish(RunStatus::aborted, reason); }

  [[nodiscard]] bool finished() const noexcept { return finished_; }
  [[nodiscard]] store::RunId run_id() const noexcept { return run_id_; }

  void detach() noexcept {
    // The drivers outlive us: leave them without handlers that point here.
    try {
      gyro_.subscribe_samples([](const drivers::GyroReading&) {});
      gyro_.subscribe_events([](const drivers::GyroEvent&) {});
      table_.subscribe_telemetry([](const drivers::TableTelemetry&) {});
      table_.subscribe_events([](const drivers::TableEvent&) {});
    } catch (...) {
    }
    boost::system::error_code ec;
    signals_.cancel(ec);
  }

 private:
  using Op = std::function<void(drivers::Turntable::Done)>;

  // ---- small helpers --------------------------------------------------------------------------

  [[nodiscard]] std::int64_t now_ns() const {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - t0_).count();
  }
  [[nodiscard]] std::int64_t ns_of(Timestamp t) const {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(t - t0_).count();
  }
  /// A simulated-time duration as wall time at the device speed.
  [[nodiscard]] std::chrono::steady_clock::duration wall(Seconds sim) const {
    return std::chrono::duration_cast<std::chrono::steady_clock::duration>(sim / opt_.speed);
  }
  /// A device-time timeout as wall time: divided by the speed, never below 50 ms (units.hpp).
  [[nodiscard]] std::chrono::steady_clock::duration timeout_wall(Seconds device) const {
    return device_to_wall(device, opt_.speed);
  }
  [[nodiscard]] bool stopping() const { return state_ == State::stopping || state_ == State::done; }

  void event(const std::string& kind, Severity sev, const std::string& message,
             std::string details = {}) {
    store::Event e;
    e.t_ns = now_ns();
    if (next_index_ > 0) e.sample_index = next_index_ - 1;
    e.kind = kind;
    e.severity = sev;
    e.message = message;
    e.details_json = std::move(details);
    if (recorder_ && !recorder_closed_ && !recorder_->add_event(e)) {
      rejected_ = true;
      // Kept for finalize(): after a flush there is room again, and what happened must be said.
      if (sev != Severity::info && deferred_events_.size() < 1000) deferred_events_.push_back(e);
    }
    LiveEvent le{static_cast<double>(e.t_ns) * 1e-9, kind, store::to_string(sev), message};
    if (first_device_t_ns_)
      le.device_t_s = static_cast<double>(last_device_t_ns_ - *first_device_t_ns_) * 1e-9;
    for (auto* s : opt_.sinks) s->on_event(le);
  }

  /// Runs ops in order; `done` gets the first error (the rest are skipped) or success.
  void chain(std::shared_ptr<std::vector<Op>> ops, std::size_t i, drivers::Turntable::Done done) {
    if (i == ops->size()) return done({});
    auto self = shared_from_this();
    (*ops)[i]([self, ops, i, done = std::move(done)](std::error_code ec) mutable {
      if (ec) return done(ec);
      self->chain(ops, i + 1, std::move(done));
    });
  }
  void chain(std::vector<Op> ops, drivers::Turntable::Done done) {
    chain(std::make_shared<std::vector<Op>>(std::move(ops)), 0, std::move(done));
  }

  // ---- connect and configure ------------------------------------------------------------------

  void connect() {
    const auto& tl = plan_.devices.table;
    std::vector<Op> ops;
    ops.push_back([this](auto d) {
      stage_ = "gyro " + plan_.devices.gyro.port;
      gyro_.async_configure([this, d = std::move(d)](std::error_code ec) {
        // The driver timed the first frames (docs/drivers.md, "Checking the data rate"): say
        // both rates. Nothing has been recorded or moved yet.
        const auto& m = gyro_.counters().rate;
        if (ec == errc::rate_mismatch)
          stage_ += " (it sends frames at " + m.describe() + ", the plan's rate_hz is " +
                    hz_text(rate_hz_) + ": fix rate_hz, or set the device's rate)";
        else if (ec == errc::timeout && !m.measured())
          stage_ += " (too few frames to measure its data rate: is it sending?)";
        d(ec);
      });
    });
    ops.push_back([this](auto d) {
      event("connect", Severity::info, "gyro configured; connecting to the table");
      const auto& t = plan_.devices.table;
      stage_ = "table " + table_endpoint(t).describe();
      table_.async_configure(std::move(d));
    });
    ops.push_back([this](auto d) {
      table_connected_ = true;
      stage_ += " (activate: remote control)";
      table_.async_activate(std::move(d));
    });
    for (const int a : axes_) {
      const auto& L = plan_.axis_limits(a);
      tt::AxisLimits lim;
      lim.rate_dps = L.max_rate_dps;
      lim.accel_dps2 = L.max_accel_dps2;
      if (L.cable_wrap_deg) {
        lim.position_low_deg = L.cable_wrap_deg->first;
        lim.position_high_deg = L.cable_wrap_deg->second;
        lim.position_limits_active = true;
      }
      tt::AxisTolerances tol;
      tol.at_rate_tol_dps = tl.at_rate_tolerance_dps;
      tol.in_position_tol_deg = tl.in_position_tolerance_deg;
      tol.settle_ms =
          static_cast<std::uint16_t>(std::clamp<long long>(tl.settle_time.count(), 0, 65535));
      ops.push_back([this, a, lim](auto d) { table_.async_set_limits(a, lim, std::move(d)); });
      ops.push_back([this, a, tol](auto d) { table_.async_set_tolerances(a, tol, std::move(d)); });
    }
    add_enable_ops(ops);
    ops.push_back(
        [this](auto d) { table_.async_set_watchdog(plan_.devices.table.watchdog, std::move(d)); });
    ops.push_back([this](auto d) {
      stage_ = "gyro " + plan_.devices.gyro.port + " (start streaming)";
      gyro_.async_activate(std::move(d));
    });
    auto self = shared_from_this();
    chain(std::move(ops), [self](std::error_code ec) {
      if (self->stopping()) return;
      if (ec)
        return self->finish(RunStatus::aborted,
                            "connect failed: " + self->stage_ + ": " + ec.message());
      self->event("connect", Severity::info, "table active, axes enabled, gyro streaming");
      self->state_ = State::running;
      self->start_step();
    });
  }

  /// ENABLE is edge-triggered on the table: lower, then raise (also clears a latched disable).
  void add_enable_ops(std::vector<Op>& ops) {
    for (const int a : axes_) {
      ops.push_back([this, a](auto d) { table_.async_enable(a, false, std::move(d)); });
      ops.push_back([this, a](auto d) { table_.async_enable(a, true, std::move(d)); });
    }
  }

  // ---- steps ----------------------------------------------------------------------------------

  enum class State : std::uint8_t { connecting, running, paused, stopping, done };
  // dwell_pending: the dwell starts at the first sample the gyro produced after the moment it was
  // begun (see gate_now), not at the next sample to arrive, which may be a backlog's.
  enum class StepPhase : std::uint8_t { command, settle, hold, dwell_pending, dwell, wait, between };

  [[nodiscard]] const plan::Step& step() const { return plan_.steps.at(step_index_); }

  void start_step() {
    if (stopping() || state_ == State::paused) return;
    if (step_index_ >= plan_.steps.size()) return finish(RunStatus::completed, {});
    const auto& s = step();
    ++step_generation_;
    step_start_index_ = next_index_;
    if (s.kind != StepKind::dwell && s.kind != StepKind::wait)
      commanded_dps_ = s.input_axis_rate.value;
    phase_ = "command";
    step_phase_ = StepPhase::command;

    store::SegmentStart seg;
    seg.step_index = static_cast<std::int64_t>(step_index_);
    seg.kind = plan::to_string(s.kind);
    if (s.axis != 0) seg.axis = s.axis;
    if (s.kind == StepKind::rate || s.kind == StepKind::position)
      seg.commanded_rate_dps = s.rate.value;
    if (s.kind == StepKind::rest) seg.commanded_rate_dps = 0.0;
    if (s.kind == StepKind::position) seg.commanded_position_deg = s.position.value;
    seg.input_axis_rate_dps = s.input_axis_rate.value;
    seg.label = s.label;
    seg.description = plan::describe(s);
    seg.settle_start_index = next_index_;
    seg.settle_start_t_ns = now_ns();
    segment_ = recorder_->begin_segment(seg);
    segment_open_ = true;
    event("step", Severity::info,
          "step " + std::to_string(step_index_ + 1) + "/" + std::to_string(plan_.steps.size()) +
              ": " + seg.description);
    publish_progress();

    const auto gen = step_generation_;
    auto self = shared_from_this();
    const auto hint = issue_hint(s);
    auto after_command = [self, gen, hint](std::error_code ec) {
      const bool cancelled =
          self->stopping() || gen != self->step_generation_ || self->state_ != State::running;
      // Not acknowledged: the filters have the hint all the same, so it is recorded as given.
      if (cancelled || ec) self->acknowledge_hint(hint, /*acknowledged=*/false);
      if (cancelled) return;
      if (ec)
        return self->finish(RunStatus::aborted, "step " + std::to_string(self->step_index_ + 1) +
                                                    ": command failed: " + ec.message());
      self->acknowledge_hint(hint);
      self->commanded_dps_ = self->step().input_axis_rate.value;
      self->poll_at_command_ = self->table_.telemetry().poll;
      self->start_settle();
    };

    switch (s.kind) {
      case StepKind::rate:
        table_.async_set_rate(s.axis, s.rate, s.accel, after_command);
        break;
      case StepKind::position:
        if (s.relative)
          table_.async_move_by(s.axis, s.position, s.rate, s.accel, after_command);
        else
          table_.async_move_to(s.axis, s.position, s.rate, s.accel, after_command);
        break;
      case StepKind::sine: {
        drivers::SineDemand d;
        d.amplitude = Deg{s.sine.amplitude_deg};
        d.frequency_hz = s.sine.frequency_hz;
        d.phase = Deg{s.sine.phase_deg};
        d.cycles = s.sine.settle_cycles + s.sine.cycles;
        d.ramp_accel = s.accel;
        table_.async_sine(s.axis, d, after_command);
        break;
      }
      case StepKind::rest: {
        std::vector<Op> ops;
        for (const int a : axes_)
          ops.push_back([this, a, acc = s.accel](auto d) {
            table_.async_set_rate(a, DegPerSec{0.0}, acc, std::move(d));
          });
        chain(std::move(ops), after_command);
        break;
      }
      case StepKind::dwell:
      case StepKind::wait:
        asio::post(io_, [after_command] { after_command({}); });
        break;
    }
  }

  void start_settle() {
    const auto& s = step();
    if (s.kind == StepKind::wait) return start_wait();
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
        phase_ = "settle";
        step_phase_ = StepPhase::settle;
        arm_step_timeout(s.settle.timeout,
                         "settle criterion " + std::string(plan::to_string(s.settle.criterion)) +
                             " not reached within " + plan::format_duration(s.settle.timeout));
        check_settled(table_.telemetry());
        return;
    }
  }

  void arm_step_timeout(Seconds sim, std::string what, bool abort = true) {
    const auto gen = step_generation_;
    step_timer_.expires_after(timeout_wall(sim));
    std::weak_ptr<Impl> w = weak_from_this();
    step_timer_.async_wait([w, gen, what = std::move(what), abort](boost::system::error_code ec) {
      auto self = w.lock();
      if (!self || ec || self->stopping() || gen != self->step_generation_ ||
          self->state_ != State::running)
        return;
      const std::string msg = "step " + std::to_string(self->step_index_ + 1) + ": " + what;
      if (abort) return self->finish(RunStatus::aborted, msg);
      self->event("timeout", Severity::warning, msg + " (on_timeout = continue)");
      self->end_step(store::SegmentStatus::complete);
    });
  }

  /// True when the telemetry shows the step's criterion, from a poll after the command, for the
  /// command this run sent: each axis's ticket (drivers::confirms: a controller update after
  /// the GO, RATE at the demand / the position at the target), never a flag the table showed
  /// for an earlier demand (another client's, or the one before a GO the table never saw).
  [[nodiscard]] bool criterion_met(const drivers::TableTelemetry& t, const plan::Step& s,
                                   SettleCriterion c, int axis) const {
    if (t.poll <= poll_at_command_) return false;
    auto confirmed = [&](int a) {
      const auto ticket = table_.last_command(a);
      return ticket && drivers::confirms(*ticket, t.axis(a));
    };
    if (c == SettleCriterion::in_position) return axis != 0 && confirmed(axis);
    if (s.kind == StepKind::rest || axis == 0) {
      for (const int a : axes_)
        if (!confirmed(a)) return false;
      return true;
    }
    return confirmed(axis);
  }

  void check_settled(const drivers::TableTelemetry& t) {
    if (state_ != State::running || step_index_ >= plan_.steps.size()) return;
    if (step_phase_ != StepPhase::settle && step_phase_ != StepPhase::wait) return;
    const auto& s = step();
    if (step_phase_ == StepPhase::settle && criterion_met(t, s, s.settle.criterion, s.axis)) {
      step_timer_.cancel();
      if (s.settle.criterion == SettleCriterion::at_rate) confirm_hint();
      begin_hold(s.settle.hold);
    } else if (step_phase_ == StepPhase::wait && s.wait.until == plan::WaitUntil::at_rate &&
               criterion_met(t, s, SettleCriterion::at_rate, s.axis)) {
      step_timer_.cancel();
      confirm_hint();
      end_step(store::SegmentStatus::complete);
    }
  }

  // ---- command hints (ALGORITHMS.md §13, docs/plans.md "Command hints") ------------------------
  //
  // A rate or rest step that changes the input-axis rate is a hint for the filters that take
  // them (cskf): given when the command is sent (position `from`), and again when the table has
  // acknowledged it, with the interval [from, acknowledged] in which the table got the GO. The
  // AT_RATE that settles the step confirms the end. Positions are device time, estimated like
  // the backlog gate (min latency), on the sample index. Each acknowledged hint and confirmation
  // is also an event (kind "hint"), from which `fogrig refilter` gives offline filters the same.

  struct IssuedHint {
    bool valid = false;
    double from = 0.0;  // sample position when the command was sent
    // The newest recorded sample `from` was extrapolated from: with it `fogrig refilter` puts the
    // hint where the live filter had it when frames were missing (a stall extrapolates past them).
    std::int64_t base = 0;
    double delta_dps = 0.0, accel_dps2 = 0.0;
    int axis = 0;
  };

  /// The device time now as a position on the sample index (the newest sample's index plus the
  /// device time since it), or nullopt before the first sample.
  [[nodiscard]] std::optional<double> sample_position_now() const {
    if (!have_latency_ || next_index_ == 0) return std::nullopt;
    const double device_now = (steady_s(Clock::now()) - latency_min_s_) * opt_.speed;
    return static_cast<double>(next_index_ - 1) + (device_now - last_device_s_) * rate_hz_;
  }

  /// The hint of a step about to be commanded (rate steps on the input axis, rests), given to
  /// the pipeline at once; invalid for other steps or when the input-axis rate does not change.
  /// A dwell or wait commands nothing: a wait until AT_RATE still confirms the hint before it.
  IssuedHint issue_hint(const plan::Step& s) {
    IssuedHint h;
    if (s.kind == StepKind::dwell || s.kind == StepKind::wait) return h;
    hint_confirmable_ = false;
    const int in_axis = plan_.mounting.input_axis;
    if (!(s.kind == StepKind::rest || (s.kind == StepKind::rate && s.axis == in_axis))) return h;
    const auto pos = sample_position_now();
    if (!pos) return h;
    // The change from what the table does now (after a pause or at the start it is at rest,
    // whatever the plan's previous step commanded).
    const auto& tel = table_.telemetry();
    const double now_dps = tel.poll > 0 ? tel.axis(in_axis).rate().value : 0.0;
    const double dw = plan_.mounting.polarity * (s.input_axis_rate.value - now_dps);
    if (!(std::abs(dw) > plan_.devices.table.at_rate_tolerance_dps)) return h;
    h = {true, *pos, static_cast<std::int64_t>(next_index_) - 1, dw, s.accel.value, in_axis};
    pipeline_.hint({h.from, 0.0, h.delta_dps, h.accel_dps2});
    return h;
  }

  /// The command of `h` was acknowledged: the window now spans the interval it was given in.
  /// Not acknowledged (the step was cancelled or its command failed): the filters keep the hint
  /// as given, which the event records too, so that refilter gives offline filters the same.
  void acknowledge_hint(const IssuedHint& h, bool acknowledged = true) {
    if (!h.valid) return;
    const double to = acknowledged ? sample_position_now().value_or(h.from) : h.from;
    const double spread = std::max(0.0, to - h.from);
    if (acknowledged) {
      pipeline_.hint({h.from, spread, h.delta_dps, h.accel_dps2});
      hint_confirmable_ = true;
    }
    char msg[200];
    std::snprintf(msg, sizeof msg,
                  "command hint: input-axis rate %+.6g deg/s at %.6g deg/s^2 (axis %d), given "
                  "in samples %.2f .. %.2f%s",
                  h.delta_dps, h.accel_dps2, h.axis, h.from, h.from + spread,
                  acknowledged ? "" : " (the command was not acknowledged)");
    char details[320];
    std::snprintf(details, sizeof details,
                  "{\"type\":\"command\",\"sample\":%.17g,\"spread_samples\":%.17g,"
                  "\"delta_dps\":%.17g,\"accel_dps2\":%.17g,\"axis\":%d,\"base_sample\":%lld,"
                  "\"acknowledged\":%s}",
                  h.from, spread, h.delta_dps, h.accel_dps2, h.axis,
                  static_cast<long long>(h.base), acknowledged ? "true" : "false");
    event("hint", Severity::info, msg, details);
  }

  /// AT_RATE settled the step whose command was hinted.
  void confirm_hint() {
    if (!hint_confirmable_) return;
    hint_confirmable_ = false;
    const auto pos = sample_position_now();
    if (!pos) return;
    pipeline_.at_rate(*pos);
    char msg[120];
    std::snprintf(msg, sizeof msg, "command hint: AT_RATE confirmed at sample %.2f", *pos);
    char details[160];
    std::snprintf(details, sizeof details,
                  "{\"type\":\"at_rate\",\"sample\":%.17g,\"base_sample\":%lld}", *pos,
                  static_cast<long long>(next_index_) - 1);
    event("hint", Severity::info, msg, details);
  }

  // ---- gyro backlog ---------------------------------------------------------------------------
  //
  // Holds and dwells are counted in samples, and they begin on a table event (a command done, a
  // poll showing AT_RATE). The samples that arrive next were not necessarily produced after it:
  // on a starved host, or with a deep OS buffer, the serial link carries a backlog, and counting
  // from the next arrival would put the previous rate's samples into the dwell. So each sample's
  // host latency is measured against the device clock: off = arrival - device_time / speed. Its
  // minimum over the run is the latency without backlog (plus the clocks' offset); a table event
  // at host time `now` therefore happened at device time (now - min) * speed, and holds and
  // dwells count only samples from that device time on. The minimum may creep up at 100 ppm so
  // that a device clock slower than the host's does not read as a growing backlog.

  static constexpr double kLatencyCreep = 1e-4;
  static constexpr double kMaxBacklogWallS = 10.0;   // never skip more than this (wall)
  static constexpr double kBacklogEventWallS = 0.05;  // a backlog this deep is an event

  [[nodiscard]] static double steady_s(Clock::time_point t) {
    return std::chrono::duration<double>(t.time_since_epoch()).count();
  }

  void track_latency(const drivers::GyroReading& r) {
    const double arrival = steady_s(r.host_arrival());
    const double dev = r.device_time.count();
    const double off = arrival - dev / opt_.speed;
    if (!have_latency_ || dev < last_device_s_) {
      // First sample, or the device time restarted: nothing before it is comparable.
      latency_min_s_ = off;
      gate_device_s_ = -std::numeric_limits<double>::infinity();
      have_latency_ = true;
    } else {
      latency_min_s_ = std::min(latency_min_s_ + kLatencyCreep * (arrival - last_arrival_s_), off);
    }
    last_arrival_s_ = arrival;
    last_device_s_ = dev;
  }

  /// From now on, only samples the gyro produced from now on advance the step machine.
  void gate_now() {
    if (!have_latency_) return;
    const double est = (steady_s(Clock::now()) - latency_min_s_) * opt_.speed;
    gate_device_s_ = std::min(est, last_device_s_ + kMaxBacklogWallS * opt_.speed);
    // Samples produced before now and not yet here (the newest one arrived is not late).
    const double behind_s = gate_device_s_ - last_device_s_ - 1.0 / rate_hz_;
    if (behind_s / opt_.speed >= kBacklogEventWallS) {
      const auto n = static_cast<std::int64_t>(std::floor(behind_s * rate_hz_));
      const double ms = behind_s / opt_.speed * 1e3;
      event("backlog", Severity::warning,
            "step " + std::to_string(step_index_ + 1) + ": gyro data " + std::to_string(n) +
                " samples (" + std::to_string(std::llround(ms)) +
                " ms) behind the table; the step's hold and dwell start after them",
            "{\"samples\":" + std::to_string(n) + ",\"wall_ms\":" + std::to_string(ms) + "}");
    }
  }

  /// True when the sample was produced before the current phase began (a backlog's sample).
  [[nodiscard]] bool before_gate(const drivers::GyroReading& r) const {
    return r.device_time.count() < gate_device_s_;
  }

  /// A hold begun on a table event (never from the sample stream).
  void begin_hold(Seconds hold) {
    gate_now();
    const auto n = samples_for(hold, rate_hz_);
    if (n == 0) return begin_dwell();
    phase_ = "settle";
    step_phase_ = StepPhase::hold;
    samples_left_ = n;
  }

  /// A dwell begun on a table event: it starts at the first sample produced from now on.
  void begin_dwell() {
    gate_now();
    phase_ = "dwell";
    step_phase_ = StepPhase::dwell_pending;
  }

  /// The dwell's first sample is `first` (the current sample, or the next one after a hold).
  void start_dwell(std::int64_t first) {
    const auto& s = step();
    Seconds d = s.dwell;
    if (s.kind == StepKind::sine) {
      const double f = s.sine.frequency_hz > 0 ? s.sine.frequency_hz : 1.0;
      d = Seconds(s.sine.cycles / f);
    }
    if (!filters_started_ && plan_.filters_start == plan::FilterStart::first_dwell)
      filters_started_ = true;  // from the dwell's first sample on
    recorder_->mark_dwell_start(segment_, first, now_ns());
    dwell_start_index_ = first;
    phase_ = "dwell";
    step_phase_ = StepPhase::dwell;
    samples_left_ = samples_for(d, rate_hz_);
    if (samples_left_ == 0) end_dwell(first);
  }

  void end_dwell(std::int64_t end) {
    recorder_->mark_dwell_end(segment_, end, now_ns());
    last_completed_step_ = step_index_;
    ++steps_completed_;
    end_step(store::SegmentStatus::complete);
  }

  void end_step(store::SegmentStatus status) {
    if (segment_open_) recorder_->end_segment(segment_, status);
    segment_open_ = false;
    step_phase_ = StepPhase::between;
    ++step_index_;
    ++step_generation_;
    std::weak_ptr<Impl> w = weak_from_this();
    // Next step from the io_context, not from inside the sample handler.
    asio::post(io_, [w] {
      if (auto s = w.lock()) s->start_step();
    });
  }

  void start_wait() {
    const auto& s = step();
    phase_ = "wait";
    step_phase_ = StepPhase::wait;
    switch (s.wait.until) {
      case plan::WaitUntil::time:
        gate_now();
        samples_left_ = samples_for(s.wait.duration, rate_hz_);
        if (samples_left_ == 0) end_step(store::SegmentStatus::complete);
        return;
      case plan::WaitUntil::at_rate:
        arm_step_timeout(s.wait.timeout,
                         "AT_RATE not reached within " + plan::format_duration(s.wait.timeout),
                         !s.wait.continue_on_timeout);
        check_settled(table_.telemetry());
        return;
      case plan::WaitUntil::temperature:
        gate_now();
        temp_hold_left_ = samples_for(s.wait.hold, rate_hz_);
        arm_step_timeout(s.wait.timeout,
                         "temperature " + plan::format_number(s.wait.temperature_c) +
                             " degC not reached within " + plan::format_duration(s.wait.timeout),
                         !s.wait.continue_on_timeout);
        return;
    }
  }

  /// The step machine's view of one recorded sample.
  void advance_step(const drivers::GyroReading& r) {
    if (state_ != State::running || before_gate(r)) return;
    switch (step_phase_) {
      case StepPhase::hold:
        // The dwell follows the hold's last sample directly.
        if (--samples_left_ <= 0) start_dwell(next_index_);
        break;
      case StepPhase::dwell:
        if (--samples_left_ <= 0) end_dwell(next_index_);
        break;
      case StepPhase::wait: {
        const auto& s = step();
        if (s.wait.until == plan::WaitUntil::time) {
          if (--samples_left_ <= 0) end_step(store::SegmentStatus::complete);
        } else if (s.wait.until == plan::WaitUntil::temperature) {
          const double T = r.frame.temperature_c;
          if (std::isfinite(T) && std::abs(T - s.wait.temperature_c) <= s.wait.tolerance_c) {
            if (--temp_hold_left_ <= 0) {
              step_timer_.cancel();
              end_step(store::SegmentStatus::complete);
            }
          } else {
            temp_hold_left_ = samples_for(s.wait.hold, rate_hz_);
          }
        }
        break;
      }
      default:
        break;
    }
  }

  // ---- samples --------------------------------------------------------------------------------

  void on_sample(const drivers::GyroReading& r) {
    if (state_ == State::done || recorder_closed_) return;
    const std::uint64_t dev = r.device_index;
    const std::uint64_t prev_dev = last_device_index_;
    std::uint64_t missed = 0;
    // A stall ends with this frame: with frames lost it is a gap (below), without, an event.
    const bool after_stall = stall_open_;
    const bool stall_tripped = stall_tripped_;
    const Timestamp stall_from = stall_from_;
    close_stall();
    if (have_device_index_ && dev > last_device_index_ + 1) {
      missed = dev - last_device_index_ - 1;
      frames_lost_ += missed;
      const double gap_ms = static_cast<double>(missed) / rate_hz_ * 1e3;
      event("gap", Severity::warning,
            std::to_string(missed) + " frame" + (missed == 1 ? "" : "s") +
                " missing before sample " + std::to_string(next_index_) + " (" +
                format_ms(gap_ms) + " ms of device time)",
            "{\"frames_missed\":" + std::to_string(missed) +
                ",\"before_sample\":" + std::to_string(next_index_) +
                ",\"device_ms\":" + format_ms(gap_ms) + "}");
      if (filters_started_) emit_filtered(pipeline_.push_missing(missed));
    }
    have_device_index_ = true;
    last_device_index_ = dev;
    last_sample_at_ = Clock::now();
    track_latency(r);

    store::Sample s;
    s.sample_index = next_index_;
    s.t_ns = ns_of(r.host_arrival());
    s.device_t_ns = static_cast<std::int64_t>(std::llround(r.device_time.count() * 1e9));
    if (!first_device_t_ns_) first_device_t_ns_ = s.device_t_ns;
    last_device_t_ns_ = s.device_t_ns;
    s.device_seq = r.frame.sequence;
    s.status = r.frame.status;
    s.suspect = r.frame.suspect;
    s.rate_dps = r.frame.rate_dps;
    s.temperature_c = r.frame.temperature_c;
    if (!recorder_->add_sample(s)) {
      rejected_ = true;
      return recorder_fault();
    }
    ++next_index_;
    if (missed > 0) {
      on_gap(missed, prev_dev, r, s.sample_index);
      if (state_ == State::done || recorder_closed_) return;
    } else if (after_stall && !stall_tripped) {
      quiet_stall(std::chrono::duration<double, std::milli>(r.host_arrival() - stall_from).count());
    }
    // A pending dwell starts with this sample, before the filters see it (first_dwell start).
    if (state_ == State::running && step_phase_ == StepPhase::dwell_pending && !before_gate(r))
      start_dwell(s.sample_index);

    if (!filters_started_ && plan_.filters_start == plan::FilterStart::run) filters_started_ = true;
    if (filters_started_)
      emit_filtered(pipeline_.push(s.sample_index, r.valid() ? s.rate_dps : std::nan("")));

    const double a = std::min(1.0, 10.0 / rate_hz_);  // ~0.1 s mean
    measured_dps_ = have_measured_ ? measured_dps_ + a * (s.rate_dps - measured_dps_) : s.rate_dps;
    have_measured_ = std::isfinite(measured_dps_);
    if (!have_measured_) measured_dps_ = 0.0;

    LiveSample ls{static_cast<std::uint64_t>(s.sample_index),
                  static_cast<double>(s.t_ns) * 1e-9,
                  s.rate_dps,
                  s.temperature_c,
                  r.valid(),
                  commanded_dps_,
                  static_cast<double>(s.device_t_ns - *first_device_t_ns_) * 1e-9};
    for (auto* k : opt_.sinks) k->on_sample(ls);

    // Interlocks on the sample itself, and what a pause waits for.
    const auto& range = plan_.interlocks.temperature_range_c;
    const double T = s.temperature_c;
    const bool temp_bad = range && std::isfinite(T) && (T < range->first || T > range->second);
    if (temp_bad && !stopping()) {
      trip(Cause::temperature, plan_.interlocks.temperature,
           "gyro temperature " + plan::format_number(T) + " degC outside [" +
               plan::format_number(range->first) + ", " + plan::format_number(range->second) +
               "] degC");
    }
    if (state_ == State::paused) {
      clear(Cause::gyro_stall);
      if (gyro_link_up_) clear(Cause::gyro_unplug);
      if (!temp_bad) clear(Cause::temperature);
    }
    advance_step(r);
  }

  void emit_filtered(std::span<const FilterPipeline::Output> outs) {
    for (const auto& o : outs) {
      store::FilteredValue v{o.sample_index, o.value_dps, o.flags};
      if (!recorder_->add_filtered(o.filter, v)) {
        rejected_ = true;
        return recorder_fault();
      }
      LiveFiltered lf{static_cast<std::uint64_t>(o.sample_index), pipeline_.labels()[o.filter],
                      o.value_dps, (o.flags & 1) != 0};
      for (auto* k : opt_.sinks) k->on_filtered(lf);
    }
  }

  void recorder_fault() {
    if (stopping()) return;
    const auto st = recorder_->stats();
    const std::string why =
        !st.error.empty() ? "recorder writer failed: " + st.error
        : st.blocked_for >= std::chrono::seconds(1)
            ? "recorder queue full (" + std::to_string(st.queued_rows) + " rows, " +
                  std::to_string(st.queued_bytes >> 20) + " MiB waiting): the run database has "
                  "taken no commit for " + std::to_string(st.blocked_for.count() / 1000) + " s" +
                  (st.busy_retries > 0 ? " (locked by another connection)" : "")
            : "recorder queue full (" + std::to_string(st.queued_rows) + " of " +
                  std::to_string(st.capacity_rows) + " rows waiting): the disk cannot keep up";
    finish(RunStatus::aborted, why);
  }

  // ---- stalls and gaps -------------------------------------------------------------------------
  //
  // A stall (the driver's "no frame for stall_timeout_ms") is not an interruption by itself:
  // a starved host, a SIGSTOP or a busy monitor delays frames without losing any. How it ends
  // decides, by the device index (the sequence counter, with the driver's device-time check):
  // - no frame missed: an event (coalesced, at most one a second), nothing else;
  // - frames missed, less than gap_max of device time: a gap. The table keeps running; the gap
  //   is recorded (table gaps: where, how many frames, which phase, what was done) and in a
  //   dwell [interlocks] on_gap decides: continue (the dwell keeps its device-time length),
  //   extend (it holds its planned number of samples), repeat (the step starts again);
  // - gap_max reached: gyro_stall acts (pause / abort). For a gap that is its device-time length;
  //   for a stall still going on (no frame yet) gap_max / speed of wall time, but at least
  //   RunnerOptions::long_stall_min_wall (1 s): until frames come, a stopped gyro and late
  //   frames look the same. Before acting the runner waits once more, briefly: after the host
  //   itself did not run us, the frames of that time are queued behind the timer's handler.

  static constexpr std::chrono::milliseconds kStallConfirm{10};
  static constexpr int kStallConfirms = 3;

  static std::string format_ms(double ms) {
    char b[32];
    std::snprintf(b, sizeof b, "%.1f", ms);
    return b;
  }

  void open_stall(Timestamp last_frame) {
    if (stall_open_ || stopping()) return;
    stall_open_ = true;
    stall_tripped_ = false;
    stall_confirms_ = 0;
    stall_from_ = last_frame != Timestamp{} ? last_frame
                  : have_device_index_      ? last_sample_at_
                                            : Clock::now();
    const auto wait = std::max<Clock::duration>(timeout_wall(plan_.interlocks.gap_max),
                                                opt_.long_stall_min_wall);
    arm_long_stall(stall_from_ + wait);
  }

  void close_stall() {
    if (!stall_open_) return;
    stall_open_ = false;
    ++stall_gen_;
    stall_timer_.cancel();
  }

  void arm_long_stall(Clock::time_point deadline) {
    const auto gen = ++stall_gen_;
    stall_timer_.expires_at(deadline);
    std::weak_ptr<Impl> w = weak_from_this();
    stall_timer_.async_wait([w, gen, deadline](boost::system::error_code ec) {
      auto self = w.lock();
      if (!self || ec || gen != self->stall_gen_ || !self->stall_open_) return;
      const auto now = Clock::now();
      if (self->stall_confirms_ < kStallConfirms &&
          (self->stall_confirms_ == 0 || now - deadline > kStallConfirm)) {
        ++self->stall_confirms_;
        return self->arm_long_stall(now + kStallConfirm);
      }
      self->long_stall();
    });
  }

  void long_stall() {
    if (stopping()) return;
    stall_tripped_ = true;
    const double device_ms =
        std::chrono::duration<double, std::milli>(Clock::now() - stall_from_).count() * opt_.speed;
    const std::string msg = "gyro stall: no frame for " + format_ms(device_ms) +
                            " ms of device time (gap_max_ms = " +
                            std::to_string(plan_.interlocks.gap_max.count()) + ")";
    event("stall", Severity::error, msg,
          "{\"device_ms\":" + format_ms(device_ms) +
              ",\"gap_max_ms\":" + std::to_string(plan_.interlocks.gap_max.count()) + "}");
    trip(Cause::gyro_stall, plan_.interlocks.gyro_stall, msg);
  }

  /// A stall that ended with no frame missed: counted, reported at most once a second.
  void quiet_stall(double wall_ms) {
    ++quiet_stalls_;
    ++quiet_pending_;
    quiet_longest_ms_ = std::max(quiet_longest_ms_, wall_ms);
    report_quiet(false);
  }

  void report_quiet(bool now_anyway) {
    if (quiet_pending_ == 0) return;
    const auto now = Clock::now();
    if (!now_anyway && have_quiet_report_ && now - quiet_reported_at_ < std::chrono::seconds(1)) {
      if (quiet_armed_) return;
      quiet_armed_ = true;
      quiet_timer_.expires_at(quiet_reported_at_ + std::chrono::seconds(1));
      std::weak_ptr<Impl> w = weak_from_this();
      quiet_timer_.async_wait([w](boost::system::error_code ec) {
        auto self = w.lock();
        if (!self) return;
        self->quiet_armed_ = false;
        if (!ec && !self->recorder_closed_) self->report_quiet(true);
      });
      return;
    }
    const std::string n = std::to_string(quiet_pending_);
    event("stall", Severity::info,
          (quiet_pending_ == 1 ? std::string("gyro: no frame for ") + format_ms(quiet_longest_ms_) +
                                     " ms (wall)"
                               : "gyro: " + n + " stalls, the longest " +
                                     format_ms(quiet_longest_ms_) + " ms (wall)") +
              ", no frame missed: frames were late (a busy host or link), none lost; the step "
              "goes on",
          "{\"stalls\":" + n + ",\"frames_missed\":0,\"longest_wall_ms\":" +
              format_ms(quiet_longest_ms_) + "}");
    quiet_pending_ = 0;
    quiet_longest_ms_ = 0.0;
    quiet_reported_at_ = now;
    have_quiet_report_ = true;
  }

  [[nodiscard]] const char* phase_name() const {
    if (state_ == State::connecting) return "connect";
    if (state_ == State::paused) return "paused";
    if (stopping()) return "stopping";
    switch (step_phase_) {
      case StepPhase::command:
        return "command";
      case StepPhase::settle:
      case StepPhase::dwell_pending:
        return "settle";
      case StepPhase::hold:
        return "hold";
      case StepPhase::dwell:
        return "dwell";
      case StepPhase::wait:
        return "wait";
      case StepPhase::between:
        return "between";
    }
    return "?";
  }

  /// Frames `prev_dev`+1 .. `r`'s device index - 1 never arrived; `r` is stored as sample
  /// `sample_index`. Records the gap and does what the plan says about it.
  void on_gap(std::uint64_t missed, std::uint64_t prev_dev, const drivers::GyroReading& r,
              std::int64_t sample_index) {
    const auto& il = plan_.interlocks;
    const double gap_ms = static_cast<double>(missed) / rate_hz_ * 1e3;
    const bool running = state_ == State::running && !stopping();
    const bool long_gap = gap_ms >= static_cast<double>(il.gap_max.count());
    const bool in_dwell = running && step_phase_ == StepPhase::dwell;
    const bool timed = running && (step_phase_ == StepPhase::hold ||
                                   (step_phase_ == StepPhase::wait &&
                                    step().wait.until == plan::WaitUntil::time));
    std::string action = "none";
    if (running && long_gap)
      action = "gyro_stall";
    else if (in_dwell)
      action = plan::to_string(il.on_gap);
    else if (timed)
      action = "continue";

    store::Gap g;
    if (segment_open_) g.segment_index = segment_;
    g.sample_index = sample_index;
    g.frames_missed = static_cast<std::int64_t>(missed);
    g.device_start_t_ns = static_cast<std::int64_t>(
        std::llround(static_cast<double>(prev_dev + 1) / rate_hz_ * 1e9));
    g.device_end_t_ns = static_cast<std::int64_t>(std::llround(r.device_time.count() * 1e9));
    g.t_ns = ns_of(r.host_arrival());
    g.phase = phase_name();
    g.action = action;
    if (!recorder_->add_gap(g)) {
      rejected_ = true;
      return recorder_fault();
    }
    ++gaps_;

    if (action == "gyro_stall") {
      trip(Cause::gyro_stall, il.gyro_stall,
           "gyro stall: " + std::to_string(missed) + " frames lost (" + format_ms(gap_ms) +
               " ms of device time, gap_max_ms = " + std::to_string(il.gap_max.count()) + ")");
      return;
    }
    if (action == "repeat") {
      event("repeat", Severity::warning,
            "step " + std::to_string(step_index_ + 1) + ": " + std::to_string(missed) +
                " frames lost in the dwell (on_gap = repeat): the step starts again");
      return repeat_step();
    }
    if (action == "extend") {
      event("gap", Severity::info,
            "step " + std::to_string(step_index_ + 1) + ": the dwell is extended by " +
                format_ms(gap_ms) + " ms (on_gap = extend)");
      return;
    }
    if (action != "continue") return;
    // Device time went on through the gap: the frames produced after the phase began count.
    const auto gate_index = std::isfinite(gate_device_s_)
                                ? static_cast<std::int64_t>(std::ceil(gate_device_s_ * rate_hz_))
                                : std::numeric_limits<std::int64_t>::min();
    const auto first_missing = static_cast<std::int64_t>(prev_dev + 1);
    const auto dev = static_cast<std::int64_t>(r.device_index);
    const std::int64_t counted = std::max<std::int64_t>(0, dev - std::max(first_missing, gate_index));
    samples_left_ -= counted;
    if (samples_left_ > 0) return;
    // The phase ended inside the gap: the sample after it belongs to what follows.
    switch (step_phase_) {
      case StepPhase::hold:
        return start_dwell(sample_index);
      case StepPhase::dwell:
        return end_dwell(sample_index);
      case StepPhase::wait:
        return end_step(store::SegmentStatus::complete);
      default:
        return;
    }
  }

  /// on_gap = repeat: the step's segment ends `aborted` and the step starts again, the table
  /// running on (no pause: the gap is over).
  void repeat_step() {
    ++step_generation_;
    step_timer_.cancel();
    if (segment_open_) recorder_->end_segment(segment_, store::SegmentStatus::aborted);
    segment_open_ = false;
    step_phase_ = StepPhase::between;
    ++repeats_;
    std::weak_ptr<Impl> w = weak_from_this();
    asio::post(io_, [w] {
      if (auto s = w.lock()) s->start_step();
    });
  }

  // ---- the recorder's queue -------------------------------------------------------------------

  /// Warnings while the queue fills (another connection holding the database's write lock, a
  /// slow disk): at 25, 50, 75 and 90 %, and every 5 s while the database stays locked.
  void check_recorder() {
    if (!recorder_ || recorder_closed_) return;
    const auto st = recorder_->stats();
    const auto now = Clock::now();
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
                  "): recording goes on into the queue, " + queue +
                  "; a full queue aborts the run");
      }
    } else if (store_blocked_ && st.blocked_for < std::chrono::seconds(1)) {
      store_blocked_ = false;
      event("store", Severity::info,
            "the run database takes commits again; " + std::string(queue) + " being written");
    }
    const double fill = std::max(
        st.capacity_rows ? static_cast<double>(st.queued_rows) / st.capacity_rows : 0.0,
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

  // ---- devices' events ------------------------------------------------------------------------

  void on_gyro_event(const drivers::GyroEvent& e) {
    using K = drivers::GyroEvent::Kind;
    const std::string what = "gyro " + std::string(drivers::to_string(e.kind)) +
                             (e.error ? " (" + e.error.message() + ")" : "") +
                             (e.detail.empty() ? "" : ": " + e.detail);
    switch (e.kind) {
      case K::stall:
        // Not an interruption yet: a stall is only "no frame for stall_timeout_ms". How it ends
        // decides (on_sample): no frame missed, a gap, or gap_max reached (arm_long_stall).
        ++stalls_;
        open_stall(e.start);
        break;
      case K::stall_cleared:
        // The frame that ended it comes next, to on_sample; without a sample stream (the gyro
        // not active yet) the stall ends here.
        if (gyro_.state() != drivers::Gyroscope::State::active) close_stall();
        if (state_ == State::paused) clear(Cause::gyro_stall);
        break;
      case K::link_down:
        ++unplugs_;
        close_stall();  // the unplug interlock takes over
        gyro_link_up_ = false;
        event("unplug", Severity::error, what);
        trip(Cause::gyro_unplug, plan_.interlocks.gyro_unplug, "gyro unplugged: " + what);
        break;
      case K::link_up:
        gyro_link_up_ = true;
        event("reconnect", Severity::info, what);
        break;
      case K::gap:
        event("gap", Severity::warning,
              what + ", " + std::to_string(e.frames_missed) + " frames missed");
        break;
      case K::configured:
        event("info", Severity::info, what);
        break;
      case K::config_failed:
        event("fault", Severity::error, what);
        break;
    }
  }

  void on_table_event(const drivers::TableEvent& e) {
    using K = drivers::TableEvent::Kind;
    const std::string what = "table " + drivers::describe(e);
    switch (e.kind) {
      case K::at_rate:
      case K::in_position:
      case K::fault_cleared:
      case K::link_up:
        event(e.kind == K::link_up ? "reconnect" : "table", Severity::info, what);
        if (e.kind == K::link_up && state_ == State::paused) clear(Cause::link_loss);
        break;
      case K::reject:
      case K::limit_high:
      case K::limit_low:
        event("reject", Severity::warning, what);
        break;
      case K::fault:
      case K::estop:
      case K::watchdog:
        event("fault", Severity::error, what);
        trip(Cause::table_fault, plan_.interlocks.table_fault, what);
        break;
      case K::link_down:
        event("link", Severity::error, what);
        trip(Cause::link_loss, plan_.interlocks.link_loss, what);
        break;
      case K::safety_stop:
        event("safety_stop", e.confirmed ? Severity::warning : Severity::error, what);
        break;
      case K::driver_error:
        ++table_errors_;
        event("fault", Severity::warning, what);
        break;
    }
  }

  void on_telemetry(const drivers::TableTelemetry& t) {
    if (state_ == State::done) return;
    if (!recorder_closed_) {
      for (const int a : axes_) {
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
          recorder_fault();
          return;
        }
      }
    }
    if (!opt_.sinks.empty()) {
      std::vector<LiveAxis> axes;
      for (const int a : axes_) {
        const auto& ax = t.axis(a);
        axes.push_back({a, std::string(tt::to_string(ax.mode())), ax.raw.rate_dps,
                        ax.raw.position_deg(), ax.raw.status,
                        tt::status_bits_to_string(ax.raw.status),
                        std::string(tt::to_string(ax.fault()))});
      }
      for (auto* k : opt_.sinks) k->on_table(axes);
    }
    if (state_ == State::running) {
      for (const int a : axes_)
        if (t.axis(a).faulted()) {
          trip(Cause::table_fault, plan_.interlocks.table_fault,
               "table axis " + std::to_string(a) + " FAULT " +
                   std::string(tt::to_string(t.axis(a).fault())));
          return;
        }
      check_settled(t);
    } else if (state_ == State::paused && pause_causes_.count(Cause::table_fault)) {
      bool faulted = false;
      for (const int a : axes_) faulted = faulted || t.axis(a).faulted();
      if (!faulted) clear(Cause::table_fault);
    }
  }

  // ---- interlocks -----------------------------------------------------------------------------

  void trip(Cause c, Reaction r, const std::string& message) {
    if (stopping() || state_ == State::connecting) {
      if (state_ == State::connecting) finish(RunStatus::aborted, message);
      return;
    }
    if (state_ == State::paused && pause_causes_.count(c)) return;
    event("interlock", Severity::error,
          std::string(cause_name(c)) + " -> " + plan::to_string(r) + ": " + message,
          "{\"interlock\":\"" + std::string(cause_name(c)) + "\",\"reaction\":\"" +
              plan::to_string(r) + "\"}");
    if (r == Reaction::abort) return finish(RunStatus::aborted, message);
    pause(c, message);
  }

  void pause(Cause c, const std::string& message) {
    pause_causes_.insert(c);
    if (state_ == State::paused) return;
    state_ = State::paused;
    phase_ = "paused";
    ++step_generation_;
    step_timer_.cancel();
    if (segment_open_) recorder_->end_segment(segment_, store::SegmentStatus::aborted);
    segment_open_ = false;
    event("pause", Severity::warning,
          "run paused at step " + std::to_string(step_index_ + 1) + " (" + message +
              "); the step repeats when it clears, at most " +
              plan::format_duration(plan_.interlocks.pause_timeout));
    auto self = shared_from_this();
    table_.async_stop_all([self](std::error_code ec) {
      if (ec)
        self->event("stop", Severity::error,
                    "stop while pausing not confirmed (" + ec.message() +
                        "); the table's watchdog stops it");
    });
    pause_timer_.expires_after(timeout_wall(plan_.interlocks.pause_timeout));
    std::weak_ptr<Impl> w = weak_from_this();
    pause_timer_.async_wait([w](boost::system::error_code ec) {
      auto s = w.lock();
      if (!s || ec || s->state_ != State::paused) return;
      std::string causes;
      for (const auto pc : s->pause_causes_)
        causes.append(causes.empty() ? "" : ", ").append(cause_name(pc));
      s->finish(RunStatus::aborted, "paused for longer than " +
                                        plan::format_duration(s->plan_.interlocks.pause_timeout) +
                                        " (" + causes + ")");
    });
    if (c == Cause::table_fault) try_fault_reset();
  }

  /// While paused on a table fault: reset it once a second (it clears when its cause is gone).
  void try_fault_reset() {
    std::weak_ptr<Impl> w = weak_from_this();
    stop_timer_.expires_after(std::chrono::seconds(1));
    stop_timer_.async_wait([w](boost::system::error_code ec) {
      auto s = w.lock();
      if (!s || ec || s->state_ != State::paused || !s->pause_causes_.count(Cause::table_fault))
        return;
      std::vector<Op> ops;
      if (s->table_.state() != drivers::Turntable::State::active)
        ops.push_back([t = &s->table_](auto d) { t->async_activate(std::move(d)); });
      ops.push_back([t = &s->table_](auto d) { t->async_fault_reset(std::move(d)); });
      s->chain(std::move(ops), [w](std::error_code) {
        if (auto s2 = w.lock()) s2->try_fault_reset();
      });
    });
  }

  void clear(Cause c) {
    if (state_ != State::paused || !pause_causes_.erase(c)) return;
    event("interlock", Severity::info, std::string(cause_name(c)) + " cleared");
    if (!pause_causes_.empty() || resuming_) return;
    resuming_ = true;
    pause_timer_.cancel();
    stop_timer_.cancel();
    std::vector<Op> ops;
    if (table_.state() != drivers::Turntable::State::active) {
      ops.push_back([this](auto d) { table_.async_activate(std::move(d)); });
      ops.push_back([this](auto d) {
        table_.async_set_watchdog(plan_.devices.table.watchdog, std::move(d));
      });
    }
    add_enable_ops(ops);
    auto self = shared_from_this();
    chain(std::move(ops), [self](std::error_code ec) {
      self->resuming_ = false;
      if (self->stopping()) return;
      if (ec) return self->finish(RunStatus::aborted, "resume after pause failed: " + ec.message());
      if (!self->pause_causes_.empty()) return;  // tripped again meanwhile
      self->event("resume", Severity::info,
                  "run resumed: repeating step " + std::to_string(self->step_index_ + 1));
      self->state_ = State::running;
      self->start_step();
    });
  }

  void wait_signal() {
    std::weak_ptr<Impl> w = weak_from_this();
    signals_.async_wait([w](boost::system::error_code ec, int sig) {
      auto s = w.lock();
      if (!s || ec) return;
      const std::string name = sig == SIGINT ? "SIGINT (Ctrl-C)" : "SIGTERM";
      if (s->stopping()) {
        s->event("user", Severity::warning, name + " while stopping: the table stop continues");
      } else {
        s->event("user", Severity::warning, "interrupted by " + name);
        s->finish(RunStatus::aborted, "interrupted by " + name);
      }
      s->wait_signal();
    });
  }

  // ---- finishing ------------------------------------------------------------------------------

  void finish(RunStatus status, const std::string& reason) {
    if (stopping()) return;
    state_ = State::stopping;
    phase_ = "stopping";
    status_ = status;
    reason_ = reason;
    ++step_generation_;
    step_timer_.cancel();
    pause_timer_.cancel();
    stop_timer_.cancel();
    close_stall();
    if (segment_open_)
      recorder_->end_segment(segment_, status == RunStatus::completed
                                           ? store::SegmentStatus::complete
                                           : store::SegmentStatus::aborted);
    segment_open_ = false;
    if (status == RunStatus::aborted)
      event("abort", Severity::error, "run aborted: " + reason + "; stopping the table");
    else
      event("finish", Severity::info, "all steps done; stopping the table");
    publish_progress();
    stop_table();
  }

  void stop_table() {
    auto self = shared_from_this();
    if (table_.state() == drivers::Turntable::State::unconfigured) {
      event("stop", Severity::info, "table was never configured: nothing to stop");
      return close_devices();
    }
    table_.async_stop_all([self](std::error_code ec) {
      if (ec) {
        self->event("stop", Severity::error,
                    "STOP_ALL not confirmed (" + ec.message() + "); the table's watchdog (" +
                        std::to_string(self->plan_.devices.table.watchdog.count()) +
                        " ms) stops it when heartbeats end");
        return self->close_devices();
      }
      // Longest ramp to rest at the limits, in device time, plus link margin.
      double ramp_s = 0.0;
      for (const int a : self->axes_) {
        const double acc = std::max(1e-3, self->plan_.axis_limits(a).max_accel_dps2);
        ramp_s = std::max(ramp_s, std::abs(self->table_.telemetry().axis(a).rate().value) / acc);
      }
      self->stop_deadline_ =
          Clock::now() + self->wall(Seconds(ramp_s * 1.5 + 2.0)) + std::chrono::seconds(5);
      self->verify_stopped();
    });
  }

  void verify_stopped() {
    auto self = shared_from_this();
    table_.async_read_telemetry([self](std::error_code ec, const drivers::TableTelemetry& t) {
      if (!ec && !t.any_moving()) {
        self->stop_verified_ = true;
        self->event("stop", Severity::info, "table stopped (read back: no axis moving)");
        return self->close_devices();
      }
      if (Clock::now() >= self->stop_deadline_) {
        self->event("stop", Severity::error,
                    ec ? "table stop could not be read back (" + ec.message() + ")"
                       : "table still moving at the end of the stop; e-stop sent");
        if (!ec) {
          self->table_.async_estop([self](std::error_code) { self->close_devices(); });
          return;
        }
        return self->close_devices();
      }
      self->stop_timer_.expires_after(std::chrono::milliseconds(20));
      self->stop_timer_.async_wait([self](boost::system::error_code e2) {
        if (!e2)
          self->verify_stopped();
        else
          self->close_devices();
      });
    });
  }

  void close_devices() {
    if (closing_) return;
    closing_ = true;
    std::vector<Op> ops;
    auto ignore = [](drivers::Turntable::Done d) {
      return [d = std::move(d)](std::error_code) { d({}); };
    };
    if (table_.state() == drivers::Turntable::State::active)
      ops.push_back([this, ignore](auto d) { table_.async_deactivate(ignore(std::move(d))); });
    if (table_.state() != drivers::Turntable::State::unconfigured)
      ops.push_back([this, ignore](auto d) { table_.async_close(ignore(std::move(d))); });
    if (gyro_.state() == drivers::Gyroscope::State::active)
      ops.push_back([this, ignore](auto d) { gyro_.async_deactivate(ignore(std::move(d))); });
    if (gyro_.state() != drivers::Gyroscope::State::unconfigured)
      ops.push_back([this, ignore](auto d) { gyro_.async_close(ignore(std::move(d))); });
    auto self = shared_from_this();
    chain(std::move(ops), [self](std::error_code) { self->finalize(); });
  }

  void finalize() {
    if (filters_started_) emit_filtered(pipeline_.finish());
    close_stall();
    quiet_timer_.cancel();
    report_quiet(true);
    if (rejected_ && status_ == RunStatus::completed) {
      status_ = RunStatus::aborted;
      reason_ = "rows were rejected by the recorder";
    }
    const auto gc = gyro_.counters();
    const auto rs = recorder_->stats();
    event("counters", Severity::info,
          "frames " + std::to_string(gc.parser.frames) + ", crc errors " +
              std::to_string(gc.parser.crc_errors) + ", frames lost " +
              std::to_string(frames_lost_) + ", samples " + std::to_string(next_index_) +
              ", not stored " + std::to_string(rs.rejected_samples) + " samples and " +
              std::to_string(rs.rejected_rows - rs.rejected_samples) + " other rows",
          "{\"frames\":" + std::to_string(gc.parser.frames) +
              ",\"crc_errors\":" + std::to_string(gc.parser.crc_errors) + ",\"frames_lost\":" +
              std::to_string(frames_lost_) + ",\"samples\":" + std::to_string(next_index_) +
              ",\"stalls\":" + std::to_string(stalls_) +
              ",\"stalls_without_loss\":" + std::to_string(quiet_stalls_) +
              ",\"gaps\":" + std::to_string(gaps_) + ",\"repeats\":" + std::to_string(repeats_) +
              ",\"unplugs\":" + std::to_string(unplugs_) +
              ",\"samples_not_stored\":" + std::to_string(rs.rejected_samples) +
              ",\"rows_not_stored\":" + std::to_string(rs.rejected_rows - rs.rejected_samples) +
              ",\"store_blocked_ms\":" + std::to_string(rs.blocked_total.count()) +
              ",\"reason\":\"" + json_escape(reason_) + "\"}");
    if (!deferred_events_.empty()) {
      recorder_->flush();
      for (const auto& e : deferred_events_) (void)recorder_->add_event(e, /*resubmit=*/true);
      deferred_events_.clear();
    }
    recorder_closed_ = true;
    try {
      recorder_->finish(status_, reason_);
    } catch (const std::exception& e) {
      // The recorder marks the run as far as it can before throwing.
      if (status_ == RunStatus::completed) status_ = RunStatus::aborted;
      reason_ += std::string(reason_.empty() ? "" : "; ") + "recorder: " + e.what();
      try {
        store_.finish_run(run_id_, RunStatus::aborted, reason_);
      } catch (...) {
        status_written_ = false;  // it stays `running`: `fogrig recover` marks it interrupted
      }
    }
    state_ = State::done;
    finished_ = true;
    phase_ = "done";
    progress_timer_.cancel();
    boost::system::error_code ec;
    signals_.cancel(ec);

    RunOutcome out;
    out.run_id = run_id_;
    out.status = status_;
    out.reason = reason_;
    try {
      out.samples_stored = static_cast<std::uint64_t>(store_.run(run_id_).sample_count);
    } catch (...) {
      out.samples_stored = recorder_->stats().committed_samples;
    }
    out.frames_lost = frames_lost_;
    {
      const auto fs = recorder_->stats();
      out.samples_not_stored = fs.rejected_samples;
      out.rows_not_stored = fs.rejected_rows - fs.rejected_samples;
    }
    out.gaps = gaps_;
    out.stalls_without_loss = quiet_stalls_;
    out.status_written = status_written_;
    out.steps_completed = steps_completed_;
    out.last_completed_step = last_completed_step_;
    out.wall_s = std::chrono::duration<double>(Clock::now() - t0_).count();
    out.table_stopped_verified = stop_verified_;
    out.table_connected = table_connected_;
    publish_counters();
    for (auto* k : opt_.sinks) k->on_run_finished(store::to_string(status_), reason_);
    detach();
    if (done_) {
      auto d = std::move(done_);
      d(out);
    }
  }

  // ---- progress -------------------------------------------------------------------------------

  void arm_progress() {
    std::weak_ptr<Impl> w = weak_from_this();
    progress_timer_.expires_after(opt_.progress_period);
    progress_timer_.async_wait([w](boost::system::error_code ec) {
      auto s = w.lock();
      if (!s || ec || s->state_ == State::done) return;
      s->publish_progress();
      s->check_recorder();
      if (++s->ticks_ % 5 == 0) s->publish_counters();
      s->arm_progress();
    });
  }

  void publish_progress() {
    if (opt_.sinks.empty()) return;
    LiveProgress p;
    p.step_index = std::min(step_index_, plan_.steps.empty() ? 0 : plan_.steps.size() - 1);
    p.step_count = plan_.steps.size();
    if (!plan_.steps.empty()) {
      p.step = plan::describe(plan_.steps[p.step_index]);
      p.axis = plan_.steps[p.step_index].axis;
    }
    p.phase = phase_;
    p.commanded_dps = commanded_dps_;
    p.measured_dps = measured_dps_;
    const double in_step = static_cast<double>(next_index_ - step_start_index_) / rate_hz_;
    if (p.step_index < timeline_.steps.size()) {
      p.step_left_s = std::max(0.0, timeline_.steps[p.step_index].duration.count() - in_step);
      p.run_left_s = timeline_.remaining(p.step_index, Seconds(in_step)).count();
      if (opt_.first_step > 0 && opt_.first_step < timeline_.steps.size())
        p.run_left_s = std::min(
            p.run_left_s, timeline_.total.count() - timeline_.steps[opt_.first_step].start.count());
    }
    if (state_ == State::done) p.run_left_s = p.step_left_s = 0.0;
    p.run_elapsed_s =  // device time, as the samples' and events' (missed frames count)
        first_device_t_ns_ ? static_cast<double>(last_device_t_ns_ - *first_device_t_ns_) * 1e-9
                           : 0.0;
    for (auto* k : opt_.sinks) k->on_progress(p);
  }

  void publish_counters() {
    if (opt_.sinks.empty()) return;
    const auto g = gyro_.counters();
    const auto st = recorder_->stats();
    LiveCounters c;
    c.frames = g.parser.frames;
    c.crc_errors = g.parser.crc_errors;
    c.resync_bytes = g.parser.resync_bytes;
    c.seq_gaps = g.parser.seq_gaps;
    c.missed = frames_lost_;
    c.invalid = g.parser.invalid;
    c.samples_stored = st.committed_samples;
    c.store_queue_depth = st.queued_rows;
    c.store_queue_high_water = st.high_water_rows;
    c.table_polls = table_.telemetry().poll;
    c.table_errors = table_errors_;
    c.stalls = stalls_;
    c.unplugs = unplugs_;
    c.reconnects = g.reconnects;
    for (auto* k : opt_.sinks) k->on_counters(c);
  }

  // ---- state ----------------------------------------------------------------------------------

  asio::io_context& io_;
  const plan::Plan& plan_;
  drivers::Turntable& table_;
  drivers::Gyroscope& gyro_;
  store::RunStore& store_;
  RunnerOptions opt_;
  plan::Timeline timeline_;
  double rate_hz_;
  FilterPipeline pipeline_;
  std::vector<int> axes_;
  std::unique_ptr<store::RunRecorder> recorder_;
  std::function<void(const RunOutcome&)> done_;
  asio::steady_timer step_timer_, pause_timer_, progress_timer_, stop_timer_;
  asio::steady_timer stall_timer_, quiet_timer_;
  asio::signal_set signals_;
  Clock::time_point t0_{};
  Clock::time_point stop_deadline_{};
  Clock::time_point last_sample_at_{};

  store::RunId run_id_ = 0;
  State state_ = State::connecting;
  StepPhase step_phase_ = StepPhase::between;
  std::string phase_ = "connect";
  std::size_t step_index_ = 0;
  std::uint64_t step_generation_ = 0;
  std::int64_t segment_ = -1;
  bool segment_open_ = false;
  std::int64_t next_index_ = 0;
  // Device time of the run's first and newest sample (the views' clock).
  std::optional<std::int64_t> first_device_t_ns_;
  std::int64_t last_device_t_ns_ = 0;
  std::int64_t step_start_index_ = 0;
  std::int64_t dwell_start_index_ = 0;
  std::int64_t samples_left_ = 0;
  std::int64_t temp_hold_left_ = 0;
  std::uint64_t poll_at_command_ = 0;
  bool have_device_index_ = false;
  std::uint64_t last_device_index_ = 0;
  bool have_latency_ = false;
  double latency_min_s_ = 0.0, last_arrival_s_ = 0.0, last_device_s_ = 0.0;
  double gate_device_s_ = -std::numeric_limits<double>::infinity();
  std::uint64_t frames_lost_ = 0;
  bool filters_started_ = false;
  double commanded_dps_ = 0.0;
  double measured_dps_ = 0.0;
  bool have_measured_ = false;
  std::set<Cause> pause_causes_;
  bool resuming_ = false;
  bool gyro_link_up_ = true;
  bool rejected_ = false;
  bool recorder_closed_ = false;
  bool closing_ = false;
  bool stop_verified_ = false;
  bool finished_ = false;
  RunStatus status_ = RunStatus::running;
  std::string reason_;
  std::uint64_t steps_completed_ = 0;
  std::optional<std::size_t> last_completed_step_;
  std::uint64_t stalls_ = 0, unplugs_ = 0, table_errors_ = 0;
  // Stalls (see "stalls and gaps"): the open one, and those that ended with no frame missed.
  bool stall_open_ = false, stall_tripped_ = false;
  int stall_confirms_ = 0;
  std::uint64_t stall_gen_ = 0;
  Timestamp stall_from_{};
  std::uint64_t quiet_stalls_ = 0, quiet_pending_ = 0;
  double quiet_longest_ms_ = 0.0;
  bool quiet_armed_ = false, have_quiet_report_ = false;
  Clock::time_point quiet_reported_at_{};
  std::uint64_t gaps_ = 0, repeats_ = 0;
  // The recorder's queue: warnings as it fills, and while the database is locked.
  std::size_t fill_level_ = 0;
  bool store_blocked_ = false;
  Clock::time_point next_lock_report_{};
  bool status_written_ = true;
  std::uint64_t ticks_ = 0;
  std::string stage_;
  bool table_connected_ = false;
  std::vector<store::Event> deferred_events_;
  bool hint_confirmable_ = false;  // the current step's command hint awaits its AT_RATE

  friend class Runner;
};

Runner::Runner(asio::io_context& io, const plan::Plan& plan, drivers::Turntable& table,
               drivers::Gyroscope& gyro, store::RunStore& store, RunnerOptions options)
    : impl_(std::make_shared<Impl>(io, plan, table, gyro, store, std::move(options))) {}

Runner::~Runner() {
  if (impl_) impl_->detach();
}

store::RunId Runner::start(std::function<void(const RunOutcome&)> done) {
  return impl_->start(std::move(done));
}

void Runner::request_abort(const std::string& reason) {
  impl_->request_abort(reason);
}

RunOutcome Runner::run() {
  RunOutcome out;
  bool done = false;
  start([&](const RunOutcome& o) {
    out = o;
    done = true;
  });
  auto& io = impl_->io_;
  while (!done) {
    if (io.stopped()) io.restart();
    try {
      io.run_one();
    } catch (const std::exception& e) {
      // A handler threw (a bug, or a sink): still stop the table and finish the run.
      impl_->request_abort(std::string("internal error: ") + e.what());
    }
  }
  return out;
}

bool Runner::finished() const noexcept {
  return impl_->finished();
}
store::RunId Runner::run_id() const noexcept {
  return impl_->run_id();
}

drivers::TurntableEndpoint table_endpoint(const plan::TableLink& t) {
  drivers::TurntableEndpoint e;
  if (t.transport == plan::TableTransport::tcp) {
    e = drivers::TurntableEndpoint::tcp(t.host, t.port);
  } else {
    e = drivers::TurntableEndpoint::rtu(t.device);
    e.baud = t.baud;
    e.parity = t.parity;
    e.stop_bits = t.stop_bits;
  }
  e.unit_id = t.unit_id;
  return e;
}

std::size_t resume_step(store::RunStore& store, store::RunId run, const plan::Plan& plan) {
  const auto info = store.run(run);
  if (info.status != RunStatus::aborted && info.status != RunStatus::interrupted)
    throw std::invalid_argument("run " + std::to_string(run) + " is " +
                                store::to_string(info.status) +
                                ": only an aborted or interrupted run can be resumed");
  if (info.plan_name != plan.name)
    throw std::invalid_argument("run " + std::to_string(run) + " ran plan '" + info.plan_name +
                                "', not '" + plan.name + "'");
  std::size_t next = 0;
  for (const auto& s : store.segments(run))
    if (s.status == store::SegmentStatus::complete)
      next = std::max(next, static_cast<std::size_t>(s.step_index) + 1);
  return next;
}

}  // namespace fogrig::rig
