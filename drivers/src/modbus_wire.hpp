#pragma once
// The worker-thread half of ModbusTurntable: one libmodbus context and the transactions of the
// register map v1 (docs/protocols.md §2), all blocking. Used from exactly one thread at a time (the
// driver's worker); nothing here touches Asio. Private to drivers/src.
#include <array>
#include <chrono>
#include <cstdint>
#include <optional>
#include <system_error>
#include <vector>

#include "fogrig/drivers/endpoints.hpp"
#include "fogrig/drivers/turntable.hpp"
#include "fogrig/protocols/turntable_codec.hpp"

struct _modbus;  // libmodbus's modbus_t, kept out of the header

namespace fogrig::drivers {

/// State read at (re)connect: the control words (so level bits such as ENABLE and REQUEST_REMOTE
/// are kept as the table has them), every axis's holding block (user limits), the telemetry.
struct Snapshot {
  std::error_code ec;
  std::uint16_t sys_control = 0;
  std::array<tt::AxisHolding, tt::kAxisCount> holding{};
  TableTelemetry telemetry;
};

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
  /// just before, then writes `write`, pulses GO and reads the verdict back.
  CommandResult go(int axis, const tt::AxisHolding& demand, const tt::RegisterWrite& write);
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
  std::error_code ensure_open() const;
  template <class F>
  std::error_code call(F&& f, int attempts);
  std::error_code read_input(std::uint16_t addr, int count, std::uint16_t* out);
  std::error_code read_holding(std::uint16_t addr, int count, std::uint16_t* out);
  std::error_code write(const tt::RegisterWrite& w, int attempts);
  std::error_code read_axis(int axis, AxisState& out);
  std::error_code read_system(tt::SystemStatus& out);
  std::error_code read_all(TableTelemetry& out);
  std::error_code read_holding_block(int axis, tt::AxisHolding& out);
  /// Reads `axis` after a command until its SAMPLE_COUNTER shows a controller update that began
  /// after the command's last write (bounded by confirm_reads).
  /// `first` (optional) gets the counter of the first read: any later one is newer than the write.
  std::error_code read_back(int axis, AxisState& out, std::uint32_t* first = nullptr);
  /// Raises `bits` on top of `base` at `address` and releases them after the read-back. The
  /// register is read first: a bit already high (left so by another client, or by a release
  /// that never arrived) is lowered before, so the table always sees a rising edge.
  std::error_code pulse(std::uint16_t address, std::uint16_t base, std::uint16_t bits, int attempts,
                        int read_axis_no, CommandResult& r, std::uint32_t* first = nullptr);
  MotionTicket ticket_base(int axis, MotionTicket::Goal goal, tt::Mode mode) const;
  [[nodiscard]] int read_attempts() const noexcept { return 1 + opt_.read_retries; }
  /// Writes the next HEARTBEAT value (one attempt).
  std::error_code write_heartbeat(int attempts);
  /// Before any request: a heartbeat when a quarter of the table's watchdog has passed since the
  /// last one, so a slow link (every reply late, but within the timeout) or a long command
  /// sequence never lets the watchdog trip between two polls.
  void keep_alive();

  TurntableEndpoint ep_;
  TurntableOptions opt_;
  _modbus* ctx_ = nullptr;
  // Level bits of the control words as last written; pulses (GO, STOP...) are raised on top and
  // released, so a command never clears ENABLE or REQUEST_REMOTE by accident.
  std::uint16_t sys_control_ = 0;
  std::array<std::uint16_t, tt::kAxisCount> axis_control_{};
  std::array<tt::AxisHolding, tt::kAxisCount> holding_{};  // user limits as the table holds them
  // The absolute target of the last position command sent on each axis (a relative step adds to
  // it while the axis holds it, as the controller does); cleared by any other command.
  std::array<std::optional<double>, tt::kAxisCount> last_target_{};
  std::uint64_t serial_ = 0;  // accepted commands, for MotionTicket::serial
  std::chrono::milliseconds keepalive_{0};                 // watchdog / 4; 0: the watchdog is off
  std::chrono::steady_clock::time_point last_heartbeat_{};
  std::uint16_t heartbeat_ = 0;
  bool in_keepalive_ = false;
};

}  // namespace fogrig::drivers
