#include "fogrig/protocols/kvh_frame.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <numbers>
#include <vector>

#include "fogrig/protocols/crc.hpp"

namespace kvh = fogrig::protocols::kvh;

namespace {

// docs/protocols.md §1, worked example 1: 10 deg/s about Z, delta radians at 1000 Hz, seq 42, 30.00 degC.
const kvh::FrameBytes kExample1{0xFE, 0x81, 0xFF, 0x55, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
                                0x39, 0x37, 0x02, 0xD3, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
                                0x00, 0x00, 0x00, 0x00, 0x04, 0x2A, 0x0B, 0xB8, 0x95, 0x34, 0xFE, 0x88};

// Worked example 2: a captured real IMU frame (3 axes + accelerometers, status 0x77), CRC 4B FA 34 D8.
const kvh::FrameBytes kExample2{0xFE, 0x81, 0xFF, 0x55, 0x37, 0xA9, 0x6A, 0x6E, 0x38, 0x58, 0x6C, 0x1F,
                                0xB7, 0x5B, 0xF8, 0x62, 0xBF, 0x80, 0x3E, 0x78, 0xBB, 0x65, 0x0D, 0x28,
                                0x3B, 0x0A, 0x37, 0xAC, 0x77, 0x3D, 0x00, 0x28, 0x4B, 0xFA, 0x34, 0xD8};

}  // namespace

TEST(KvhFrame, EncodesWorkedExample1ByteForByte) {
  kvh::Frame f;
  f.z = kvh::dps_to_rotation(10.0, kvh::LinkConfig{kvh::RotFmt::delta, 1000.0, kvh::TempUnits::C_100});
  f.status = kvh::kStatusZValid;
  f.sequence = 42;
  f.temperature = kvh::c_to_temperature(30.0, kvh::TempUnits::C_100);
  EXPECT_EQ(kvh::encode(f), kExample1);
}

TEST(KvhFrame, ZOfWorkedExample1Is10DegPerSecAsDeltaRadians) {
  // 10 deg/s * pi/180 / 1000 Hz = 1.7453293e-4 rad = 0x393702D3
  EXPECT_EQ(std::bit_cast<std::uint32_t>(static_cast<float>(10.0 * std::numbers::pi / 180.0 / 1000.0)),
            0x393702D3u);
}

TEST(KvhFrame, DecodesWorkedExample1) {
  const auto f = kvh::decode(kExample1);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->sequence, 42);
  EXPECT_EQ(f->status, 0x04);
  EXPECT_EQ(f->temperature, 3000);
  EXPECT_FLOAT_EQ(f->x, 0.0f);
  EXPECT_FLOAT_EQ(f->y, 0.0f);
  const kvh::LinkConfig cfg{};
  EXPECT_NEAR(kvh::rotation_to_dps(f->z, cfg), 10.0, 1e-5);
  EXPECT_DOUBLE_EQ(kvh::temperature_to_c(f->temperature, kvh::TempUnits::C_100), 30.0);
}

TEST(KvhFrame, WholeGoodFrameCrcIsZero) {
  EXPECT_EQ(fogrig::protocols::crc32_mpeg2(kExample1), 0u);
  EXPECT_EQ(fogrig::protocols::crc32_mpeg2(kExample2), 0u);
}

TEST(KvhFrame, DecodesCapturedImuFrame) {
  const auto f = kvh::decode(kExample2);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->status, 0x77);
  EXPECT_EQ(f->sequence, 0x3D);
  EXPECT_EQ(f->temperature, 0x0028);
  EXPECT_EQ(std::bit_cast<std::uint32_t>(f->x), 0x37A96A6Eu);
  EXPECT_EQ(std::bit_cast<std::uint32_t>(f->y), 0x38586C1Fu);
  EXPECT_EQ(std::bit_cast<std::uint32_t>(f->z), 0xB75BF862u);
  EXPECT_EQ(f->reserved[0], 0xBF);
  EXPECT_EQ(f->reserved[11], 0xAC);
  // Re-encoding gives the same bytes, CRC included.
  EXPECT_EQ(kvh::encode(*f), kExample2);
}

