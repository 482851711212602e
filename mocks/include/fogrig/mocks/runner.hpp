#pragma once
/// `fogrig-mock`: builds the bench from the options and the config file, starts the links,
/// prints the READY line, serves the control commands on stdin until SIGTERM/SIGINT, then stops
/// every thread and removes the pty links. The command-line contract is in docs/mock.md.
#include <cstdint>
#include <optional>
#include <string>

namespace fogrig::mocks {

struct RunOptions {
  std::string tcp;          ///< "HOST:PORT" (port 0 = pick one), empty = no TCP link
  std::string rtu_link;     ///< symlink path of the RTU pty, empty = none
  std::string fog_link;     ///< symlink path of the FOG pty, empty = none
  std::string config_path;  ///< TOML, empty = defaults
  std::string truth_path;   ///< CSV, empty = no truth log
  std::string table_device;  ///< table map description (shipped name or file), empty = map v1
  std::optional<std::uint64_t> seed;
  std::optional<double> speed;
  std::optional<double> idle_timeout_s;  ///< --idle-timeout: overrides modbus.idle_timeout_s
  /// --gyro-device: the gyro description served (shipped name or path; "" = kvh-format-a).
  std::string gyro_device;
  std::optional<double> gyro_rate_hz;  ///< --gyro-rate: overrides fog.data_rate_hz
  std::string log_level = "info";
};

/// Exit code: 0 after a clean stop, 2 for bad options or configuration, 1 when a link cannot be
/// opened. Messages go to stderr.
int run_mock(const RunOptions& options);

}  // namespace fogrig::mocks
