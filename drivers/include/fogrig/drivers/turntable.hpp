#pragma once
/// The rate table as the rig sees it (STYLE.md §3.5): a lifecycle, typed motion commands checked
/// against the table's limits, telemetry and events pushed to subscribers. The real device
/// (ModbusTurntable, register map v1 of docs/protocols.md §2) and the in-process fakes of the rig's
/// unit tests implement it.
///
/// Lifecycle (the names and meanings of ros2_control's hardware components):
///
///     Unconfigured --configure--> Inactive --activate--> Active
///          ^                         |  ^                  |
///          +---------close-----------+  +---deactivate-----+
///                                       +---link loss, safety stop (automatic)
///
/// - Unconfigured: no communication.
/// - Inactive: link open, state read, telemetry flowing; no motion commands (errc::not_active),
///   except the safety commands stop, stop_all and estop, which are accepted whenever the link is
///   up.
/// - Active: remote control granted; every command allowed.
///
/// Threading: every handler and subscriber runs on the implementation's strand (one io_context,
/// no locks needed by the caller). Calls are made from that strand (or before the io_context runs).
/// Completion handlers are called exactly once, unless the object is destroyed first (then they
/// are dropped, never called).
///
/// Errors (STYLE.md §3.7): runtime failures arrive as std::error_code in handlers, never as
/// exceptions: fogrig::errc (timeout, disconnected, not_active, not_confirmed...), the table's own
/// verdicts (make_reject_error / make_fault_error / make_refusal: `ec.message()` is
/// "REJECT RATE_OVER_LIMIT"), Modbus errors. A command refused by the driver's limit check is
/// never sent.
///
/// Safety: any driver error while an axis moves (a failed poll, a failed or unconfirmed command,
/// the link lost) makes the implementation command a controlled stop of all axes, and a software
/// e-stop if that stop cannot be confirmed; it reports a TableEvent::Kind::safety_stop and drops
/// to Inactive. Motion needs an explicit activate afterwards.
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <optional>
#include <string>
#include <system_error>

#include "fogrig/drivers/errc.hpp"
#include "fogrig/drivers/units.hpp"
#include "fogrig/protocols/turntable_codec.hpp"

namespace fogrig::drivers {

namespace tt = protocols::turntable;

/// One axis as last read (one FC04 block per axis), with typed accessors.
struct AxisState {
  int axis = 0;         ///< 1 inner, 2 middle, 3 outer
  Timestamp read_at{};  ///< host time the reply arrived
  tt::AxisTelemetry raw;

