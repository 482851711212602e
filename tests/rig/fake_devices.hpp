#pragma once
// In-process fakes of the driver interfaces for the runner's unit tests: a table whose axes
// reach their demand at the next poll (and report AT_RATE there), and a gyro that streams frames
// of the table's axis-1 rate in bursts from a timer. Both run on the test's io_context and have
// fault knobs: a table fault, a link loss, a gyro stall, an unplug, skipped frames, a temperature.
// Every command the runner sends is logged, so tests can assert the stop.
#include <boost/asio/io_context.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <cmath>
#include <deque>
#include <functional>
#include <optional>
#include <string>
#include <utility>  // before Asio: GCC 12 + C++20
#include <vector>

#include "fogrig/drivers/gyroscope.hpp"
#include "fogrig/drivers/turntable.hpp"

namespace fogrig::test {

namespace drv = fogrig::drivers;
namespace tt = fogrig::protocols::turntable;

class FakeTable final : public drv::Turntable {
 public:
  explicit FakeTable(boost::asio::io_context& io) : io_(io), poll_timer_(io) {
    for (int a = 1; a <= 3; ++a) tel_.axes[static_cast<std::size_t>(a - 1)].axis = a;
  }
  ~FakeTable() override { poll_timer_.cancel(); }

  // ---- knobs ----
  /// FAULT on `axis` (drive fault): the axis stops at once, the event goes out, state Inactive.
  void inject_fault(int axis) {
    auto& ax = axis_ref(axis);
    ax.raw.status |= tt::axis_status::FAULT;
    ax.raw.fault_code = static_cast<std::uint16_t>(tt::FaultCode::drive);
    demand_[static_cast<std::size_t>(axis - 1)] = 0.0;
    ax.raw.rate_dps = 0.0f;
    if (state_ == State::active) state_ = State::inactive;
    drv::TableEvent e;
    e.kind = drv::TableEvent::Kind::fault;
    e.axis = axis;
    e.fault = tt::FaultCode::drive;
    emit(e);
  }
  /// async_configure fails with this (a table that does not answer at connect).
  std::error_code configure_error;
  /// The link goes: every later command fails with errc::timeout; polls stop.
  void lose_link() {
    link_up_ = false;
    drv::TableEvent e;
    e.kind = drv::TableEvent::Kind::link_down;
    e.unsafe = tel_.any_moving();
    e.error = make_error_code(fogrig::errc::timeout);
    emit(e);
  }
  void restore_link() {
    link_up_ = true;
    drv::TableEvent e;
    e.kind = drv::TableEvent::Kind::link_up;
    emit(e);
  }
  void clear_fault(int axis) {
    auto& ax = axis_ref(axis);
    ax.raw.status &= static_cast<std::uint16_t>(~tt::axis_status::FAULT);
    ax.raw.fault_code = 0;
  }

  /// The table acknowledges every motion command but applies none of them (as a GO that was no
  /// rising edge): what it shows stays what it did before.
  bool deaf = false;
  /// The axis holds a position (MODE_ACTUAL POSITION, IN_POSITION), as after an earlier move.
  void hold_position(int axis, double deg) {
    auto& ax = axis_ref(axis);
    ax.raw.mode_actual = static_cast<std::uint16_t>(tt::Mode::position);
    ax.raw.position_udeg = static_cast<std::int32_t>(std::llround(deg * 1e6));
    ax.raw.status |= tt::axis_status::IN_POSITION;
  }

  [[nodiscard]] const std::vector<std::string>& commands() const { return commands_; }
  [[nodiscard]] bool has_command(const std::string& c) const {
    for (const auto& x : commands_)
      if (x == c) return true;
    return false;
  }
  [[nodiscard]] double rate(int axis) const { return demand_[static_cast<std::size_t>(axis - 1)]; }
  [[nodiscard]] bool all_stopped() const {
    for (const auto& a : tel_.axes)
      if (a.raw.rate_dps != 0.0f) return false;
    return true;
  }

