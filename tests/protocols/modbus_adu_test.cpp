#include "fogrig/protocols/modbus_adu.hpp"

#include <gtest/gtest.h>

namespace mb = fogrig::protocols::modbus;
using Bytes = std::vector<std::uint8_t>;

TEST(ModbusAdu, RtuRoundTripAndCrcCheck) {
  const Bytes pdu{0x04, 0x01, 0x00, 0x00, 0x1A};
  const auto adu = mb::rtu_adu(1, pdu);
  std::uint8_t slave = 0;
  const auto back = mb::rtu_pdu(adu, &slave);
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(*back, pdu);
  EXPECT_EQ(slave, 1);
  auto bad = adu;
  bad[2] ^= 1;
  EXPECT_FALSE(mb::rtu_pdu(bad).has_value());
  EXPECT_FALSE(mb::rtu_pdu(Bytes{1, 2}).has_value());
}

TEST(ModbusAdu, TcpRoundTrip) {
  const Bytes pdu{0x06, 0x00, 0x02, 0x00, 0x07};
  const auto adu = mb::tcp_adu(0x1234, 1, pdu);
  EXPECT_EQ(adu, (Bytes{0x12, 0x34, 0, 0, 0, 6, 1, 0x06, 0x00, 0x02, 0x00, 0x07}));
  std::uint16_t tid = 0;
  std::uint8_t unit = 0;
  EXPECT_EQ(*mb::tcp_pdu(adu, &tid, &unit), pdu);
  EXPECT_EQ(tid, 0x1234);
  EXPECT_EQ(unit, 1);
  auto bad = adu;
  bad[5] = 9;  // length mismatch
  EXPECT_FALSE(mb::tcp_pdu(bad).has_value());
}

TEST(ModbusAdu, ParsesResponses) {
  const auto read = mb::parse_response(Bytes{0x04, 0x04, 0x41, 0x20, 0x00, 0x00});
  ASSERT_TRUE(read.has_value());
  EXPECT_EQ(read->registers, (std::vector<std::uint16_t>{0x4120, 0x0000}));
  const auto ex = mb::parse_response(Bytes{0x90, 0x02});
  ASSERT_TRUE(ex.has_value());
  EXPECT_EQ(ex->exception, mb::Exception::illegal_data_address);
  const auto wr = mb::parse_response(Bytes{0x10, 0x01, 0x01, 0x00, 0x05});
  ASSERT_TRUE(wr.has_value());
  EXPECT_EQ(wr->address, 0x0101);
  EXPECT_EQ(wr->value_or_count, 5);
  EXPECT_FALSE(mb::parse_response(Bytes{0x04, 0x03, 0x00}).has_value());
  EXPECT_FALSE(mb::parse_response(Bytes{}).has_value());
}

TEST(ModbusAdu, WriteMultiplePdu) {
  const std::vector<std::uint16_t> v{0x0003, 0x4120};
  EXPECT_EQ(mb::write_multiple_pdu(0x0101, v), (Bytes{0x10, 0x01, 0x01, 0x00, 0x02, 0x04, 0x00, 0x03, 0x41, 0x20}));
}

TEST(ModbusAdu, ServerParsesRequestsAndRefusesBadOnes) {
  // docs/protocols.md §2: axis 1 MODE=RATE and DEMAND_RATE=10.0 (FC16, 5 registers from 0x0101).
  const Bytes fc16{0x10, 0x01, 0x01, 0x00, 0x05, 0x0A, 0x00, 0x03, 0x00, 0x00,
                   0x00, 0x00, 0x41, 0x20, 0x00, 0x00};
  const auto w = mb::parse_request(fc16);
  ASSERT_TRUE(std::holds_alternative<mb::Request>(w));
  const auto& req = std::get<mb::Request>(w);
  EXPECT_EQ(req.function, mb::Function::write_multiple_registers);
  EXPECT_EQ(req.address, 0x0101);
  EXPECT_EQ(req.count, 5);
  EXPECT_EQ(req.values, (std::vector<std::uint16_t>{3, 0, 0, 0x4120, 0}));
  const auto rd =
      mb::parse_request(mb::read_registers_pdu(mb::Function::read_input_registers, 0x0100, 26));
  ASSERT_TRUE(std::holds_alternative<mb::Request>(rd));
  EXPECT_EQ(std::get<mb::Request>(rd).count, 26);
  const auto one = mb::parse_request(mb::write_single_pdu(0x0002, 7));
  ASSERT_TRUE(std::holds_alternative<mb::Request>(one));
  EXPECT_EQ(std::get<mb::Request>(one).values, (std::vector<std::uint16_t>{7}));

  const auto err = [](const Bytes& pdu) {
    const auto r = mb::parse_request(pdu);
    return std::holds_alternative<mb::Exception>(r) ? std::get<mb::Exception>(r)
                                                    : static_cast<mb::Exception>(0);
  };
  EXPECT_EQ(err(Bytes{0x01, 0x00, 0x00, 0x00, 0x01}), mb::Exception::illegal_function);  // coils
  EXPECT_EQ(err(Bytes{}), mb::Exception::illegal_function);
  EXPECT_EQ(err(mb::read_registers_pdu(mb::Function::read_holding_registers, 0, 0)),
            mb::Exception::illegal_data_value);
  EXPECT_EQ(err(mb::read_registers_pdu(mb::Function::read_holding_registers, 0, 126)),
            mb::Exception::illegal_data_value);
  Bytes short_count = fc16;
  short_count[5] = 0x08;  // byte count does not match the quantity
  EXPECT_EQ(err(short_count), mb::Exception::illegal_data_value);
  Bytes truncated = fc16;
  truncated.pop_back();
  EXPECT_EQ(err(truncated), mb::Exception::illegal_data_value);
}

TEST(ModbusAdu, ServerResponsesParseBack) {
  const std::vector<std::uint16_t> regs{0x4120, 0x0000};
  const auto rd =
      mb::parse_response(mb::read_response_pdu(mb::Function::read_input_registers, regs));
  ASSERT_TRUE(rd.has_value());
  EXPECT_EQ(rd->registers, regs);
  const auto ws = mb::parse_response(mb::write_single_response_pdu(0x0002, 9));
  ASSERT_TRUE(ws.has_value());
  EXPECT_EQ(ws->address, 2);
  EXPECT_EQ(ws->value_or_count, 9);
  EXPECT_EQ(mb::write_multiple_response_pdu(0x0101, 5), (Bytes{0x10, 0x01, 0x01, 0x00, 0x05}));
  const auto ex = mb::parse_response(mb::exception_pdu(0x03, 0x02));
  ASSERT_TRUE(ex.has_value());
  EXPECT_EQ(ex->function, 0x83);
  EXPECT_EQ(ex->exception, mb::Exception::illegal_data_address);
}
