// Mock configuration files: defaults, presets, and errors that name file, line, column and key.
#include "fogrig/mocks/config.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

namespace {

using namespace fogrig::mocks;

std::string error_of(const std::string& toml) {
  try {
    (void)parse_config(toml, "bench.toml");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(MockConfig, EmptyFileIsTheDefaultBench) {
  const MockConfig c = parse_config("", "empty.toml");
  EXPECT_EQ(c.fog.preset, "tactical");
  EXPECT_EQ(c.fog.data_rate_hz, 1000.0);
  EXPECT_EQ(c.table.update_hz, 1000.0);
  EXPECT_DOUBLE_EQ(c.fog.model.arw_deg_per_sqrt_h, 0.05);
}

TEST(MockConfig, PresetThenOverrides) {
  const MockConfig c = parse_config(R"(
seed = 9
speed = 20
[fog]
preset = "paper-200hz"
bias_deg_per_h = 3.0
input_axis = [1, 0, 0]
[table]
update_hz = 500
profile = [[5.0, 1.0], [0, 2]]
[table.axis2]
continuous = false
position_limits_active = true
limit_pos_low_deg = -45
limit_pos_high_deg = 45
[faults]
drive = [3]
fog_ber = 1e-6
)",
                                    "bench.toml");
  EXPECT_EQ(c.seed, 9u);
  EXPECT_EQ(c.speed, 20.0);
  EXPECT_EQ(c.fog.data_rate_hz, 200.0);
  EXPECT_NEAR(c.fog.model.arw_deg_per_sqrt_h, 0.038 / std::sqrt(200.0) * 60.0, 1e-12);
  EXPECT_EQ(c.fog.model.bias_deg_per_h, 3.0);
  EXPECT_EQ(c.fog.input_axis[0], 1.0);
  EXPECT_EQ(c.table.update_hz, 500.0);
  ASSERT_EQ(c.table.profile.size(), 2u);
  EXPECT_EQ(c.table.profile[1].duration_s, 2.0);
  EXPECT_FALSE(c.table.axes[1].continuous);
  EXPECT_EQ(c.table.axes[1].limit_pos_low_deg, -45.0);
  EXPECT_EQ(c.faults.drive, std::vector<int>{3});
  EXPECT_EQ(c.faults.fog_ber, 1e-6);
}

TEST(MockConfig, ErrorsNameFileLineColumnAndKey) {
  EXPECT_EQ(error_of("[fog]\narw_deg_per_sqrtH = 1\n"),
            "bench.toml:2:1: fog.arw_deg_per_sqrtH: unknown key");
  EXPECT_EQ(error_of("[fog]\n\narw_deg_per_sqrt_h = \"x\"\n"),
            "bench.toml:3:22: fog.arw_deg_per_sqrt_h: expected a number");
  EXPECT_EQ(error_of("[table.axis1]\nlag_s = -1\n"),
            "bench.toml:2:9: table.axis1.lag_s: must be in [0, 10]");
  EXPECT_EQ(error_of("[fog]\npreset = \"fancy\"\n")
                .rfind("bench.toml:2:10: fog.preset: unknown preset", 0),
            0u);
  EXPECT_NE(error_of("[fog]\ndata_rate_hz = 10000\n")
                .find("fog.data_rate_hz: 10000 Hz needs 3.6e+06 bit/s"),
            std::string::npos);
  EXPECT_EQ(error_of("[faults]\ndrive = [4]\n"),
            "bench.toml:2:10: faults.drive: axes are 1, 2 or 3");
  EXPECT_EQ(error_of("speed = 0\n"), "bench.toml:1:9: speed: must be in (0, 100000]");
  EXPECT_EQ(error_of("[fog\n").rfind("bench.toml:1:", 0), 0u);  // TOML syntax error
  EXPECT_EQ(error_of("[fog]\ndata_rate_hz = 10000\nbaud = 4000000\n"),
            "");  // a faster line carries it
}

TEST(MockConfig, IdleTimeoutOfTheModbusConnections) {
  EXPECT_EQ(parse_config("", "x").modbus.idle_timeout_s, 60.0);
  EXPECT_EQ(parse_config("[modbus]\nidle_timeout_s = 0.25\n", "x").modbus.idle_timeout_s, 0.25);
  EXPECT_EQ(parse_config("[modbus]\nidle_timeout_s = 0\n", "x").modbus.idle_timeout_s, 0.0);
  EXPECT_THROW((void)parse_config("[modbus]\nidle_timeout_s = -1\n", "x"), ConfigError);
  EXPECT_THROW((void)parse_config("[modbus]\nidle_timeout_s = nan\n", "x"), ConfigError);
}

TEST(MockConfig, MissingFileIsAnError) {
  EXPECT_THROW((void)load_config("/nonexistent/bench.toml"), ConfigError);
}

}  // namespace
