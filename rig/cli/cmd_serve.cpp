// `fogrig serve [--db PATH] [--listen 127.0.0.1:8080]`: the web monitor without a live run (runs
// list, reports, the JSON API); `fogrig run --monitor` serves the same with the live view fed.
#include <utility>  // before Asio: GCC 12 + C++20

#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>

#include <csignal>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "cli.hpp"
#include "fogrig/rig/monitor.hpp"
#include "store_options.hpp"

namespace fogrig::cli {
namespace {

struct ServeOptions {
  std::string db;
  std::string listen = "127.0.0.1:8080";
  std::size_t max_connections = rig::MonitorOptions{}.max_connections;
  std::vector<std::string> allow_hosts;
};

void run_serve(const ServeOptions& o) {
  std::error_code size_ec;
  if (!std::filesystem::exists(o.db)) {
    std::fprintf(stderr,
                 "fogrig serve: note: no run database at %s yet (the API answers 503 until one "
                 "is recorded)\n",
                 o.db.c_str());
  } else if (std::filesystem::is_regular_file(o.db, size_ec) &&
             std::filesystem::file_size(o.db, size_ec) == 0) {
    std::fprintf(stderr,
                 "fogrig serve: note: %s is an empty file, not a run database yet (the API "
                 "answers 503 until a run is recorded into it; serve never writes to it)\n",
                 o.db.c_str());
  } else {
    // Opened read-only, as the API does: a file that is not a fogrig database is refused now.
    (void)open_store(o.db);
  }
  boost::asio::io_context io;
  rig::MonitorOptions mo;
  mo.listen = o.listen;
  mo.db_path = o.db;
  mo.max_connections = o.max_connections;
  mo.allowed_hosts = o.allow_hosts;
  std::unique_ptr<rig::Monitor> monitor;
  try {
    monitor = std::make_unique<rig::Monitor>(io, mo);
  } catch (const std::invalid_argument& e) {
    throw Failure(kExitUsage, e.what());
  } catch (const std::system_error& e) {
    throw Failure(kExitFailure, "cannot listen on " + o.listen + ": " + e.code().message());
  }
  monitor->start();
  boost::asio::signal_set signals(io, SIGINT, SIGTERM);
  signals.async_wait([&](const boost::system::error_code& ec, int) {
    if (!ec) monitor->stop();
  });
  std::printf("READY %s\n", monitor->url().c_str());
  std::fflush(stdout);
  io.run();
}

}  // namespace

void add_serve_command(CLI::App& app, Context&) {
  auto o = std::make_shared<ServeOptions>();
  auto* sub = app.add_subcommand(
      "serve", "Serve the web monitor (runs, reports, JSON API) over a run database");
  add_db_option(*sub, o->db);
  sub->add_option("--listen", o->listen,
                  "HOST:PORT to listen on (loopback by default; port 0 picks a free one)")
      ->capture_default_str();
  sub->add_option("--max-connections", o->max_connections,
                  "Open connections at most (HTTP and WebSocket); beyond, the idlest is closed "
                  "or the new one gets a 503")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{1}, std::size_t{100000}));
  sub->add_option("--allow-host", o->allow_hosts,
                  "A host name requests may carry in their Host header besides loopback names "
                  "and addresses (repeatable; e.g. the bench PC's name with a LAN --listen)")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  sub->footer(
      "Prints \"READY http://HOST:PORT/\" once listening; stops on SIGINT/SIGTERM.\n"
      "Read-only: only GET is answered. A non-loopback --listen address prints a warning:\n"
      "the monitor has no authentication. Requests with another Host (DNS rebinding) or from\n"
      "another site's page (Origin) get a 403. Endpoints and limits: docs/monitor.md.");
  sub->callback([o] { run_serve(*o); });
}

}  // namespace fogrig::cli
