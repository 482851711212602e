#include "fogrig/drivers/modbus_turntable.hpp"

#include <utility>  // before Asio: GCC 12 + C++20 (STYLE.md §3.11)

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>
#include <boost/asio/thread_pool.hpp>

#include <algorithm>
#include <memory>
#include <stdexcept>

#include "alive_token.hpp"
#include "modbus_error.hpp"
#include "modbus_wire.hpp"

namespace fogrig::drivers {
namespace {

namespace asio = boost::asio;
using Clock = std::chrono::steady_clock;
using Kind = TableEvent::Kind;
using devices::Role;

class ModbusTurntable final : public Turntable {
 public:
  ModbusTurntable(asio::io_context& io, TurntableEndpoint endpoint, TurntableOptions options)
      : strand_(asio::make_strand(io)),
        opt_(options),
        axes_(effective_map(options)->axes),
        wire_(std::move(endpoint), options),
        poll_timer_(strand_),
        reconnect_timer_(strand_),
        backoff_(options.reconnect_min) {}

  ~ModbusTurntable() override {
    // Handlers still queued check `alive_` and return; the worker finishes its call in flight
    // (bounded by the response timeout) before the Wire it uses is destroyed.
    alive_.reset();
    poll_timer_.cancel();
    reconnect_timer_.cancel();
    worker_.join();
  }

  State state() const noexcept override { return state_; }
  const TableTelemetry& telemetry() const noexcept override { return telemetry_; }
  void subscribe_telemetry(TelemetrySink sink) override { on_telemetry_ = std::move(sink); }
  void subscribe_events(EventSink sink) override { on_event_ = std::move(sink); }

  void async_configure(Done done) override {
    if (state_ != State::unconfigured) return complete(std::move(done), {});
    if (configuring_) return complete(std::move(done), make_error_code(errc::not_confirmed));
    configuring_ = true;
    submit([](Wire& w) { return w.connect_and_read(); },
           [this, done = std::move(done)](Snapshot s) mutable {
             configuring_ = false;
             if (s.ec) return done(s.ec);
             state_ = State::inactive;
             link_up_ = true;
             absorb(s.telemetry, /*initial=*/true);
             start_polling();
             done({});
           });
  }

  void async_activate(Done done) override {
    if (state_ == State::active) return complete(std::move(done), {});
    command(
        std::move(done), Need::link, [](Wire& w) { return w.request_remote(); },
        [this](const CommandResult& r) {
          if (!r.ec) {
            state_ = State::active;
            safety_stopped_ = false;
          }
        });
  }

  void async_deactivate(Done done) override {
    if (state_ != State::active) return complete(std::move(done), {});
    command(
        std::move(done), Need::link, [](Wire& w) { return w.stop_all(); },
        [this](const CommandResult&) { drop_to_inactive(); });
  }

  void async_close(Done done) override {
    poll_timer_.cancel();
    reconnect_timer_.cancel();
    state_ = State::unconfigured;
    link_up_ = false;
    submit(
        [](Wire& w) {
          w.close();
          return 0;
        },
        [done = std::move(done)](int) { done({}); });
  }

  void async_enable(int axis, bool on, Done done) override {
    if (!check_axis(axis, done)) return;
    command(std::move(done), Need::active, [axis, on](Wire& w) { return w.enable(axis, on); });
  }

  void async_set_rate(int axis, DegPerSec rate, std::optional<DegPerSec2> accel,
                      Done done) override {
    if (!check_axis(axis, done)) return;
    tt::AxisHolding h;
    h.mode = static_cast<std::uint16_t>(tt::Mode::rate);
    h.demand_rate_dps = static_cast<float>(rate.value);
    h.demand_accel_dps2 = accel ? static_cast<float>(accel->value) : 0.0f;
    protocols::desc::Arguments args;
    args.set(Role::demand_rate, rate.value);
    if (accel) args.set(Role::demand_accel, accel->value);
    go(axis, h, devices::CommandKind::rate, args, std::move(done));
  }

  void async_move_to(int axis, Deg target, DegPerSec slew, DegPerSec2 accel, Done done) override {
    move(axis, tt::Mode::position, target, slew, accel, std::move(done));
  }

  void async_move_by(int axis, Deg step, DegPerSec slew, DegPerSec2 accel, Done done) override {
    move(axis, tt::Mode::relative_position, step, slew, accel, std::move(done));
  }

