#include "fogrig/protocols/modbus_adu.hpp"

#include "fogrig/protocols/crc.hpp"

namespace fogrig::protocols::modbus {
namespace {

void put16(Bytes& b, std::uint16_t v) {
  b.push_back(static_cast<std::uint8_t>(v >> 8));
  b.push_back(static_cast<std::uint8_t>(v & 0xFF));
}
std::uint16_t get16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>((std::uint16_t{p[0]} << 8) | p[1]);
}

}  // namespace

Bytes read_registers_pdu(Function fc, std::uint16_t address, std::uint16_t count) {
  Bytes b{static_cast<std::uint8_t>(fc)};
  put16(b, address);
  put16(b, count);
  return b;
}

Bytes write_single_pdu(std::uint16_t address, std::uint16_t value) {
  Bytes b{static_cast<std::uint8_t>(Function::write_single_register)};
  put16(b, address);
  put16(b, value);
  return b;
}

Bytes write_multiple_pdu(std::uint16_t address, std::span<const std::uint16_t> values) {
  Bytes b{static_cast<std::uint8_t>(Function::write_multiple_registers)};
  put16(b, address);
  put16(b, static_cast<std::uint16_t>(values.size()));
  b.push_back(static_cast<std::uint8_t>(values.size() * 2));
  for (const auto v : values) put16(b, v);
  return b;
}

Bytes write_pdu(const turntable::RegisterWrite& w, bool single_as_fc06) {
  if (single_as_fc06 && w.values.size() == 1) return write_single_pdu(w.address, w.values[0]);
  return write_multiple_pdu(w.address, w.values);
}

Bytes rtu_adu(std::uint8_t slave, std::span<const std::uint8_t> pdu) {
  Bytes b;
  b.reserve(1 + pdu.size() + 2);
  b.push_back(slave);
  b.insert(b.end(), pdu.begin(), pdu.end());
  const std::uint16_t crc = crc16_modbus(b);
  b.push_back(static_cast<std::uint8_t>(crc & 0xFF));  // low byte first on the line
  b.push_back(static_cast<std::uint8_t>(crc >> 8));
  return b;
}

Bytes tcp_adu(std::uint16_t transaction_id, std::uint8_t unit, std::span<const std::uint8_t> pdu) {
  Bytes b;
  put16(b, transaction_id);
  put16(b, 0);  // protocol id: Modbus
  put16(b, static_cast<std::uint16_t>(pdu.size() + 1));
  b.push_back(unit);
  b.insert(b.end(), pdu.begin(), pdu.end());
  return b;
}

std::optional<Bytes> rtu_pdu(std::span<const std::uint8_t> adu, std::uint8_t* slave) {
  if (adu.size() < 4) return std::nullopt;
  const std::uint16_t crc = crc16_modbus(adu.first(adu.size() - 2));
  if ((crc & 0xFF) != adu[adu.size() - 2] || (crc >> 8) != adu[adu.size() - 1]) return std::nullopt;
  if (slave) *slave = adu[0];
  return Bytes(adu.begin() + 1, adu.end() - 2);
}

std::optional<Bytes> tcp_pdu(std::span<const std::uint8_t> adu, std::uint16_t* transaction_id,
                             std::uint8_t* unit) {
  if (adu.size() < 8) return std::nullopt;
  if (get16(&adu[2]) != 0) return std::nullopt;
  const std::uint16_t len = get16(&adu[4]);
  if (len < 2 || adu.size() != 6u + len) return std::nullopt;
  if (transaction_id) *transaction_id = get16(&adu[0]);
  if (unit) *unit = adu[6];
  return Bytes(adu.begin() + 7, adu.end());
}

std::optional<Response> parse_response(std::span<const std::uint8_t> pdu) {
  if (pdu.empty()) return std::nullopt;
  Response r;
  r.function = pdu[0];
  if (r.function & 0x80) {
    if (pdu.size() != 2) return std::nullopt;
    r.exception = static_cast<Exception>(pdu[1]);
    return r;
  }
  switch (static_cast<Function>(r.function)) {
    case Function::read_holding_registers:
    case Function::read_input_registers: {
      if (pdu.size() < 2 || pdu[1] % 2 != 0 || pdu.size() != 2u + pdu[1]) return std::nullopt;
      for (std::size_t i = 0; i < pdu[1]; i += 2) r.registers.push_back(get16(&pdu[2 + i]));
      return r;
    }
    case Function::write_single_register:
    case Function::write_multiple_registers:
      if (pdu.size() != 5) return std::nullopt;
      r.address = get16(&pdu[1]);
      r.value_or_count = get16(&pdu[3]);
      return r;
  }
  return std::nullopt;
}

std::variant<Request, Exception> parse_request(std::span<const std::uint8_t> pdu) {
  if (pdu.empty()) return Exception::illegal_function;
  Request r;
  switch (pdu[0]) {
    case static_cast<std::uint8_t>(Function::read_holding_registers):
    case static_cast<std::uint8_t>(Function::read_input_registers):
      if (pdu.size() != 5) return Exception::illegal_data_value;
      r.function = static_cast<Function>(pdu[0]);
      r.address = get16(&pdu[1]);
      r.count = get16(&pdu[3]);
      if (r.count < 1 || r.count > kMaxReadRegisters) return Exception::illegal_data_value;
      return r;
    case static_cast<std::uint8_t>(Function::write_single_register):
      if (pdu.size() != 5) return Exception::illegal_data_value;
      r.function = Function::write_single_register;
      r.address = get16(&pdu[1]);
      r.count = 1;
      r.values.push_back(get16(&pdu[3]));
      return r;
    case static_cast<std::uint8_t>(Function::write_multiple_registers): {
      if (pdu.size() < 6) return Exception::illegal_data_value;
      r.function = Function::write_multiple_registers;
      r.address = get16(&pdu[1]);
      r.count = get16(&pdu[3]);
      const std::size_t byte_count = pdu[5];
      if (r.count < 1 || r.count > kMaxWriteRegisters || byte_count != 2u * r.count ||
          pdu.size() != 6 + byte_count)
        return Exception::illegal_data_value;
      for (std::size_t i = 0; i < byte_count; i += 2) r.values.push_back(get16(&pdu[6 + i]));
      return r;
    }
    default:
      return Exception::illegal_function;
  }
}

Bytes read_response_pdu(Function fc, std::span<const std::uint16_t> registers) {
  Bytes b{static_cast<std::uint8_t>(fc), static_cast<std::uint8_t>(registers.size() * 2)};
  for (const auto v : registers) put16(b, v);
  return b;
}

Bytes write_single_response_pdu(std::uint16_t address, std::uint16_t value) {
  return write_single_pdu(address, value);  // FC06 answers with an echo of the request
}

Bytes write_multiple_response_pdu(std::uint16_t address, std::uint16_t count) {
  Bytes b{static_cast<std::uint8_t>(Function::write_multiple_registers)};
  put16(b, address);
  put16(b, count);
  return b;
}

Bytes exception_pdu(std::uint8_t function, std::uint8_t code) {
  return Bytes{static_cast<std::uint8_t>(function | 0x80), code};
}

}  // namespace fogrig::protocols::modbus