  [[nodiscard]] bool has(std::uint16_t status_bit) const noexcept { return raw.has(status_bit); }
  [[nodiscard]] bool enabled() const noexcept { return has(tt::axis_status::ENABLED); }
  [[nodiscard]] bool moving() const noexcept { return has(tt::axis_status::MOVING); }
  [[nodiscard]] bool at_rate() const noexcept { return has(tt::axis_status::AT_RATE); }
  [[nodiscard]] bool in_position() const noexcept { return has(tt::axis_status::IN_POSITION); }
  [[nodiscard]] bool faulted() const noexcept { return has(tt::axis_status::FAULT); }
  [[nodiscard]] tt::Mode mode() const noexcept { return static_cast<tt::Mode>(raw.mode_actual); }
  [[nodiscard]] DegPerSec rate() const noexcept { return {raw.rate_dps}; }
  [[nodiscard]] DegPerSec2 accel() const noexcept { return {raw.accel_dps2}; }
  [[nodiscard]] Deg position() const noexcept {
    return {raw.position_deg()};
  }  ///< 0..360 on a continuous axis
  [[nodiscard]] Deg total_angle() const noexcept { return {raw.total_angle_deg()}; }  ///< unwrapped
  [[nodiscard]] tt::FaultCode fault() const noexcept { return raw.fault(); }
  [[nodiscard]] tt::RejectCode reject() const noexcept { return raw.reject(); }
  [[nodiscard]] DegPerSec factory_rate_max() const noexcept { return {raw.factory_rate_max_dps}; }
  [[nodiscard]] DegPerSec2 factory_accel_max() const noexcept {
    return {raw.factory_accel_max_dps2};
  }
};

/// One telemetry poll: the global status and every axis.
struct TableTelemetry {
  Timestamp read_at{};     ///< host time the last reply of the poll arrived
  std::uint64_t poll = 0;  ///< polls completed since configure
  tt::SystemStatus system;
  std::array<AxisState, tt::kAxisCount> axes{};
  [[nodiscard]] const AxisState& axis(int n) const {
    return axes.at(static_cast<std::size_t>(n - 1));
  }
  [[nodiscard]] bool any_moving() const noexcept {
    for (const auto& a : axes)
      if (a.moving()) return true;
    return false;
  }
};

/// Something the rig must know about, raised on the rising edge of a flag or by the driver.
struct TableEvent {
  enum class Kind : std::uint8_t {
    at_rate,        ///< AT_RATE set (axis)
    in_position,    ///< IN_POSITION set (axis)
    fault,          ///< FAULT set; `fault` names the code (axis)
    fault_cleared,  ///< FAULT cleared (axis)
    reject,         ///< CMD_REJECTED set; `reject` names the code (axis)
    limit_high,     ///< LIMIT_HIGH set (axis)
    limit_low,      ///< LIMIT_LOW set (axis)
    estop,          ///< ESTOP set on an axis, or the hardware e-stop opened (axis 0)
    watchdog,       ///< the table's watchdog tripped (axis 0)
    link_down,      ///< the link was lost; `unsafe` when an axis was moving
    link_up,        ///< the link is back and the actual state has been read
    safety_stop,    ///< the driver stopped the table after an error; see `detail`, `error`
    driver_error,   ///< a poll or command failed (no axis moving: no stop needed)
  };
  Kind kind = Kind::driver_error;
  int axis = 0;  ///< 1..3, or 0 for the whole table
  Timestamp at{};
  tt::FaultCode fault = tt::FaultCode::none;
  tt::RejectCode reject = tt::RejectCode::ok;
  bool unsafe = false;      ///< link_down: the table was moving when the link went
  bool confirmed = false;   ///< safety_stop: the controlled stop was acknowledged by the table
  bool estop_sent = false;  ///< safety_stop: the stop was not confirmed, a software e-stop was sent
  std::error_code error;    ///< the cause (link_down, safety_stop, driver_error)
  std::string detail;       ///< human-readable, for logs
};
[[nodiscard]] std::string_view to_string(TableEvent::Kind k) noexcept;
/// One line for logs: "FAULT axis 2 OVERSPEED", "LINK_DOWN unsafe (timeout)".
[[nodiscard]] std::string describe(const TableEvent& e);

/// A sine demand (MODE=SINE).
struct SineDemand {
  Deg amplitude;
  double frequency_hz = 0.0;
  Deg phase;
  std::uint32_t cycles = 0;  ///< 0 = continuous
  DegPerSec2 ramp_accel;     ///< DEMAND_ACCEL, the ramp into the motion
};

/// What one accepted command asked of an axis, and the controller's SAMPLE_COUNTER read right
/// after its GO (or STOP) was acknowledged: the evidence that telemetry shows *this* command and
/// not what the axis did before it (another client's demand, a stale AT_RATE). `confirms()`
/// judges an axis state against it; the CLI's `--wait` and the runner's settle both use it
/// (docs/drivers.md, "Confirming a command").
struct MotionTicket {
  enum class Goal : std::uint8_t {
    at_rate,      ///< RATE: AT_RATE, and RATE at the demand
    in_position,  ///< POSITION, RELATIVE_POSITION, HOME: IN_POSITION at the target
    running,      ///< SINE: the sine is running (MODE_ACTUAL SINE)
    at_rest,      ///< STOP, STOP_ALL: MOVING clear
  };
  int axis = 0;
  Goal goal = Goal::at_rest;
  tt::Mode mode = tt::Mode::off;     ///< the mode commanded (OFF for a stop)
  double rate_dps = 0.0;             ///< at_rate: the demand
  double target_deg = 0.0;           ///< in_position: the absolute target (an unwrapped angle)
  bool target_on_circle = false;     ///< in_position: compare modulo 360 (no position limits)
  double at_rate_tol_dps = 0.0;      ///< the axis's AT_RATE_TOL when the command was sent
  double in_position_tol_deg = 0.0;  ///< the axis's IN_POS_TOL when the command was sent
  std::uint32_t counter = 0;  ///< SAMPLE_COUNTER of the first read after the command's last write
  std::uint64_t serial = 0;   ///< counts the driver's accepted commands (tells tickets apart)
};

/// True when `now` shows the ticket's command done: SAMPLE_COUNTER moved past the ticket's (a
/// controller update that ran entirely after the GO), and the goal holds: AT_RATE with
/// MODE_ACTUAL RATE and RATE within 2 x AT_RATE_TOL of the demand (the flag is the table's
/// verdict; the margin covers the ripple of the instantaneous RATE between its evaluations);
/// IN_POSITION with the position within 2 x IN_POS_TOL of the target; MODE_ACTUAL SINE and
/// MOVING; MOVING clear. A FAULT never confirms. A table whose counter never moves (a static
/// register server) never confirms.
[[nodiscard]] bool confirms(const MotionTicket& ticket, const AxisState& now) noexcept;
/// "AT_RATE 20 deg/s", "IN_POSITION 90 deg", "at rest": what the ticket waits for.
[[nodiscard]] std::string describe(const MotionTicket& ticket);

/// The rate table. Units: deg, deg/s, deg/s². Axis numbers 1..3; another number completes with
/// std::errc::invalid_argument and sends nothing.
class Turntable {
 public:
  enum class State : std::uint8_t { unconfigured, inactive, active };
  using Done = std::function<void(std::error_code)>;
  using TelemetryHandler = std::function<void(std::error_code, const TableTelemetry&)>;
  using TelemetrySink = std::function<void(const TableTelemetry&)>;
  using EventSink = std::function<void(const TableEvent&)>;