  void async_sine(int axis, const SineDemand& s, Done done) override {
    if (!check_axis(axis, done)) return;
    tt::AxisHolding h;
    h.mode = static_cast<std::uint16_t>(tt::Mode::sine);
    h.demand_accel_dps2 = static_cast<float>(s.ramp_accel.value);
    h.sine_amplitude_deg = static_cast<float>(s.amplitude.value);
    h.sine_frequency_hz = static_cast<float>(s.frequency_hz);
    h.sine_phase_deg = static_cast<float>(s.phase.value);
    h.sine_cycles = s.cycles;
    protocols::desc::Arguments args;
    args.set(Role::demand_accel, s.ramp_accel.value)
        .set(Role::sine_amplitude, s.amplitude.value)
        .set(Role::sine_frequency, s.frequency_hz)
        .set(Role::sine_phase, s.phase.value)
        .set(Role::sine_cycles, s.cycles);
    go(axis, h, devices::CommandKind::sine, args, std::move(done));
  }

  void async_home(int axis, Done done) override {
    if (!check_axis(axis, done)) return;
    tt::AxisHolding h;
    h.mode = static_cast<std::uint16_t>(tt::Mode::home);
    go(axis, h, devices::CommandKind::home, {}, std::move(done));
  }

  void async_stop(int axis, Done done) override {
    if (!check_axis(axis, done)) return;
    command(std::move(done), Need::link, [axis](Wire& w) { return w.stop(axis); });
  }

  void async_stop_all(Done done) override {
    command(std::move(done), Need::link, [](Wire& w) { return w.stop_all(/*tickets=*/true); });
  }

  void async_estop(Done done) override {
    command(
        std::move(done), Need::link, [](Wire& w) { return w.estop(); },
        [this](const CommandResult&) { drop_to_inactive(); });
  }

  void async_fault_reset(Done done) override {
    command(std::move(done), Need::active, [](Wire& w) { return w.fault_reset(); });
  }

  void async_set_limits(int axis, const tt::AxisLimits& limits, Done done) override {
    if (!check_axis(axis, done)) return;
    command(std::move(done), Need::active,
            [axis, limits](Wire& w) { return w.set_limits(axis, limits); });
  }

  void async_set_tolerances(int axis, const tt::AxisTolerances& tol, Done done) override {
    if (!check_axis(axis, done)) return;
    command(std::move(done), Need::active,
            [axis, tol](Wire& w) { return w.set_tolerances(axis, tol); });
  }

  void async_set_watchdog(std::chrono::milliseconds period, Done done) override {
    if (period.count() < 0 || period.count() > 0xFFFF)
      return complete(std::move(done), std::make_error_code(std::errc::invalid_argument));
    const auto ms = static_cast<std::uint16_t>(period.count());
    command(
        std::move(done), Need::active, [ms](Wire& w) { return w.set_watchdog(ms); },
        [this, ms](const CommandResult& r) {
          if (!r.ec) watchdog_ms_ = ms;
        });
  }

  std::optional<MotionTicket> last_command(int axis) const override {
    if (axis < 1 || axis > axes_) return std::nullopt;
    return tickets_[static_cast<std::size_t>(axis - 1)];
  }

  void async_read_telemetry(TelemetryHandler handler) override {
    if (state_ == State::unconfigured || !link_up_) {
      const auto ec =
          make_error_code(state_ == State::unconfigured ? errc::not_active : errc::disconnected);
      asio::post(strand_, [h = std::move(handler), ec, t = telemetry_] { h(ec, t); });
      return;
    }
    poll_now(std::move(handler));
  }

 private:
  enum class Need : std::uint8_t { link, active };

  // Runs `job(Wire&)` on the worker; `then(result)` on the strand unless this object is gone.
  template <class Job, class Then>
  void submit(Job job, Then then) {
    asio::post(worker_, [this, job = std::move(job), then = std::move(then), alive = alive_.weak(),
                         work = asio::make_work_guard(strand_)]() mutable {
      auto result = job(wire_);  // the destructor joins the worker before wire_ goes
      asio::post(strand_, [alive, then = std::move(then), result = std::move(result)]() mutable {
        if (alive.expired()) return;
        then(std::move(result));
      });
    });
  }

  template <class Fn>
  auto guarded(Fn fn) {
    return alive_.guard(std::move(fn));
  }

