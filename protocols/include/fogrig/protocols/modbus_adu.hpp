#pragma once
/// Byte-level Modbus framing (Modbus Application Protocol V1.1b §6; Modbus over serial line
/// V1.02 §2.5.1; Modbus Messaging on TCP/IP V1.0b §3.1.3). The drivers and the mock talk through
/// libmodbus; this codec exists so that tests can check the exact bytes on the wire against
/// docs/protocols.md and speak to either side without libmodbus.
#include <cstdint>
#include <optional>
#include <span>
#include <variant>
#include <vector>

#include "fogrig/protocols/turntable_codec.hpp"

namespace fogrig::protocols::modbus {

enum class Function : std::uint8_t {
  read_holding_registers = 0x03,
  read_input_registers = 0x04,
  write_single_register = 0x06,
  write_multiple_registers = 0x10,
};
enum class Exception : std::uint8_t {
  illegal_function = 0x01,
  illegal_data_address = 0x02,
  illegal_data_value = 0x03,
  server_device_failure = 0x04,
};

inline constexpr std::uint16_t kMaxReadRegisters = 125;   ///< FC03/FC04 quantity limit
inline constexpr std::uint16_t kMaxWriteRegisters = 123;  ///< FC16 quantity limit

using Bytes = std::vector<std::uint8_t>;

/// Request PDUs (function code + data).
[[nodiscard]] Bytes read_registers_pdu(Function fc, std::uint16_t address, std::uint16_t count);
[[nodiscard]] Bytes write_single_pdu(std::uint16_t address, std::uint16_t value);
[[nodiscard]] Bytes write_multiple_pdu(std::uint16_t address, std::span<const std::uint16_t> values);
/// FC16 for a RegisterWrite with several values, FC06 for one (when `single_as_fc06`).
[[nodiscard]] Bytes write_pdu(const turntable::RegisterWrite& w, bool single_as_fc06 = true);

/// RTU ADU: slave address + PDU + CRC-16 (low byte first).
[[nodiscard]] Bytes rtu_adu(std::uint8_t slave, std::span<const std::uint8_t> pdu);
/// TCP ADU: MBAP header (transaction id, protocol 0, length, unit id) + PDU.
[[nodiscard]] Bytes tcp_adu(std::uint16_t transaction_id, std::uint8_t unit, std::span<const std::uint8_t> pdu);
/// Strips and checks an RTU ADU; nullopt if too short or the CRC is wrong. Returns the PDU.
[[nodiscard]] std::optional<Bytes> rtu_pdu(std::span<const std::uint8_t> adu, std::uint8_t* slave = nullptr);
/// Strips and checks an MBAP header; nullopt if malformed. Returns the PDU.
[[nodiscard]] std::optional<Bytes> tcp_pdu(std::span<const std::uint8_t> adu,
                                           std::uint16_t* transaction_id = nullptr,
                                           std::uint8_t* unit = nullptr);

/// A response PDU, decoded.
struct Response {
  std::uint8_t function = 0;
  std::optional<Exception> exception;    ///< set when function has bit 7 set
  std::vector<std::uint16_t> registers;  ///< FC03/FC04 data
  std::uint16_t address = 0;             ///< FC06/FC16 echo
  std::uint16_t value_or_count = 0;      ///< FC06 value / FC16 quantity
};
[[nodiscard]] std::optional<Response> parse_response(std::span<const std::uint8_t> pdu);

// ---- server side (the mock's RTU slave; any server that frames its own ADUs) ---------------

/// A request of one of the four functions of the map, as a server decodes it.
struct Request {
  Function function = Function::read_holding_registers;
  std::uint16_t address = 0;
  std::uint16_t count = 0;             ///< quantity (FC03/FC04/FC16); 1 for FC06
  std::vector<std::uint16_t> values;   ///< FC06: the value; FC16: the data
};
/// Decodes a request PDU (Modbus Application Protocol V1.1b §6.3, 6.4, 6.6, 6.12): another
/// function code gives illegal_function; a bad length, quantity (0, or above 125 to read /
/// 123 to write) or byte count gives illegal_data_value. Addresses are the server's to check.
[[nodiscard]] std::variant<Request, Exception> parse_request(std::span<const std::uint8_t> pdu);
/// Response PDUs: FC03/FC04 data, FC06 echo, FC16 address + quantity, exception (function|0x80).
[[nodiscard]] Bytes read_response_pdu(Function fc, std::span<const std::uint16_t> registers);
[[nodiscard]] Bytes write_single_response_pdu(std::uint16_t address, std::uint16_t value);
[[nodiscard]] Bytes write_multiple_response_pdu(std::uint16_t address, std::uint16_t count);
/// `code` is usually an Exception; any byte is sent as is (fault injection uses 06 "busy").
[[nodiscard]] Bytes exception_pdu(std::uint8_t function, std::uint8_t code);

}  // namespace fogrig::protocols::modbus
