// fogrig-mock: the simulated bench (a three-axis rate table on Modbus TCP/RTU and a KVH FOG on
// a pty, sharing one physical state). Options and contracts: docs/mock.md.
#include <CLI/CLI.hpp>

#include "fogrig/drivers/input_checks.hpp"
#include "fogrig/mocks/runner.hpp"

int main(int argc, char** argv) {
  CLI::App app{"fogrig-mock: simulated rate table (Modbus TCP/RTU) and KVH FOG (pty) for fogrig",
               "fogrig-mock"};
  fogrig::mocks::RunOptions o;
  std::uint64_t seed = 0;
  double speed = 1.0;
  app.add_option("--tcp", o.tcp, "serve Modbus TCP on HOST:PORT (port 0 picks one)");
  app.add_option("--rtu-pty", o.rtu_link,
                 "serve Modbus RTU on a pty reachable at the symlink LINK");
  app.add_option("--fog-pty", o.fog_link,
                 "stream KVH frames on a pty reachable at the symlink LINK");
  app.add_option("--gyro-device", o.gyro_device,
                 "serve the gyro frames and commands of this description (a shipped name or a "
                 "file; docs/devices.md; default kvh-format-a)");
  double gyro_rate = 0.0;
  auto* gyro_rate_opt =
      app.add_option("--gyro-rate", gyro_rate,
                     "stream at HZ (default: the config's fog.data_rate_hz, else the "
                     "description's default rate)")
          ->check(CLI::Validator(fogrig::input::number_check({.low = 1e-3, .high = 1e6}),
                                 "in [0.001, 1000000]"));
  app.add_option("--config", o.config_path, "TOML configuration (docs/mock.md)")
      ->check(CLI::ExistingFile);
  auto* seed_opt = app.add_option("--seed", seed, "random seed (default: the config's, else 1)");
  auto* speed_opt =
      app.add_option("--speed", speed, "simulated time runs X times faster than real time")
          ->check(CLI::Validator(fogrig::input::number_check({.low = 1e-3, .high = 1e5}),
                                "in [0.001, 100000]"));
  double idle_s = 0.0;
  auto* idle_opt =
      app.add_option("--idle-timeout", idle_s,
                     "close a Modbus TCP connection after S seconds without a request (0 = never; "
                     "default: the config's modbus.idle_timeout_s, else 60)")
          ->check(CLI::Validator(fogrig::input::number_check({.low = 0.0, .high = 1e6}),
                                 "in [0, 1000000]"));
  app.add_option("--truth", o.truth_path, "write the truth log CSV here");
  app.add_option("--table-device", o.table_device,
                 "serve this table map description (a shipped name or a file; docs/devices.md) "
                 "instead of map v1");
  app.add_option("--log-level", o.log_level, "stderr log level")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}));
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);  // prints the message and the usage hint
    return 2;
  }
  if (*seed_opt) o.seed = seed;
  if (*speed_opt) o.speed = speed;
  if (*idle_opt) o.idle_timeout_s = idle_s;
  if (*gyro_rate_opt) o.gyro_rate_hz = gyro_rate;
  return fogrig::mocks::run_mock(o);
}
