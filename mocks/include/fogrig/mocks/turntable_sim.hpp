#pragma once
/// The simulated three-axis rate table: register map v1 (docs/protocols.md §2) with the controller's
/// semantics, and per-axis physics. Pure and single-threaded: time advances only through step()
/// (simulated time, fixed dt = 1 / update_hz); the watchdog alone uses the wall-clock time the
/// caller passes in, because a client heartbeats in real time whatever the simulation speed.
///
///   Modbus write ──> write_holding() ──> edges (ENABLE, GO, STOP, HOME, FAULT_RESET, SYS_CONTROL)
///                                          │ accepted demand (check_demand) / REJECT_CODE
///   step() ── integrate interval ── supervise (e-stop, faults, watchdog, limits)
///             ── trajectory (rate ramp, trapezoidal move, sine, profile) ── rate loop:
///             lag + accel limit ── status (AT_RATE / IN_POSITION windows, MOVING)
///
/// Within an update interval the acceleration is constant, so angle and rate are exact
/// polynomials; kinematics() evaluates them anywhere in the interval (the FOG samples there).
/// The true motion adds a once-per-revolution rate ripple: rate * (1 + e sin(angle + phase)),
/// integrated in closed form. Registers read between updates show the last update, as on a
/// sampled controller (SAMPLE_COUNTER counts the updates).
#include <array>
#include <chrono>
#include <cstdint>
#include <span>

#include "fogrig/mocks/config.hpp"
#include "fogrig/protocols/turntable_codec.hpp"

namespace fogrig::mocks {

class TurntableSim {
 public:
  using WallTime = std::chrono::steady_clock::time_point;

  /// `wall_start` arms nothing by itself; it is the wall time of simulated time 0.
  TurntableSim(const TableConfig& cfg, WallTime wall_start);

  [[nodiscard]] double dt_s() const noexcept { return dt_; }
  [[nodiscard]] std::uint64_t steps() const noexcept { return steps_; }
  /// Simulated time of the last update [s].
  [[nodiscard]] double time_s() const noexcept { return static_cast<double>(steps_) * dt_; }

  /// Ends the current interval and runs one controller update at time_s() + dt_s().
  void step(WallTime wall_now);

  /// True (ripple included) unwrapped angle [deg] and rate [deg/s] of `axis` (1..3) at
  /// time_s() + tau_s, 0 <= tau_s <= dt_s().
  struct Kinematics {
    double angle_deg = 0.0;
    double rate_dps = 0.0;
  };
  [[nodiscard]] Kinematics kinematics(int axis, double tau_s) const noexcept;
  /// Increment of the true angle [deg] between time_s() + tau_a and time_s() + tau_b.
  [[nodiscard]] double angle_increment_deg(int axis, double tau_a, double tau_b) const noexcept;

  // ---- registers (addresses already validated against the map by the caller) ----
  [[nodiscard]] std::uint16_t holding(std::uint16_t address) const noexcept;
  /// Whether the controller takes this write: the settings registers, which no GO checks, must
  /// hold values it can use (LIMIT_RATE and LIMIT_ACCEL finite and >= 0, 0 = the factory
  /// limit; AT_RATE_TOL finite and >= 0; IN_POS_TOL >= 0; LIMIT_FLAGS only its defined bit).
  /// A refused write is answered with exception 03 and stores nothing (docs/mock.md). The
  /// demands are checked at GO instead (REJECT_CODE), as docs/protocols.md §2 says.
  [[nodiscard]] bool accepts_write(std::uint16_t address,
                                   std::span<const std::uint16_t> values) const;
  /// Stores the values and applies their effects (edges, heartbeat, watchdog arming).
  void write_holding(std::uint16_t address, std::span<const std::uint16_t> values, WallTime now);
  /// Input registers [address, address + out.size()), from the state of the last update.
  void read_input(std::uint16_t address, std::span<std::uint16_t> out) const;
  [[nodiscard]] protocols::turntable::AxisTelemetry telemetry(int axis) const;
  [[nodiscard]] protocols::turntable::SystemStatus system_status() const;

  // ---- fault injection (causes; the controller reacts at the next update) ----
  void set_drive_fault(int axis, bool on);
  void set_overspeed_fault(int axis, bool on);
  void set_hw_estop(bool open) noexcept { hw_estop_ = open; }
  void set_guard_open(bool open) noexcept { guard_open_ = open; }
  void set_local(bool local) noexcept { local_ = local; }