  // ---- Turntable ----
  [[nodiscard]] State state() const noexcept override { return state_; }
  void async_configure(Done d) override {
    log("configure");
    if (configure_error) {
      boost::asio::post(io_, [d = std::move(d), ec = configure_error] { d(ec); });
      return;
    }
    if (!link_up_) return fail(std::move(d));
    state_ = State::inactive;
    arm_poll();
    ok(std::move(d));
  }
  void async_activate(Done d) override {
    log("activate");
    if (!link_up_) return fail(std::move(d));
    state_ = State::active;
    ok(std::move(d));
  }
  void async_deactivate(Done d) override {
    log("deactivate");
    if (!link_up_) return fail(std::move(d));
    stop_everything();
    state_ = State::inactive;
    ok(std::move(d));
  }
  void async_close(Done d) override {
    log("close");
    poll_timer_.cancel();
    state_ = State::unconfigured;
    ok(std::move(d));
  }
  void async_enable(int axis, bool on, Done d) override {
    log("enable " + std::to_string(axis) + (on ? " on" : " off"));
    if (!link_up_) return fail(std::move(d));
    auto& ax = axis_ref(axis);
    if (on)
      ax.raw.status |= tt::axis_status::ENABLED;
    else
      ax.raw.status &= static_cast<std::uint16_t>(~tt::axis_status::ENABLED);
    ok(std::move(d));
  }
  void async_set_rate(int axis, DegPerSec rate, std::optional<DegPerSec2>, Done d) override {
    log("set_rate " + std::to_string(axis) + " " + std::to_string(rate.value));
    if (!link_up_ || state_ != State::active) return fail(std::move(d));
    auto& ax = axis_ref(axis);
    if (!deaf) {
      demand_[static_cast<std::size_t>(axis - 1)] = rate.value;
      target_[static_cast<std::size_t>(axis - 1)].reset();
      ax.raw.status &=
          static_cast<std::uint16_t>(~(tt::axis_status::AT_RATE | tt::axis_status::IN_POSITION));
      ax.raw.mode_actual = static_cast<std::uint16_t>(tt::Mode::rate);
    }
    drv::MotionTicket t;
    t.goal = drv::MotionTicket::Goal::at_rate;
    t.mode = tt::Mode::rate;
    t.rate_dps = rate.value;
    ticket(axis, t);
    ok(std::move(d));
  }
  void async_move_to(int axis, Deg target, DegPerSec, DegPerSec2, Done d) override {
    log("move_to " + std::to_string(axis));
    if (!link_up_ || state_ != State::active) return fail(std::move(d));
    if (!deaf) {
      target_[static_cast<std::size_t>(axis - 1)] = target.value;
      auto& ax = axis_ref(axis);
      ax.raw.mode_actual = static_cast<std::uint16_t>(tt::Mode::position);
      ax.raw.status &= static_cast<std::uint16_t>(~tt::axis_status::IN_POSITION);
    }
    drv::MotionTicket t;
    t.goal = drv::MotionTicket::Goal::in_position;
    t.mode = tt::Mode::position;
    t.target_deg = target.value;
    t.in_position_tol_deg = 0.001;
    ticket(axis, t);
    ok(std::move(d));
  }
  void async_move_by(int axis, Deg, DegPerSec, DegPerSec2, Done d) override {
    log("move_by " + std::to_string(axis));
    ok(std::move(d));
  }
  void async_sine(int axis, const drv::SineDemand&, Done d) override {
    log("sine " + std::to_string(axis));
    ok(std::move(d));
  }
  void async_home(int axis, Done d) override {
    log("home " + std::to_string(axis));
    ok(std::move(d));
  }
  void async_stop(int axis, Done d) override {
    log("stop " + std::to_string(axis));
    if (!link_up_) return fail(std::move(d));
    demand_[static_cast<std::size_t>(axis - 1)] = 0.0;
    ticket(axis, drv::MotionTicket{});
    ok(std::move(d));
  }
  void async_stop_all(Done d) override {
    log("stop_all");
    if (!link_up_) return fail(std::move(d));
    stop_everything();
    for (int a = 1; a <= 3; ++a) ticket(a, drv::MotionTicket{});
    ok(std::move(d));
  }
  void async_estop(Done d) override {
    log("estop");
    if (!link_up_) return fail(std::move(d));
    stop_everything();
    ok(std::move(d));
  }
  void async_fault_reset(Done d) override {
    log("fault_reset");
    ok(std::move(d));
  }
  void async_set_limits(int axis, const tt::AxisLimits&, Done d) override {
    log("set_limits " + std::to_string(axis));
    ok(std::move(d));
  }
  void async_set_tolerances(int axis, const tt::AxisTolerances&, Done d) override {
    log("set_tolerances " + std::to_string(axis));
    ok(std::move(d));
  }
  void async_set_watchdog(std::chrono::milliseconds, Done d) override {
    log("set_watchdog");
    ok(std::move(d));
  }
  void async_read_telemetry(TelemetryHandler h) override {
    if (!link_up_) {
      boost::asio::post(
          io_, [h = std::move(h), t = tel_] { h(make_error_code(fogrig::errc::timeout), t); });
      return;
    }
    update();
    boost::asio::post(io_, [h = std::move(h), t = tel_] { h({}, t); });
  }
  [[nodiscard]] std::optional<drv::MotionTicket> last_command(int axis) const override {
    return tickets_.at(static_cast<std::size_t>(axis - 1));
  }
  [[nodiscard]] const drv::TableTelemetry& telemetry() const noexcept override { return tel_; }
  void subscribe_telemetry(TelemetrySink s) override { tsink_ = std::move(s); }
  void subscribe_events(EventSink s) override { esink_ = std::move(s); }

