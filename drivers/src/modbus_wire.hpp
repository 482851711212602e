#pragma once
// The worker-thread half of ModbusTurntable: one libmodbus context and the transactions of a
// table map description (docs/devices.md, "Table maps"; fogrig-v1 is docs/protocols.md §2),
// encoded and decoded by protocols::desc::TableCodec, all blocking. Used from exactly one thread
// at a time (the driver's worker); nothing here touches Asio. Private to drivers/src.
#include <array>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <system_error>
#include <utility>
#include <vector>

#include "fogrig/devices/readings.hpp"
#include "fogrig/devices/table_map.hpp"
#include "fogrig/protocols/described_table.hpp"

#include "fogrig/drivers/endpoints.hpp"
#include "fogrig/drivers/turntable.hpp"
#include "fogrig/protocols/turntable_codec.hpp"

struct _modbus;  // libmodbus's modbus_t, kept out of the header

namespace fogrig::drivers {

/// State read at (re)connect: the blocks read at connect (the control words, so level bits such
/// as ENABLE and REQUEST_REMOTE are kept as the table has them; user limits), the telemetry.
struct Snapshot {
  std::error_code ec;
  TableTelemetry telemetry;
};

/// The loaded map the driver runs on: `options.map`, or the shipped fogrig-v1 (with the
/// options' word order for its 32-bit values).
[[nodiscard]] std::shared_ptr<const devices::TableMap> effective_map(const TurntableOptions& o);

struct PollResult {
  std::error_code ec;
  TableTelemetry telemetry;
};

/// Outcome of one command transaction.
struct CommandResult {
  std::error_code ec;
  bool sent = false;               ///< at least one write reached the wire
  bool may_move = false;           ///< a write that can start motion was sent
  std::optional<AxisState> after;  ///< the axis as read back after the command
  std::optional<tt::SystemStatus> system_after;
  /// Motion commands: the ticket of each axis the command was for (set when it was accepted),
  /// and which axes' tickets it replaces (a failed command leaves none).
  std::array<std::optional<MotionTicket>, tt::kAxisCount> tickets{};
  std::array<bool, tt::kAxisCount> ticket_touched{};
};

struct SafetyResult {
  std::error_code ec;       ///< why the stop could not be confirmed (empty when confirmed)
  bool confirmed = false;   ///< STOP_ALL acknowledged and the table read back afterwards
  bool estop_sent = false;  ///< the stop was not confirmed; SYS_CONTROL ESTOP was acknowledged
  std::optional<TableTelemetry> telemetry;
};

class Wire {
 public:
  Wire(TurntableEndpoint endpoint, TurntableOptions options);
  ~Wire();
  Wire(const Wire&) = delete;
  Wire& operator=(const Wire&) = delete;

  /// Opens the link (closing a previous one) and reads the actual state before anything else.
  Snapshot connect_and_read();
  void close() noexcept;
  [[nodiscard]] bool is_open() const noexcept { return ctx_ != nullptr; }

  /// Optional HEARTBEAT write, then SYS_STATUS and one FC04 per axis.
  PollResult poll(std::optional<std::uint16_t> heartbeat);

  CommandResult enable(int axis, bool on);
  /// Checks `demand` (MODE and demands) against the axis's effective limits and the position read
  /// just before, then writes command `kind` with `args` (the description's registers), gives
  /// its GO (an edge, or a level raised) and reads the verdict back.
  CommandResult go(int axis, const tt::AxisHolding& demand, devices::CommandKind kind,
                   const protocols::desc::Arguments& args);
  /// STOP on the axis; the ticket waits for the axis at rest.
  CommandResult stop(int axis);
  /// SYS_CONTROL: raises REQUEST_REMOTE and checks SYS_STATUS shows REMOTE.
  CommandResult request_remote();
  /// SYS_CONTROL STOP_ALL; with `tickets`, every axis is read afterwards for its ticket (at
  /// rest). The safety stop goes without them.
  CommandResult stop_all(bool tickets = false);
  CommandResult estop();
  /// SYS_CONTROL FAULT_RESET and every axis's FAULT_RESET, pulsed.
  CommandResult fault_reset();
  CommandResult set_limits(int axis, const tt::AxisLimits& limits);
  CommandResult set_tolerances(int axis, const tt::AxisTolerances& tol);
  CommandResult set_watchdog(std::uint16_t watchdog_ms);
  /// Controlled stop of all axes, confirmed by reading the table back; a software e-stop if not.
  SafetyResult safety_stop();