  // Completion handlers are never called from inside the initiating function (Asio's rule).
  void complete(Done done, std::error_code ec) {
    asio::post(strand_, guarded([done = std::move(done), ec] { done(ec); }));
  }

  bool check_axis(int axis, Done& done) {
    if (axis >= 1 && axis <= axes_) return true;
    complete(std::move(done), std::make_error_code(std::errc::invalid_argument));
    return false;
  }

  std::error_code admissible(Need need) const {
    if (state_ == State::unconfigured) return make_error_code(errc::not_active);
    if (!link_up_) return make_error_code(errc::disconnected);
    if (need == Need::active && state_ != State::active) return make_error_code(errc::not_active);
    return {};
  }

  template <class Job, class After = void (*)(const CommandResult&)>
  void command(
      Done done, Need need, Job job, After after = [](const CommandResult&) {}) {
    if (const auto ec = admissible(need)) return complete(std::move(done), ec);
    submit(std::move(job),
           [this, done = std::move(done), after = std::move(after)](CommandResult r) mutable {
             if (r.after) absorb_axis(*r.after, r.ec);
             if (r.system_after) absorb_system(*r.system_after);
             for (std::size_t i = 0; i < tickets_.size(); ++i)
               if (r.ticket_touched[i]) tickets_[i] = r.tickets[i];
             after(r);
             // A verdict of the table (reject, fault, refusal) is an answer, not a driver error.
             if (r.ec && !table_verdict(r.ec) && r.ec != errc::not_confirmed)
               on_driver_error(r.ec, "command failed", r.may_move);
             else if (r.ec == errc::not_confirmed && r.may_move)
               on_driver_error(r.ec, "command not confirmed", true);
             done(r.ec);
           });
  }

  void go(int axis, const tt::AxisHolding& demand, devices::CommandKind kind,
          const protocols::desc::Arguments& args, Done done) {
    command(std::move(done), Need::active,
            [axis, demand, kind, args](Wire& w) { return w.go(axis, demand, kind, args); });
  }

  void move(int axis, tt::Mode mode, Deg position, DegPerSec slew, DegPerSec2 accel, Done done) {
    if (!check_axis(axis, done)) return;
    const auto udeg = tt::deg_to_udeg(position.value);
    if (!udeg) {
      const auto code = std::isfinite(position.value) ? tt::RejectCode::position_out_of_limits
                                                      : tt::RejectCode::not_finite;
      return complete(std::move(done), make_refusal(code));
    }
    tt::AxisHolding h;
    h.mode = static_cast<std::uint16_t>(mode);
    h.demand_position_udeg = *udeg;
    h.demand_rate_dps = static_cast<float>(slew.value);
    h.demand_accel_dps2 = static_cast<float>(accel.value);
    protocols::desc::Arguments args;
    args.set(Role::demand_position, position.value)
        .set(Role::demand_rate, slew.value)
        .set(Role::demand_accel, accel.value);
    go(axis, h,
       mode == tt::Mode::position ? devices::CommandKind::position
                                  : devices::CommandKind::relative_position,
       args, std::move(done));
  }

  void drop_to_inactive() {
    if (state_ == State::active) state_ = State::inactive;
  }

  // ---- telemetry ------------------------------------------------------------------------

  void start_polling() {
    if (opt_.poll_period.count() <= 0) return;
    next_poll_ = Clock::now();
    schedule_poll();
  }

  void schedule_poll() {
    // Fixed cadence: the next deadline is the previous one plus the period, not "now + period";
    // ticks missed while a poll ran long are skipped, not bunched.
    const auto now = Clock::now();
    next_poll_ += opt_.poll_period;
    if (next_poll_ < now) next_poll_ = now + opt_.poll_period;
    poll_timer_.expires_at(next_poll_);
    poll_timer_.async_wait(guarded([this](boost::system::error_code ec) {
      if (ec || state_ == State::unconfigured) return;
      if (link_up_ && !poll_in_flight_) poll_now(nullptr);
      schedule_poll();
    }));
  }