 private:
  drv::AxisState& axis_ref(int axis) { return tel_.axes.at(static_cast<std::size_t>(axis - 1)); }
  void log(std::string c) { commands_.push_back(std::move(c)); }
  // The command is confirmed by the next update (its counter moves past this one).
  void ticket(int axis, drv::MotionTicket t) {
    t.axis = axis;
    t.counter = axis_ref(axis).raw.sample_counter;
    tickets_.at(static_cast<std::size_t>(axis - 1)) = t;
  }
  void ok(Done d) {
    boost::asio::post(io_, [d = std::move(d)] { d({}); });
  }
  void fail(Done d) {
    boost::asio::post(io_, [d = std::move(d)] { d(make_error_code(fogrig::errc::timeout)); });
  }
  void emit(const drv::TableEvent& e) {
    auto copy = e;
    boost::asio::post(io_, [this, copy] {
      if (esink_) esink_(copy);
    });
  }
  void stop_everything() {
    demand_ = {0.0, 0.0, 0.0};
    update();
  }
  // The axes reach their demand (rate, or position target) at the next update: AT_RATE or
  // IN_POSITION from then on.
  void update() {
    ++tel_.poll;
    tel_.read_at = std::chrono::steady_clock::now();
    for (std::size_t i = 0; i < 3; ++i) {
      auto& ax = tel_.axes[i];
      ax.read_at = tel_.read_at;
      ++ax.raw.sample_counter;
      ax.raw.rate_dps = static_cast<float>(demand_[i]);
      if (demand_[i] != 0.0)
        ax.raw.status |= tt::axis_status::MOVING;
      else
        ax.raw.status &= static_cast<std::uint16_t>(~tt::axis_status::MOVING);
      if (target_[i]) {
        ax.raw.position_udeg = static_cast<std::int32_t>(std::llround(*target_[i] * 1e6));
        ax.raw.status |= tt::axis_status::IN_POSITION;
      } else if (ax.raw.mode_actual != static_cast<std::uint16_t>(tt::Mode::position)) {
        ax.raw.status |= tt::axis_status::AT_RATE;
      }
    }
  }
  void arm_poll() {
    poll_timer_.expires_after(std::chrono::milliseconds(2));
    poll_timer_.async_wait([this](boost::system::error_code ec) {
      if (ec || state_ == State::unconfigured) return;
      if (link_up_) {
        update();
        if (tsink_) tsink_(tel_);
      }
      arm_poll();
    });
  }

  boost::asio::io_context& io_;
  boost::asio::steady_timer poll_timer_;
  State state_ = State::unconfigured;
  drv::TableTelemetry tel_;
  std::array<double, 3> demand_{};
  std::array<std::optional<drv::MotionTicket>, 3> tickets_{};
  std::array<std::optional<double>, 3> target_{};
  bool link_up_ = true;
  std::vector<std::string> commands_;
  TelemetrySink tsink_;
  EventSink esink_;
};

class FakeGyro final : public drv::Gyroscope {
 public:
  FakeGyro(boost::asio::io_context& io, const FakeTable& table, double rate_hz)
      : io_(io), table_(table), rate_hz_(rate_hz), timer_(io) {
    link_.rate_hz = rate_hz;
  }
  ~FakeGyro() override { timer_.cancel(); }

  // ---- knobs ----
  double bias_dps = 0.01;
  double scale = 1.0;
  double temperature_c = 25.0;
  std::size_t burst = 20;  ///< frames per timer tick (1 ms)
  /// Called before every frame with the index of the frame about to be sent.
  std::function<void(std::uint64_t)> before_frame;
  /// Real-time mode when > 0: frames are produced at rate_hz x `realtime_speed` per wall second
  /// (device time follows the wall clock, as with fogrig-mock --speed), each with the table's
  /// rate at that moment, and delivered `lag(index)` after they were produced: a serial backlog.
  double realtime_speed = 0.0;
  std::function<std::chrono::microseconds(std::uint64_t)> lag;
  /// What configure completes with (e.g. errc::rate_mismatch), and the rate it measured.
  std::error_code configure_error;
  drv::RateMeasurement rate;

