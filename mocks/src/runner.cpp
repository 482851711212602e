#include "fogrig/mocks/runner.hpp"

#include <poll.h>
#include <signal.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <mutex>
#include <string>
#include <system_error>
#include <thread>
#include <variant>

#include "fogrig/devices/description.hpp"
#include "fogrig/drivers/host_port.hpp"
#include "fogrig/mocks/bench.hpp"
#include "fogrig/mocks/config.hpp"
#include "fogrig/mocks/control.hpp"
#include "fogrig/mocks/fog_streamer.hpp"
#include "fogrig/mocks/modbus_servers.hpp"
#include "fogrig/devices/description.hpp"
#include "fogrig/mocks/modbus_slave.hpp"
#include "fogrig/mocks/sim_clock.hpp"
#include "fogrig/mocks/truth_log.hpp"
#include "fogrig/protocols/described_frame.hpp"

namespace fogrig::mocks {
namespace {

using Clock = std::chrono::steady_clock;

std::mutex g_stdout_mu;

void say(const std::string& line) {
  std::lock_guard lock(g_stdout_mu);
  std::fwrite(line.data(), 1, line.size(), stdout);
  std::fputc('\n', stdout);
  std::fflush(stdout);
}

struct Parts {
  MockConfig cfg;
  std::unique_ptr<SimClock> clock;
  std::unique_ptr<Bench> bench;
  ModbusFaults mb_faults;
  ModbusStats mb_stats;
  std::unique_ptr<ModbusSlave> slave;
  std::unique_ptr<TruthLog> truth;
  std::unique_ptr<TcpServer> tcp;
  std::unique_ptr<RtuServer> rtu;
  std::unique_ptr<FogStreamer> fog;
};

std::string apply(const ControlCommand& c, Parts& b) {
  const bool on = c.verb == ControlVerb::fault;
  const auto need_fog = [&]() -> std::string {
    return b.fog ? std::string() : c.name + ": no FOG link (start with --fog-pty)";
  };
  const auto arg = [&](std::size_t i) { return c.args.at(i); };
  const auto table = [&](auto f) {
    std::lock_guard lock(b.bench->mutex());
    f(b.bench->table());
  };
  const std::string& n = c.name;
  if (n == "all") {
    table([](TurntableSim& t) {
      for (int axis = 1; axis <= 3; ++axis) {
        t.set_drive_fault(axis, false);
        t.set_overspeed_fault(axis, false);
      }
      t.set_hw_estop(false);
      t.set_guard_open(false);
      t.set_local(false);
    });
    b.mb_faults.set_reply_delay(std::chrono::milliseconds(0));
    b.mb_faults.set_drop_replies(0);
    b.mb_faults.set_drop_every(0);
    b.mb_faults.set_exception(0, 0);
    if (b.fog) {
      b.fog->with_device([](FogDevice& d) { d.faults() = FogFaults{}; });
      b.fog->stall_for(std::chrono::milliseconds(0));
    }
    return {};
  }
  if (n == "drive" || n == "overspeed") {
    const int axis = static_cast<int>(arg(0));
    table([&](TurntableSim& t) {
      if (n == "drive")
        t.set_drive_fault(axis, on);
      else
        t.set_overspeed_fault(axis, on);
    });
  } else if (n == "estop") {
    table([&](TurntableSim& t) { t.set_hw_estop(on); });
  } else if (n == "guard") {
    table([&](TurntableSim& t) { t.set_guard_open(on); });
  } else if (n == "local") {
    table([&](TurntableSim& t) { t.set_local(on); });
  } else if (n == "reply_delay") {
    b.mb_faults.set_reply_delay(
        std::chrono::milliseconds(on ? static_cast<std::int64_t>(arg(0)) : 0));
  } else if (n == "drop_replies") {
    b.mb_faults.set_drop_replies(on ? static_cast<std::uint64_t>(arg(0)) : 0);
  } else if (n == "drop_every") {
    b.mb_faults.set_drop_every(on ? static_cast<std::uint64_t>(arg(0)) : 0);
  } else if (n == "exception") {
    b.mb_faults.set_exception(on ? static_cast<std::uint8_t>(arg(0)) : 0,
                              on && c.args.size() > 1 ? static_cast<std::uint64_t>(arg(1)) : 0);
  } else if (n == "disconnect") {
    if (!b.tcp) return "disconnect: no TCP link (start with --tcp)";
    b.tcp->drop_connections();
  } else if (n == "rtu_disconnect") {
    if (!b.rtu) return "rtu_disconnect: no RTU link (start with --rtu-pty)";
    b.rtu->disconnect_for(std::chrono::milliseconds(static_cast<std::int64_t>(arg(0))));
  } else if (n == "fog_stall") {
    if (auto e = need_fog(); !e.empty()) return e;
    b.fog->stall_for(std::chrono::milliseconds(on ? static_cast<std::int64_t>(arg(0)) : 0));
  } else if (n == "fog_disconnect") {
    if (auto e = need_fog(); !e.empty()) return e;
    b.fog->disconnect_for(std::chrono::milliseconds(static_cast<std::int64_t>(arg(0))));
  } else if (n.rfind("fog_", 0) == 0) {
    if (auto e = need_fog(); !e.empty()) return e;
    const double v = on && !c.args.empty() ? arg(0) : 0.0;
    b.fog->with_device([&](FogDevice& d) {
      FogFaults& f = d.faults();
      if (n == "fog_ber")
        f.ber = v;
      else if (n == "fog_drop_bytes")
        f.drop_bytes_next = static_cast<std::uint64_t>(v);
      else if (n == "fog_drop_byte_rate")
        f.drop_byte_rate = v;
      else if (n == "fog_invalid")
        f.invalid_next = static_cast<std::uint64_t>(v);
      else if (n == "fog_invalid_rate")
        f.invalid_rate = v;
      else if (n == "fog_seq_jump")
        f.seq_jump_pending = static_cast<std::uint64_t>(v);
      else if (n == "fog_seq_jump_rate")
        f.seq_jump_rate = v;
      else if (n == "fog_bit_fail")
        f.bit_fail = on;
    });
  }
  return {};
}

std::string stats_line(Parts& b) {
  std::string s = "STATS";
  {
    std::lock_guard lock(b.bench->mutex());
    char t[64];
    std::snprintf(t, sizeof t, " t_s=%.6f table_updates=%llu", b.bench->table().time_s(),
                  static_cast<unsigned long long>(b.bench->table().steps()));
    s += t;
  }
  // append, not " " + text(): GCC 12's -O3 -Wrestrict false positive (PR105329)
  s.append(" ").append(b.mb_stats.text());
  if (b.fog) s.append(" ").append(b.fog->with_device([](FogDevice& d) { return d.stats_text(); }));
  return s;
}

void handle_line(const std::string& line, Parts& b) {
  const auto parsed = parse_control(line);
  if (const auto* err = std::get_if<std::string>(&parsed)) return say("ERROR " + *err);
  const ControlCommand& c = std::get<ControlCommand>(parsed);
  switch (c.verb) {
    case ControlVerb::stats:
      return say(stats_line(b));
    case ControlVerb::help:
      return say("OK help " + control_names());
    case ControlVerb::fault:
    case ControlVerb::clear: {
      const std::string err = apply(c, b);
      if (!err.empty()) return say("ERROR " + err);
      spdlog::info("control: {}", c.text);
      return say("OK " + c.text);
    }
  }
}

void apply_initial_faults(Parts& b) {
  const FaultConfig& f = b.cfg.faults;
  {
    std::lock_guard lock(b.bench->mutex());
    TurntableSim& t = b.bench->table();
    for (int axis : f.drive) t.set_drive_fault(axis, true);
    for (int axis : f.overspeed) t.set_overspeed_fault(axis, true);
    t.set_hw_estop(f.estop);
    t.set_guard_open(f.guard);
    t.set_local(f.local);
  }
  b.mb_faults.set_reply_delay(std::chrono::milliseconds(f.reply_delay_ms));
  b.mb_faults.set_drop_replies(f.drop_replies);
  b.mb_faults.set_drop_every(f.drop_every);
  b.mb_faults.set_exception(static_cast<std::uint8_t>(f.exception), f.exception_count);
}

// --tcp HOST:PORT by the one endpoint grammar (fogrig/drivers/host_port.hpp), port 0 allowed
// (a free one); `localhost` is 127.0.0.1 (the server binds IPv4 only). Throws HostPortError.
void split_host_port(const std::string& s, std::string& host, std::uint16_t& port) {
  const auto hp = drivers::parse_host_port(s, drivers::PortRule::zero_ok);
  host = hp.host == "localhost" ? "127.0.0.1" : hp.host;
  port = *hp.port;
}

}  // namespace

int run_mock(const RunOptions& opt) {
  auto logger = spdlog::stderr_logger_mt("fogrig-mock");
  spdlog::set_default_logger(logger);
  spdlog::set_pattern("[%H:%M:%S.%e] [%l] %v");
  spdlog::set_level(spdlog::level::from_str(opt.log_level));

  Parts b;
  try {
    if (!opt.config_path.empty()) b.cfg = load_config(opt.config_path);
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "fogrig-mock: %s\n", e.what());
    return 2;
  }
  if (opt.seed) b.cfg.seed = *opt.seed;
  if (opt.speed) b.cfg.speed = *opt.speed;
  if (opt.idle_timeout_s) b.cfg.modbus.idle_timeout_s = *opt.idle_timeout_s;
  if (!opt.gyro_device.empty()) {
    // The description fixes the frame and the line: its baud replaces fog.baud.
    try {
      auto r = devices::load_description(opt.gyro_device);
      for (const auto& d : r.diagnostics)
        if (d.severity == devices::Severity::error)
          std::fprintf(stderr, "fogrig-mock: %s\n", devices::format_diagnostic(d).c_str());
      if (!r.ok() || !r.description->gyro) {
        std::fprintf(stderr, "fogrig-mock: --gyro-device %s: %s\n", opt.gyro_device.c_str(),
                     r.ok() ? "not a gyro frame description" : "invalid description");
        return 2;
      }
      b.cfg.fog.format = r.description->gyro;
      b.cfg.fog.baud = b.cfg.fog.format->link.baud;
      // Without --gyro-rate or a config, the description's default rate.
      if (!opt.gyro_rate_hz && opt.config_path.empty())
        b.cfg.fog.data_rate_hz = b.cfg.fog.format->rate.default_hz;
    } catch (const std::system_error& e) {
      std::fprintf(stderr, "fogrig-mock: --gyro-device %s: %s\n", opt.gyro_device.c_str(), e.what());
      return 2;
    }
  }
  if (opt.gyro_rate_hz) b.cfg.fog.data_rate_hz = *opt.gyro_rate_hz;
  if (!opt.gyro_device.empty() || opt.gyro_rate_hz) {
    const auto& f = b.cfg.fog.format ? *b.cfg.fog.format : *devices::shipped_gyro(devices::kDefaultGyro);
    const double hz = b.cfg.fog.data_rate_hz;
    if (hz < f.rate.min_hz || hz > f.rate.max_hz ||
        !protocols::desc::link_budget(f, hz, b.cfg.fog.baud).feasible) {
      std::fprintf(stderr, "fogrig-mock: gyro data rate %g Hz: %s takes %g..%g Hz at %u baud\n", hz,
                   f.name.c_str(), f.rate.min_hz, f.rate.max_hz, b.cfg.fog.baud);
      return 2;
    }
  }
  if (!opt.rtu_link.empty() && opt.rtu_link == opt.fog_link) {
    std::fprintf(stderr, "fogrig-mock: --rtu-pty and --fog-pty need two different paths\n");
    return 2;
  }
  std::string host;
  std::uint16_t port = 0;
  if (!opt.tcp.empty()) {
    try {
      split_host_port(opt.tcp, host, port);
    } catch (const drivers::HostPortError& e) {
      std::fprintf(stderr, "fogrig-mock: --tcp: expected HOST:PORT: %s\n", e.what());
      return 2;
    }
  }

