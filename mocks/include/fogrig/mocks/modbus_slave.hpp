#pragma once
/// The table's Modbus slave, independent of the transport: validates a request PDU against the
/// register map (docs/protocols.md §2: exception 01 for another function, 02 for an address outside
/// the map or a write to a read-only/unknown register, 03 for a bad quantity or a write that
/// splits a 32-bit value), executes it on the bench, and applies the link faults. The TCP server
/// (libmodbus) and the RTU server (own framing on the pty) both call process(). Thread-safe.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "fogrig/mocks/bench.hpp"
#include "fogrig/mocks/described_front.hpp"
#include "fogrig/mocks/sim_clock.hpp"
#include "fogrig/protocols/described_table.hpp"
#include "fogrig/protocols/modbus_adu.hpp"

namespace fogrig::mocks {

/// Counters of both Modbus links (the STATS line's mb_* part).
struct ModbusStats {
  std::atomic<std::uint64_t> requests{0};     ///< requests addressed to us
  std::atomic<std::uint64_t> replies{0};      ///< replies sent
  std::atomic<std::uint64_t> dropped{0};      ///< replies withheld by the drop faults
  std::atomic<std::uint64_t> delayed{0};      ///< replies sent late by the delay fault
  std::atomic<std::uint64_t> exceptions{0};   ///< exception replies the map called for
  std::atomic<std::uint64_t> injected{0};     ///< exception replies injected by the fault
  std::atomic<std::uint64_t> crc_errors{0};   ///< RTU frames with a bad CRC (ignored)
  std::atomic<std::uint64_t> connections{0};  ///< TCP connections accepted
  std::atomic<std::uint64_t> refused{0};      ///< TCP connections over the limit
  std::atomic<std::uint64_t> disconnects{0};  ///< TCP connections closed by the fault
  std::atomic<std::uint64_t> framing_errors{0};  ///< TCP: bad MBAP header or length (dropped)
  std::atomic<std::uint64_t> idle_closed{0};     ///< TCP connections closed after the idle time
  [[nodiscard]] std::string text() const;
};

/// Reply faults: delay, drops, injected exceptions. Thread-safe.
class ModbusFaults {
 public:
  struct Plan {
    std::uint8_t exception = 0;  ///< answer with this code instead of executing (0 = no)
    bool drop = false;           ///< execute, but send no reply
    std::chrono::milliseconds delay{0};
  };
  /// The plan for the next request; consumes the one-shot counts.
  Plan next();
  void set_reply_delay(std::chrono::milliseconds d);
  void set_drop_replies(std::uint64_t n);
  void set_drop_every(std::uint64_t n);
  void set_exception(std::uint8_t code, std::uint64_t count);  ///< count 0 = until cleared

 private:
  std::mutex mu_;
  std::chrono::milliseconds delay_{0};
  std::uint64_t drop_next_ = 0;
  std::uint64_t drop_every_ = 0;
  std::uint64_t reply_counter_ = 0;
  std::uint8_t exception_ = 0;
  std::uint64_t exception_left_ = 0;
  bool exception_unlimited_ = false;
};

class ModbusSlave {
 public:
  ModbusSlave(Bench& bench, const SimClock& clock, ModbusFaults& faults, ModbusStats& stats);

  struct Result {
    std::optional<protocols::modbus::Request> request;  ///< set when executed
    std::uint8_t function = 0;                          ///< function code of the request
    std::uint8_t exception = 0;                         ///< exception code to answer (0 = none)
    std::vector<std::uint16_t> registers;               ///< FC03/FC04 data (FC01/02: bits)
    /// Set when executed by a described front end (`--table-device`): the request as it decoded it.
    std::optional<protocols::desc::ServerRequest> described;
    bool send = true;
    std::chrono::milliseconds delay{0};
  };
  /// Handles one request PDU arriving at wall time `now`.
  Result process(std::span<const std::uint8_t> pdu, SimClock::WallTime now);
  /// The response PDU of a result (exception or normal).
  [[nodiscard]] static protocols::modbus::Bytes response_pdu(const Result& r);
  /// The map's address rules for a decoded request; nullopt when it may be executed.
  [[nodiscard]] static std::optional<protocols::modbus::Exception> check(
      const protocols::modbus::Request& r);

  [[nodiscard]] ModbusStats& stats() noexcept { return stats_; }

  /// Serves a table map description instead of map v1 (`fogrig-mock --table-device`): its
  /// addresses, areas and unit id. Before the servers start. The bench must outlive it.
  void serve_description(std::shared_ptr<const devices::TableMap> map);
  /// The unit id (slave address) this table answers to.
  [[nodiscard]] int unit_id() const noexcept;
  /// Whether the bit functions (FC01/02/05/15) are served (a described map with coils or
  /// discrete inputs): the servers then frame them too.
  [[nodiscard]] bool bit_functions() const noexcept { return front_ != nullptr; }

 private:
  std::unique_ptr<DescribedFront> front_;
  Bench& bench_;
  const SimClock& clock_;
  ModbusFaults& faults_;
  ModbusStats& stats_;
};

}  // namespace fogrig::mocks