  virtual ~Turntable() = default;
  Turntable(const Turntable&) = delete;  // one owner per physical device
  Turntable& operator=(const Turntable&) = delete;

  [[nodiscard]] virtual State state() const noexcept = 0;
  /// Unconfigured -> Inactive: open the link, read the global status, every axis's limits and
  /// telemetry (factory limits included), start telemetry polling (and heartbeats if a watchdog
  /// is set). Fails with the link error; the state stays Unconfigured.
  virtual void async_configure(Done done) = 0;
  /// Inactive -> Active: request remote control and confirm it is granted (errc::not_confirmed
  /// when SYS_STATUS does not show REMOTE).
  virtual void async_activate(Done done) = 0;
  /// Active -> Inactive: controlled stop of all axes (ramp to 0 deg/s at LIMIT_ACCEL).
  virtual void async_deactivate(Done done) = 0;
  /// Any state -> Unconfigured: stop polling and close the link without commanding anything (a
  /// table left moving keeps moving; its watchdog, if set, stops it when heartbeats end).
  virtual void async_close(Done done) = 0;

  /// ENABLE on or off (Active). Completes when the write is acknowledged and the axis STATUS read
  /// back; a FAULT on the axis completes with its fault error.
  virtual void async_enable(int axis, bool on, Done done) = 0;
  /// MODE=RATE at `rate`, ramping at `accel` (the table's LIMIT_ACCEL when nullopt), then GO
  /// (Active). Completes when the table accepted it (CMD_REJECTED clear after GO); it does not
  /// wait for AT_RATE (that is an event).
  virtual void async_set_rate(int axis, DegPerSec rate, std::optional<DegPerSec2> accel,
                              Done done) = 0;
  /// MODE=POSITION to `target`, slewing at `slew` and `accel` (Active). Completes on acceptance;
  /// IN_POSITION is an event.
  virtual void async_move_to(int axis, Deg target, DegPerSec slew, DegPerSec2 accel, Done done) = 0;
  /// MODE=RELATIVE_POSITION by `step` (Active). Limits are checked against the position read
  /// just before sending.
  virtual void async_move_by(int axis, Deg step, DegPerSec slew, DegPerSec2 accel, Done done) = 0;
  /// MODE=SINE (Active). The peak rate and acceleration of the sine are checked.
  virtual void async_sine(int axis, const SineDemand& sine, Done done) = 0;
  /// MODE=HOME then GO (Active).
  virtual void async_home(int axis, Done done) = 0;
  /// STOP on one axis: decelerate at LIMIT_ACCEL (Inactive or Active).
  virtual void async_stop(int axis, Done done) = 0;
  /// Controlled stop of every axis (SYS_CONTROL STOP_ALL) (Inactive or Active).
  virtual void async_stop_all(Done done) = 0;
  /// Software e-stop, latched by the table until a fault reset (any configured state).
  virtual void async_estop(Done done) = 0;
  /// Fault reset of the table and every axis (Active). ENABLE must be raised again afterwards.
  virtual void async_fault_reset(Done done) = 0;
  /// User limits of an axis (Active). Refused (make_refusal) when above the factory limits.
  virtual void async_set_limits(int axis, const tt::AxisLimits& limits, Done done) = 0;
  /// AT_RATE / IN_POSITION windows of an axis (Active).
  virtual void async_set_tolerances(int axis, const tt::AxisTolerances& tol, Done done) = 0;
  /// WATCHDOG_MS (0 = off) (Active). While it is set the driver writes HEARTBEAT at a quarter
  /// of the period (at least once per telemetry poll).
  virtual void async_set_watchdog(std::chrono::milliseconds period, Done done) = 0;

  /// The ticket of the last command this object got accepted on `axis` (set_rate, move_to,
  /// move_by, sine, home, stop, stop_all), nullopt before the first one or after one that failed.
  [[nodiscard]] virtual std::optional<MotionTicket> last_command(int axis) const = 0;