 private:
  using Area = devices::Area;
  std::error_code ensure_open() const;
  template <class F>
  std::error_code call(F&& f, int attempts);
  /// One read request of any area (registers, or 0/1 per bit).
  std::error_code read(const protocols::desc::Read& r, std::vector<std::uint16_t>& out,
                       int attempts);
  std::error_code write(const protocols::desc::Write& w, int attempts);
  std::error_code read_blocks(const std::vector<protocols::desc::BlockRead>& blocks);
  std::error_code read_axis(int axis, AxisState& out);
  std::error_code read_system(tt::SystemStatus& out);
  std::error_code read_all(TableTelemetry& out);
  /// Re-reads the blocks of `axis` read at connect (its settings) and refreshes settings_.
  std::error_code read_settings(int axis);
  /// The reading as the rig's telemetry types.
  [[nodiscard]] AxisState axis_state(int axis);
  [[nodiscard]] tt::SystemStatus system_state() const;
  void refresh_settings(int axis);
  /// Reads `axis` after a command until its counter shows a controller update that began
  /// after the command's last write (bounded by confirm_reads).
  /// `first` (optional) gets the counter of the first read: any later one is newer than the write.
  std::error_code read_back(int axis, AxisState& out, std::uint32_t* first = nullptr);
  /// The word the control's register holds with our level bits (0 for a coil).
  [[nodiscard]] std::uint16_t level_word(int control, int axis) const;
  void set_level(int control, int axis, bool on);
  [[nodiscard]] bool level(int control, int axis) const;
  /// Pulses the edge control `control` on top of the level bits kept, and releases it after the
  /// read-back (of `read_axis_no`, or the table's status for 0). The control's register is read
  /// first: a bit already high (left so by another client, or by a release that never arrived)
  /// is lowered before, so the table always sees a rising edge.
  std::error_code pulse(int control, int axis, int attempts, int read_axis_no, CommandResult& r,
                        std::uint32_t* first = nullptr);
  /// Raises (or lowers) a level control and keeps it.
  std::error_code raise(int control, int axis, bool on, int attempts, CommandResult& r);
  /// The writes of a command (the plan's), in order.
  std::error_code send_writes(const protocols::desc::CommandPlan& plan, int attempts,
                              CommandResult& r);
  MotionTicket ticket_base(int axis, MotionTicket::Goal goal, tt::Mode mode) const;
  [[nodiscard]] int read_attempts() const noexcept { return 1 + opt_.read_retries; }
  [[nodiscard]] int confirm_reads() const noexcept;
  /// Writes the next HEARTBEAT value (one attempt).
  std::error_code write_heartbeat(int attempts);
  /// Before any request: a heartbeat when a quarter of the table's watchdog has passed since the
  /// last one, so a slow link (every reply late, but within the timeout) or a long command
  /// sequence never lets the watchdog trip between two polls.
  void keep_alive();
  /// Stops one axis (its stop command: STOP edge, or MODE off and the level GO released).
  std::error_code stop_axis(int axis, CommandResult& r, std::uint32_t* first);
  /// The table's stop of every axis: its stop_all command, or each axis's stop without one.
  std::error_code stop_every_axis(CommandResult& r);
  /// Lowers every motion level GO (a level GO of a motion command, what a stop releases) on
  /// every axis and forgets it in levels_, best-effort: after STOP_ALL, an e-stop or a stop, a
  /// RUN left high would let the next demand written (one FC06 of MODE) move the axis. Written
  /// whatever levels_ says (another client, or an earlier session, may have left it high).
  /// Returns the first error.
  std::error_code release_motion(int attempts, CommandResult& r);

  TurntableEndpoint ep_;
  TurntableOptions opt_;
  std::shared_ptr<const devices::TableMap> map_;
  protocols::desc::TableCodec codec_;
  protocols::desc::PollSchedule schedule_;
  devices::TableReading reading_;  // every block as last read
  _modbus* ctx_ = nullptr;
  // Level controls as last written, by (control register, axis): pulses (GO, STOP...) are
  // raised on top and released, so a command never clears ENABLE or REQUEST_REMOTE by accident.
  std::map<std::pair<int, int>, std::uint16_t> levels_;
  // The level controls that make an axis follow its demands (release_motion()); empty on
  // fogrig-v1 (edge GO), so its traffic is unchanged.
  std::vector<int> motion_levels_;
  // What limits and tolerances the axis holds (from its registers, or as last set when the
  // table has none), in the shape the demand check takes.
  std::array<tt::AxisHolding, tt::kAxisCount> settings_{};
  std::array<bool, tt::kAxisCount> limits_set_{};
  // The counter unwrapped to 32 bits (a 16-bit PLC cycle counter wraps every 65536 updates).
  std::array<std::optional<std::uint64_t>, tt::kAxisCount> counter_raw_{};
  std::array<std::uint32_t, tt::kAxisCount> counter_{};
  // The absolute target of the last position command sent on each axis (a relative step adds to
  // it while the axis holds it, as the controller does); cleared by any other command.
  std::array<std::optional<double>, tt::kAxisCount> last_target_{};
  // The mode last commanded, for a table that does not report its mode.
  std::array<tt::Mode, tt::kAxisCount> last_mode_{};
  std::uint64_t serial_ = 0;  // accepted commands, for MotionTicket::serial
  std::chrono::milliseconds keepalive_{0};                 // watchdog / 4; 0: the watchdog is off
  std::chrono::steady_clock::time_point last_heartbeat_{};
  std::uint16_t heartbeat_ = 0;
  bool in_keepalive_ = false;
};

}  // namespace fogrig::drivers