  // Signals are taken by the main loop only: block them before any thread starts.
  sigset_t sigs;
  sigemptyset(&sigs);
  sigaddset(&sigs, SIGINT);
  sigaddset(&sigs, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &sigs, nullptr);
  signal(SIGPIPE, SIG_IGN);
  const int sfd = signalfd(-1, &sigs, SFD_CLOEXEC);

  const auto start = Clock::now();
  b.clock = std::make_unique<SimClock>(start, b.cfg.speed);
  b.bench = std::make_unique<Bench>(b.cfg, start);
  b.slave = std::make_unique<ModbusSlave>(*b.bench, *b.clock, b.mb_faults, b.mb_stats);
  if (!opt.table_device.empty()) {
    // docs/mock.md "Serving a description": the description's registers over the same physics.
    try {
      auto loaded = devices::load_description(opt.table_device);
      for (const auto& d : loaded.diagnostics)
        std::fprintf(stderr, "fogrig-mock: %s\n", devices::format_diagnostic(d, opt.table_device).c_str());
      if (!loaded.ok()) return 2;
      if (!loaded.description->table) {
        std::fprintf(stderr, "fogrig-mock: --table-device %s: a %s description, not a table map\n",
                     opt.table_device.c_str(),
                     std::string(devices::to_string(loaded.description->kind)).c_str());
        return 2;
      }
      b.slave->serve_description(loaded.description->table);
    } catch (const std::system_error& e) {
      std::fprintf(stderr, "fogrig-mock: --table-device %s: %s\n", opt.table_device.c_str(), e.what());
      return 2;
    }
  }
  apply_initial_faults(b);
  try {
    if (!opt.truth_path.empty()) b.truth = std::make_unique<TruthLog>(opt.truth_path);
  } catch (const std::system_error& e) {
    std::fprintf(stderr, "fogrig-mock: %s\n", e.what());
    return 2;
  }
  try {
    if (!opt.tcp.empty())
      b.tcp = std::make_unique<TcpServer>(
          *b.slave, host, port, b.cfg.modbus.max_connections,
          std::chrono::milliseconds(std::llround(b.cfg.modbus.idle_timeout_s * 1000.0)));
    if (!opt.rtu_link.empty())
      b.rtu = std::make_unique<RtuServer>(
          *b.slave, opt.rtu_link,
          PtyLink::Settings{b.cfg.modbus.rtu_baud, b.cfg.modbus.rtu_parity,
                            b.cfg.modbus.rtu_stop_bits});
    if (!opt.fog_link.empty())
      b.fog = std::make_unique<FogStreamer>(*b.bench, *b.clock, b.cfg, opt.fog_link, b.truth.get());
  } catch (const std::system_error& e) {
    std::fprintf(stderr, "fogrig-mock: %s\n", e.what());
    return 1;
  }
  const bool ticker_writes_truth = b.truth && !b.fog;
  if (ticker_writes_truth) {
    std::lock_guard lock(b.bench->mutex());
    b.bench->start_sampling(b.cfg.table.update_hz);
  }