  /// One poll now (any configured state), outside the periodic polling.
  virtual void async_read_telemetry(TelemetryHandler handler) = 0;
  /// The last telemetry received (a default value before the first poll).
  [[nodiscard]] virtual const TableTelemetry& telemetry() const noexcept = 0;
  /// Called for every periodic poll. One subscriber; a new call replaces it.
  virtual void subscribe_telemetry(TelemetrySink sink) = 0;
  /// Called for every event. One subscriber; a new call replaces it.
  virtual void subscribe_events(EventSink sink) = 0;

 protected:
  Turntable() = default;
};

[[nodiscard]] std::string_view to_string(Turntable::State s) noexcept;

// ---- inline definitions (header-only API target) -----------------------------------------

inline std::string_view to_string(TableEvent::Kind k) noexcept {
  switch (k) {
    case TableEvent::Kind::at_rate:
      return "AT_RATE";
    case TableEvent::Kind::in_position:
      return "IN_POSITION";
    case TableEvent::Kind::fault:
      return "FAULT";
    case TableEvent::Kind::fault_cleared:
      return "FAULT_CLEARED";
    case TableEvent::Kind::reject:
      return "REJECT";
    case TableEvent::Kind::limit_high:
      return "LIMIT_HIGH";
    case TableEvent::Kind::limit_low:
      return "LIMIT_LOW";
    case TableEvent::Kind::estop:
      return "ESTOP";
    case TableEvent::Kind::watchdog:
      return "WATCHDOG";
    case TableEvent::Kind::link_down:
      return "LINK_DOWN";
    case TableEvent::Kind::link_up:
      return "LINK_UP";
    case TableEvent::Kind::safety_stop:
      return "SAFETY_STOP";
    case TableEvent::Kind::driver_error:
      return "DRIVER_ERROR";
  }
  return "UNKNOWN";
}

inline std::string describe(const TableEvent& e) {
  std::string s(to_string(e.kind));
  if (e.axis != 0) s += " axis " + std::to_string(e.axis);
  if (e.kind == TableEvent::Kind::fault) s += " " + std::string(tt::to_string(e.fault));
  if (e.kind == TableEvent::Kind::reject) s += " " + std::string(tt::to_string(e.reject));
  if (e.kind == TableEvent::Kind::link_down && e.unsafe) s += " unsafe (table was moving)";
  if (e.kind == TableEvent::Kind::safety_stop)
    s += e.confirmed ? " stop confirmed" : (e.estop_sent ? " e-stop sent" : " NOT CONFIRMED");
  if (e.error) s += " (" + e.error.message() + ")";
  if (!e.detail.empty()) s += ": " + e.detail;
  return s;
}

inline bool confirms(const MotionTicket& t, const AxisState& now) noexcept {
  using Goal = MotionTicket::Goal;
  // Counters wrap (u32): "after" is a positive difference in two's complement.
  if (static_cast<std::int32_t>(now.raw.sample_counter - t.counter) <= 0) return false;
  if (now.faulted()) return false;
  const auto near = [](double a, double b, double tol) {
    // The demand went out as float32; a table holding it exactly compares equal at tol 0.
    return std::abs(a - b) <= 2.0 * tol + 1e-6 * std::max(1.0, std::abs(b));
  };
  switch (t.goal) {
    case Goal::at_rate:
      return now.at_rate() && now.mode() == tt::Mode::rate &&
             near(now.rate().value, t.rate_dps, t.at_rate_tol_dps);
    case Goal::in_position: {
      if (!now.in_position()) return false;
      double d = now.total_angle().value - t.target_deg;
      if (t.target_on_circle) {
        d = std::fmod(d, 360.0);
        if (d > 180.0) d -= 360.0;
        if (d < -180.0) d += 360.0;
      }
      return near(d, 0.0, t.in_position_tol_deg);
    }
    case Goal::running:
      return now.mode() == t.mode && now.moving();
    case Goal::at_rest:
      return !now.moving();
  }
  return false;
}

inline std::string describe(const MotionTicket& t) {
  using Goal = MotionTicket::Goal;
  const auto num = [](double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%g", v);
    return std::string(b);
  };
  switch (t.goal) {
    case Goal::at_rate:
      return "AT_RATE " + num(t.rate_dps) + " deg/s";
    case Goal::in_position:
      return "IN_POSITION " + num(t.target_deg) + " deg";
    case Goal::running:
      return std::string(tt::to_string(t.mode)) + " running";
    case Goal::at_rest:
      return "at rest";
  }
  return "?";
}

inline std::string_view to_string(Turntable::State s) noexcept {
  switch (s) {
    case Turntable::State::unconfigured:
      return "unconfigured";
    case Turntable::State::inactive:
      return "inactive";
    case Turntable::State::active:
      return "active";
  }
  return "unknown";
}

}  // namespace fogrig::drivers