  [[nodiscard]] bool remote() const noexcept { return remote_; }
  [[nodiscard]] const TableConfig& config() const noexcept { return cfg_; }

 private:
  enum class Motion : std::uint8_t { idle, rate, move, sine, profile, stop, emergency };
  struct Axis {
    AxisConfig cfg;
    double theta = 0.0;  // servo angle, unwrapped, without ripple [deg]
    double omega = 0.0;  // [deg/s]
    double accel = 0.0;  // planned for the current interval [deg/s^2]
    double ref_theta = 0.0;
    double ref_omega = 0.0;
    double ref_alpha = 0.0;
    Motion motion = Motion::idle;
    protocols::turntable::Mode mode_actual = protocols::turntable::Mode::off;
    double demand_rate = 0.0;  // rate modes: set-point; moves: slew
    double demand_accel = 0.0;
    double target = 0.0;  // moves: servo target
    bool move_done = false;
    bool homing = false;
    double sine_center = 0.0, sine_amp = 0.0, sine_w = 0.0, sine_phase = 0.0;
    double sine_t0 = 0.0, sine_end = 0.0, sine_ramp = 0.0;
    std::size_t prof_index = 0;
    double prof_seg_start = 0.0;
    bool enabled = false;
    protocols::turntable::FaultCode fault = protocols::turntable::FaultCode::none;
    protocols::turntable::RejectCode reject = protocols::turntable::RejectCode::ok;
    bool rejected = false;
    bool homed = true;
    bool at_rate = false, in_position = false;
    double window_since = -1.0;
    bool rate_limited = false, accel_limited = false;
    bool limit_high = false, limit_low = false;
    bool drive_cause = false, overspeed_cause = false;
    std::uint16_t control_prev = 0;
    double ripple = 0.0;        // e = ppm * 1e-6
    double ripple_phase = 0.0;  // [rad]
  };

  [[nodiscard]] Axis& ax(int axis) { return axes_[static_cast<std::size_t>(axis - 1)]; }
  [[nodiscard]] const Axis& ax(int axis) const { return axes_[static_cast<std::size_t>(axis - 1)]; }
  // Decoded holding block and effective limits, refreshed on every write.
  [[nodiscard]] const protocols::turntable::AxisHolding& holding_block(int axis) const {
    return blocks_[static_cast<std::size_t>(axis - 1)];
  }
  [[nodiscard]] const protocols::turntable::DemandLimits& limits(int axis) const {
    return limits_[static_cast<std::size_t>(axis - 1)];
  }
  void refresh_block(int axis);
  [[nodiscard]] bool moving(const Axis& a) const noexcept;
  [[nodiscard]] bool estop_active() const noexcept { return sw_estop_ || hw_estop_; }
  [[nodiscard]] double true_angle(const Axis& a, double servo_deg) const noexcept;

  void on_axis_control(int axis, std::uint16_t value, WallTime now);
  void on_sys_control(std::uint16_t old_value, WallTime now);  // the new value is stored
  void go(int axis, bool home_request);
  void reject(int axis, protocols::turntable::RejectCode code);
  void accept_reject_clear(Axis& a);
  void trip(Axis& a, protocols::turntable::FaultCode code, bool emergency);
  void reset_fault(int axis, WallTime now);
  void controlled_stop(Axis& a);
  void supervise(int axis);
  double trajectory(int axis);  // returns the rate command
  void update_status(int axis);

  TableConfig cfg_;
  double dt_;
  std::uint64_t steps_ = 0;
  std::array<Axis, 3> axes_{};
  std::array<std::uint16_t, protocols::turntable::hold::kGlobalCount> global_hold_{};
  std::array<std::array<std::uint16_t, protocols::turntable::hold::kAxisCount>, 3> axis_hold_{};
  std::array<protocols::turntable::AxisHolding, 3> blocks_{};
  std::array<protocols::turntable::DemandLimits, 3> limits_{};
  bool remote_ = false;
  bool local_ = false;
  bool sw_estop_ = false;
  bool hw_estop_ = false;
  bool guard_open_ = false;
  bool watchdog_tripped_ = false;
  WallTime last_heartbeat_;
};

}  // namespace fogrig::mocks
