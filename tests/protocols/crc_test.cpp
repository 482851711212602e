#include "fogrig/protocols/crc.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

using fogrig::protocols::crc16_modbus;
using fogrig::protocols::crc32_mpeg2;

namespace {
std::vector<std::uint8_t> ascii(const std::string& s) { return {s.begin(), s.end()}; }
}  // namespace

TEST(Crc32Mpeg2, CheckValue) { EXPECT_EQ(crc32_mpeg2(ascii("123456789")), 0x0376E6E7u); }

TEST(Crc32Mpeg2, EmptyIsInit) { EXPECT_EQ(crc32_mpeg2({}), 0xFFFFFFFFu); }

TEST(Crc32Mpeg2, ContinuesAcrossChunks) {
  const auto all = ascii("123456789");
  const auto first = crc32_mpeg2(std::span(all).first(4));
  EXPECT_EQ(crc32_mpeg2(std::span(all).subspan(4), first), 0x0376E6E7u);
}

TEST(Crc32Mpeg2, OverDataAndItsCrcIsZero) {
  auto d = ascii("123456789");
  const auto c = crc32_mpeg2(d);
  for (int s = 24; s >= 0; s -= 8) d.push_back(static_cast<std::uint8_t>(c >> s));
  EXPECT_EQ(crc32_mpeg2(d), 0u);
}

TEST(Crc16Modbus, CheckValue) { EXPECT_EQ(crc16_modbus(ascii("123456789")), 0x4B37u); }

TEST(Crc16Modbus, ProtocolsExampleReadTelemetry) {
  // docs/protocols.md: 01 04 01 00 00 1A 70 3D -> CRC 0x3D70 sent low byte first.
  const std::vector<std::uint8_t> req{0x01, 0x04, 0x01, 0x00, 0x00, 0x1A};
  EXPECT_EQ(crc16_modbus(req), 0x3D70u);
}