  void poll_now(TelemetryHandler handler) {
    std::optional<std::uint16_t> heartbeat;
    const auto now = Clock::now();
    if (watchdog_ms_ > 0 && now - last_heartbeat_ >= std::chrono::milliseconds(watchdog_ms_) / 4) {
      heartbeat = ++heartbeat_;
      last_heartbeat_ = now;
    }
    const bool periodic = !handler;
    if (periodic) poll_in_flight_ = true;
    submit([heartbeat](Wire& w) { return w.poll(heartbeat); },
           [this, periodic, handler = std::move(handler)](PollResult r) {
             if (periodic) poll_in_flight_ = false;
             if (r.ec) {
               if (state_ != State::unconfigured && link_up_)
                 on_driver_error(r.ec, "telemetry poll", false);
               if (handler) handler(r.ec, telemetry_);
               return;
             }
             absorb(r.telemetry);
             // A safety stop that could not be sent (the table refused every write) is retried
             // as soon as the table answers again and is still moving.
             if (stop_pending_ && !safety_in_flight_ && telemetry_.any_moving()) {
               stop_pending_ = false;
               safety_stop(make_error_code(errc::not_confirmed), "retrying the safety stop");
             }
             if (periodic && on_telemetry_) on_telemetry_(telemetry_);
             if (handler) handler({}, telemetry_);
           });
  }

  void emit(TableEvent e) {
    e.at = Clock::now();
    if (on_event_) on_event_(e);
  }

  // Raises the events of the rising edges between the axis as last seen and `now`. `initial`:
  // the first state read after (re)connecting, which says what the table is, not what changed.
  void absorb_axis(const AxisState& now, std::error_code verdict, bool initial = false) {
    auto& prev = telemetry_.axes[static_cast<std::size_t>(now.axis - 1)];
    const auto rising = [&](std::uint16_t bit) { return now.has(bit) && !prev.has(bit); };
    const auto event = [&](Kind k) {
      TableEvent e;
      e.kind = k;
      e.axis = now.axis;
      e.fault = now.fault();
      e.reject = now.reject();
      return e;
    };
    if (rising(tt::axis_status::AT_RATE)) emit(event(Kind::at_rate));
    if (rising(tt::axis_status::IN_POSITION)) emit(event(Kind::in_position));
    if (rising(tt::axis_status::FAULT)) emit(event(Kind::fault));
    if (!now.faulted() && prev.faulted()) emit(event(Kind::fault_cleared));
    // A command rejected while the flag was still set from the previous rejection has no edge;
    // its verdict says so. CMD_REJECTED and REJECT_CODE are sticky in the controller (they stay
    // until a command is accepted): found set at connect they are an old command's verdict
    // (perhaps another client's, or a previous `fogrig table` run's), not an event.
    if ((rising(tt::axis_status::CMD_REJECTED) && !initial) ||
        (table_verdict(verdict) == TableVerdict::rejected &&
         now.has(tt::axis_status::CMD_REJECTED)))
      emit(event(Kind::reject));
    if (rising(tt::axis_status::LIMIT_HIGH)) emit(event(Kind::limit_high));
    if (rising(tt::axis_status::LIMIT_LOW)) emit(event(Kind::limit_low));
    if (rising(tt::axis_status::ESTOP)) emit(event(Kind::estop));
    prev = now;
  }

  void absorb_system(const tt::SystemStatus& now) {
    const auto& prev = telemetry_.system;
    const auto rising = [&](std::uint16_t bit) { return now.has(bit) && !prev.has(bit); };
    if (rising(tt::sys_status::HW_ESTOP_OPEN)) {
      TableEvent e;
      e.kind = Kind::estop;
      e.detail = "hardware e-stop open";
      emit(e);
    }
    if (rising(tt::sys_status::WATCHDOG_TRIPPED)) {
      TableEvent e;
      e.kind = Kind::watchdog;
      emit(e);
    }
    telemetry_.system = now;
  }

  void absorb(const TableTelemetry& t, bool initial = false) {
    absorb_system(t.system);
    for (const auto& a : t.axes) absorb_axis(a, {}, initial);
    telemetry_.read_at = t.read_at;
    ++telemetry_.poll;
  }

  // ---- errors, safety, reconnect -----------------------------------------------------------

  void on_driver_error(std::error_code ec, const char* what, bool command_may_have_moved) {
    const bool moving = telemetry_.any_moving() || command_may_have_moved;
    const bool link_lost = is_link_error(ec);
    if (moving && !safety_in_flight_ && !safety_stopped_) {
      safety_stop(ec, what);
    } else {
      TableEvent e;
      e.kind = Kind::driver_error;
      e.error = ec;
      e.detail = what;
      emit(e);
    }
    if (link_lost) link_down(ec, moving);
  }

