#pragma once
// The bench part of the rig tests' plans ([devices], [mounting], [limits.axis1]): the fake
// table and gyro of fake_devices.hpp (a table at 127.0.0.1:1502, a 100 Hz gyro on axis 1), or no
// devices at all for the step machine. Each test adds its own name, interlocks and steps.
#include <string>

namespace fogrig::test {

inline std::string fake_bench_toml() {
  return R"([devices.table]
tcp = "127.0.0.1:1502"
[devices.gyro]
port = "/dev/fake-gyro"
rate_hz = 100
[mounting]
input_axis = 1
orientation = "up"
latitude_deg = 45.0
[limits.axis1]
max_rate_dps = 100.0
max_accel_dps2 = 100.0
)";
}

}  // namespace fogrig::test