TEST(KvhFrame, RejectsBadCrcAndBadHeader) {
  auto b = kExample1;
  b[20] ^= 0x10;
  EXPECT_FALSE(kvh::decode(b).has_value());
  b = kExample1;
  b[35] ^= 0x01;
  EXPECT_FALSE(kvh::decode(b).has_value());
  b = kExample1;
  b[1] = 0x80;
  EXPECT_FALSE(kvh::decode(b).has_value());
}

TEST(KvhFrame, RateFormatIsDegreesPerSecond) {
  const kvh::LinkConfig cfg{kvh::RotFmt::rate, 100.0, kvh::TempUnits::C};
  EXPECT_FLOAT_EQ(kvh::dps_to_rotation(-123.25, cfg), -123.25f);
  EXPECT_DOUBLE_EQ(kvh::rotation_to_dps(-123.25f, cfg), -123.25);
}

TEST(KvhFrame, DeltaFormatDependsOnDataRate) {
  const kvh::LinkConfig at100{kvh::RotFmt::delta, 100.0, kvh::TempUnits::C_100};
  const kvh::LinkConfig at1000{kvh::RotFmt::delta, 1000.0, kvh::TempUnits::C_100};
  const float z = kvh::dps_to_rotation(50.0, at100);
  EXPECT_NEAR(kvh::rotation_to_dps(z, at100), 50.0, 5e-5);
  EXPECT_NEAR(kvh::rotation_to_dps(z, at1000), 500.0, 5e-4);
}

TEST(KvhFrame, TemperatureUnits) {
  EXPECT_EQ(kvh::c_to_temperature(30.0, kvh::TempUnits::C), 30);
  EXPECT_EQ(kvh::c_to_temperature(-12.345, kvh::TempUnits::C_100), -1235);  // rounds half away
  EXPECT_EQ(kvh::c_to_temperature(1e9, kvh::TempUnits::C_100), 32767);      // saturates
  EXPECT_DOUBLE_EQ(kvh::temperature_to_c(-1234, kvh::TempUnits::C_100), -12.34);
  EXPECT_DOUBLE_EQ(kvh::temperature_to_c(-12, kvh::TempUnits::C), -12.0);
}

TEST(KvhFrame, LinkBudget) {
  // docs/protocols.md: a 36-byte frame at 1000 Hz uses 39 % of 921600 baud.
  const auto lb = kvh::link_budget(1000.0, 921600);
  EXPECT_TRUE(lb.feasible);
  EXPECT_NEAR(lb.utilisation, 0.39, 0.005);
  EXPECT_DOUBLE_EQ(lb.bits_per_s, 360000.0);
  EXPECT_FALSE(kvh::link_budget(5000.0, 921600).feasible);   // 1.8 Mbit/s
  EXPECT_TRUE(kvh::link_budget(2560.0, 921600).feasible);    // exactly 100 %
  EXPECT_FALSE(kvh::link_budget(2561.0, 921600).feasible);
  EXPECT_FALSE(kvh::link_budget(100.0, 9600).feasible);      // 36000 bit/s on 9600 baud
  EXPECT_TRUE(kvh::link_budget(25.0, 9600).feasible);
  EXPECT_FALSE(kvh::link_budget(0.5, 921600).feasible);      // below 1 Hz
  EXPECT_FALSE(kvh::link_budget(100.0, 0).feasible);
}

TEST(KvhFrame, DeviceRates) {
  EXPECT_TRUE(kvh::is_device_rate(1000));
  EXPECT_TRUE(kvh::is_device_rate(3600));
  EXPECT_FALSE(kvh::is_device_rate(200));
}

TEST(KvhFrame, Names) {
  EXPECT_EQ(kvh::parse_rotfmt("delta"), kvh::RotFmt::delta);
  EXPECT_EQ(kvh::parse_rotfmt("rate"), kvh::RotFmt::rate);
  EXPECT_FALSE(kvh::parse_rotfmt("Rate").has_value());
  EXPECT_EQ(kvh::parse_temp_units("C_100"), kvh::TempUnits::C_100);
  EXPECT_FALSE(kvh::parse_temp_units("F").has_value());
  EXPECT_EQ(kvh::to_string(kvh::TempUnits::C), "C");
}