  void safety_stop(std::error_code cause, std::string what) {
    safety_in_flight_ = true;
    drop_to_inactive();
    submit([](Wire& w) { return w.safety_stop(); },
           [this, cause, what = std::move(what)](SafetyResult s) {
             safety_in_flight_ = false;
             if (s.telemetry) absorb(*s.telemetry);
             TableEvent e;
             e.kind = Kind::safety_stop;
             e.confirmed = s.confirmed;
             e.estop_sent = s.estop_sent;
             e.error = cause;
             e.detail =
                 what + (s.confirmed
                             ? ": all axes commanded to stop"
                             : (s.estop_sent ? ": stop not confirmed, software e-stop sent"
                                             : ": stop and e-stop failed, retried on reconnect"));
             if (s.ec && !s.confirmed) e.detail += " (" + s.ec.message() + ")";
             safety_stopped_ = s.confirmed || s.estop_sent;
             stop_pending_ = !safety_stopped_;
             emit(e);
           });
  }

  void link_down(std::error_code ec, bool unsafe) {
    if (!link_up_) return;
    link_up_ = false;
    drop_to_inactive();
    TableEvent e;
    e.kind = Kind::link_down;
    e.unsafe = unsafe;
    e.error = ec;
    e.detail = unsafe ? "link lost while the table was moving" : "link lost";
    emit(e);
    submit(
        [](Wire& w) {
          w.close();
          return 0;
        },
        [](int) {});
    if (opt_.reconnect) schedule_reconnect();
  }

  void schedule_reconnect() {
    reconnect_timer_.expires_after(backoff_);
    reconnect_timer_.async_wait(guarded([this](boost::system::error_code ec) {
      if (ec || state_ == State::unconfigured) return;
      submit([](Wire& w) { return w.connect_and_read(); },
             [this](Snapshot s) {
               if (state_ == State::unconfigured) return;
               if (s.ec) {
                 backoff_ = std::min(backoff_ * 2, opt_.reconnect_max);
                 return schedule_reconnect();
               }
               backoff_ = opt_.reconnect_min;
               link_up_ = true;
               // The actual state comes first: telemetry from before the outage says nothing now.
               absorb(s.telemetry, /*initial=*/true);
               TableEvent e;
               e.kind = Kind::link_up;
               e.detail =
                   s.telemetry.any_moving() ? "reconnected; the table is moving" : "reconnected";
               emit(e);
               if (stop_pending_ && s.telemetry.any_moving()) {
                 stop_pending_ = false;
                 safety_stop(make_error_code(errc::disconnected),
                             "stop pending since the link was lost");
               } else {
                 stop_pending_ = false;
               }
             });
    }));
  }

  asio::strand<asio::io_context::executor_type> strand_;
  TurntableOptions opt_;
  int axes_;  // the table's axes (its description's)
  Wire wire_;  // worker thread only
  asio::steady_timer poll_timer_;
  asio::steady_timer reconnect_timer_;
  AliveToken alive_;

  State state_ = State::unconfigured;
  bool configuring_ = false;
  bool link_up_ = false;
  bool poll_in_flight_ = false;
  bool safety_in_flight_ = false;
  bool safety_stopped_ = false;  // a stop was confirmed (or e-stop sent) since the last activate
  bool stop_pending_ = false;    // neither could be sent: stop on reconnect if still moving
  TableTelemetry telemetry_;
  std::array<std::optional<MotionTicket>, tt::kAxisCount> tickets_{};
  Clock::time_point next_poll_{};
  std::uint16_t watchdog_ms_ = 0;
  std::uint16_t heartbeat_ = 0;
  Clock::time_point last_heartbeat_{};
  std::chrono::milliseconds backoff_;
  TelemetrySink on_telemetry_;
  EventSink on_event_;
  asio::thread_pool worker_{1};  // last: joined (in the destructor) before anything it uses goes
};

}  // namespace

std::unique_ptr<Turntable> make_modbus_turntable(asio::io_context& io, TurntableEndpoint endpoint,
                                                 TurntableOptions options) {
  return std::make_unique<ModbusTurntable>(io, std::move(endpoint), options);
}

}  // namespace fogrig::drivers
