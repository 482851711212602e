// fogrig: the one executable. The only place that links the real device drivers; everything it
// can do is a subcommand registered in rig/cli.
#include <CLI/CLI.hpp>

#include <csignal>
#include <cstdio>
#include <exception>
#include <string>

#include "../cli/cli.hpp"
#include "../cli/context.hpp"
#include "fogrig/drivers/modbus_turntable.hpp"
#include "fogrig/drivers/serial_gyroscope.hpp"
#include "fogrig/drivers/serial_ports.hpp"
#include "fogrig/rig/version.hpp"

int main(int argc, char** argv) {
  // A file-size limit (or a full quota) must surface as a write error (EFBIG) that the run
  // store reports and the runner turns into a safe abort, not as a signal that kills fogrig
  // with the table moving.
  std::signal(SIGXFSZ, SIG_IGN);
  CLI::App app{"fogrig: hardware-in-the-loop rig controller for fiber optic gyroscope calibration",
               "fogrig"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("fogrig ") + fogrig::version() + " (git " +
                                        fogrig::git_revision() + ")");
  app.footer("Run `fogrig <command> --help` for the options of a command.");

  fogrig::cli::Context ctx;
  ctx.list_serial_ports = [] { return fogrig::drivers::list_serial_ports(); };
  ctx.make_turntable = [](boost::asio::io_context& io, const fogrig::drivers::TurntableEndpoint& ep,
                          const fogrig::drivers::TurntableOptions& o) {
    return fogrig::drivers::make_modbus_turntable(io, ep, o);
  };
  ctx.make_gyroscope = [](boost::asio::io_context& io, const fogrig::drivers::GyroEndpoint& ep,
                          const fogrig::drivers::GyroOptions& o) {
    return fogrig::drivers::make_serial_gyroscope(io, ep, o);
  };
  fogrig::cli::register_commands(app, ctx);

  const std::string cmd = argc > 1 ? argv[1] : "";
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);  // prints the message and the usage hint
    return fogrig::cli::kExitUsage;
  } catch (const fogrig::cli::Failure& e) {
    std::fprintf(stderr, "fogrig %s: %s\n", cmd.c_str(), e.what());
    return e.exit_code();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fogrig %s: error: %s\n", cmd.c_str(), e.what());
    return fogrig::cli::kExitFailure;
  }
  return fogrig::cli::kExitOk;
}