  // The ticker keeps the physics (and the watchdog) current when no request or frame does.
  StopSignal ticker_stop;
  std::thread ticker([&] {
    std::vector<Sample> samples;
    Clock::time_point warned{};
    while (!ticker_stop.wait_for(std::chrono::milliseconds(1))) {
      const auto now = Clock::now();
      std::lock_guard lock(b.bench->mutex());
      const double t = b.clock->sim_s(now);
      if (!b.bench->advance_to(t, now) && now - warned > std::chrono::seconds(5)) {
        warned = now;
        spdlog::warn("simulation {:.3f} s behind: this machine cannot keep up with --speed {}",
                     t - b.bench->computed_until(), b.cfg.speed);
      }
      if (ticker_writes_truth) {
        b.bench->take_samples(samples);
        for (const Sample& s : samples) b.truth->write(s, std::nullopt);
      }
    }
  });
  if (b.tcp) b.tcp->start();
  if (b.rtu) b.rtu->start();
  if (b.fog) b.fog->start();

  std::string ready = "READY";
  if (b.tcp) ready += " tcp=" + b.tcp->host() + ":" + std::to_string(b.tcp->port());
  if (b.rtu) ready += " rtu=" + b.rtu->link();
  if (b.fog) ready += " fog=" + b.fog->link();
  say(ready);
  spdlog::info("fogrig-mock: seed {}, speed {}, fog preset {} at {} Hz, table update {} Hz",
               b.cfg.seed, b.cfg.speed, b.cfg.fog.preset, b.cfg.fog.data_rate_hz,
               b.cfg.table.update_hz);