  void stall() {
    streaming_ = false;
    emit(drv::GyroEvent::Kind::stall);
  }
  void unplug() {
    streaming_ = false;
    drv::GyroEvent e;
    e.kind = drv::GyroEvent::Kind::link_down;
    e.error = std::make_error_code(std::errc::io_error);
    raise(e);
  }
  /// The next `n` frames never arrive (the device index jumps).
  void skip(std::uint64_t n) { device_index_ += n; }
  void resume_stream() { streaming_ = true; }
  [[nodiscard]] std::uint64_t sent() const { return sent_; }

  // ---- Gyroscope ----
  [[nodiscard]] State state() const noexcept override { return state_; }
  void async_configure(Done d) override {
    if (configure_error) {
      boost::asio::post(io_, [d = std::move(d), ec = configure_error] { d(ec); });
      return;
    }
    state_ = State::inactive;
    ok(std::move(d));
  }
  void async_activate(Done d) override {
    state_ = State::active;
    arm();
    ok(std::move(d));
  }
  void async_deactivate(Done d) override {
    state_ = State::inactive;
    ok(std::move(d));
  }
  void async_close(Done d) override {
    state_ = State::unconfigured;
    timer_.cancel();
    ok(std::move(d));
  }
  [[nodiscard]] protocols::kvh::LinkConfig link_config() const noexcept override { return link_; }
  [[nodiscard]] drv::GyroCounters counters() const noexcept override {
    drv::GyroCounters c;
    c.parser.frames = sent_;
    c.delivered = sent_;
    c.rate = rate;
    return c;
  }
  void subscribe_samples(SampleSink s) override { ssink_ = std::move(s); }
  void subscribe_events(EventSink s) override { esink_ = std::move(s); }

 private:
  void ok(Done d) {
    boost::asio::post(io_, [d = std::move(d)] { d({}); });
  }
  void emit(drv::GyroEvent::Kind k) {
    drv::GyroEvent e;
    e.kind = k;
    raise(e);
  }
  void raise(const drv::GyroEvent& e) {
    boost::asio::post(io_, [this, e] {
      if (esink_) esink_(e);
    });
  }
  void arm() {
    timer_.expires_after(std::chrono::milliseconds(1));
    timer_.async_wait([this](boost::system::error_code ec) {
      if (ec || state_ == State::unconfigured) return;
      if (realtime_speed > 0.0) {
        realtime_tick();
        return arm();
      }
      for (std::size_t i = 0; i < burst && streaming_ && state_ == State::active; ++i) {
        if (before_frame) before_frame(sent_);
        if (!streaming_ || state_ != State::active) break;
        drv::GyroReading r = make_reading();
        r.arrival = std::chrono::steady_clock::now();
        ++sent_;
        if (ssink_) ssink_(r);
      }
      arm();
    });
  }

  drv::GyroReading make_reading() {
    drv::GyroReading r;
    r.index = sent_;
    r.sequence = device_index_ % 128;
    r.status = 0x04;
    r.is_valid = true;
    r.temperature_c = temperature_c;
    r.rate_dps[0] = scale * table_.rate(1) + bias_dps;
    r.device_index = device_index_;
    r.device_time = Seconds(static_cast<double>(device_index_) / rate_hz_);
    ++device_index_;
    return r;
  }
  void realtime_tick() {
    const auto now = std::chrono::steady_clock::now();
    if (produced_ == 0 && queue_.empty()) rt0_ = now;
    const double due = std::chrono::duration<double>(now - rt0_).count() * rate_hz_ * realtime_speed;
    while (streaming_ && state_ == State::active && static_cast<double>(produced_) <= due) {
      queue_.push_back({now, produced_, make_reading()});
      ++produced_;
    }
    while (!queue_.empty()) {
      auto& q = queue_.front();
      const auto l = lag ? lag(q.index) : std::chrono::microseconds(0);
      if (q.produced + l > now) break;
      q.reading.arrival = now;
      q.reading.index = sent_;
      ++sent_;
      const auto r = q.reading;
      queue_.pop_front();
      if (ssink_) ssink_(r);
    }
  }
  struct Queued {
    std::chrono::steady_clock::time_point produced;
    std::uint64_t index;
    drv::GyroReading reading;
  };

  boost::asio::io_context& io_;
  const FakeTable& table_;
  std::deque<Queued> queue_;
  std::uint64_t produced_ = 0;
  std::chrono::steady_clock::time_point rt0_{};
  double rate_hz_;
  boost::asio::steady_timer timer_;
  protocols::kvh::LinkConfig link_;
  State state_ = State::unconfigured;
  bool streaming_ = true;
  std::uint64_t device_index_ = 0;
  std::uint64_t sent_ = 0;
  SampleSink ssink_;
  EventSink esink_;
};

}  // namespace fogrig::test