  std::string pending;
  bool stdin_open = true;
  for (;;) {
    pollfd p[2] = {{sfd, POLLIN, 0}, {stdin_open ? STDIN_FILENO : -1, POLLIN, 0}};
    if (poll(p, 2, -1) < 0) continue;
    if (p[0].revents) {
      signalfd_siginfo si{};
      [[maybe_unused]] const ssize_t n = read(sfd, &si, sizeof si);
      spdlog::info("fogrig-mock: signal {}, stopping", si.ssi_signo);
      break;
    }
    if (p[1].revents) {
      char buf[4096];
      const ssize_t n = read(STDIN_FILENO, buf, sizeof buf);
      if (n <= 0) {
        stdin_open = false;  // no more commands; keep serving until a signal
        continue;
      }
      pending.append(buf, static_cast<std::size_t>(n));
      for (auto nl = pending.find('\n'); nl != std::string::npos; nl = pending.find('\n')) {
        std::string line = pending.substr(0, nl);
        pending.erase(0, nl + 1);
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (line.find_first_not_of(" \t") == std::string::npos) continue;
        handle_line(line, b);
      }
    }
  }

  if (b.fog) b.fog->stop();
  if (b.rtu) b.rtu->stop();
  if (b.tcp) b.tcp->stop();
  ticker_stop.raise();
  ticker.join();
  if (ticker_writes_truth) {  // what the last requests computed since the ticker's last pass
    std::vector<Sample> rest;
    std::lock_guard lock(b.bench->mutex());
    b.bench->take_samples(rest);
    for (const Sample& s : rest) b.truth->write(s, std::nullopt);
  }
  spdlog::info("fogrig-mock: {}", stats_line(b));
  if (b.truth) b.truth->flush();
  b.fog.reset();  // removes the links
  b.rtu.reset();
  b.tcp.reset();
  close(sfd);
  return 0;
}

}  // namespace fogrig::mocks
