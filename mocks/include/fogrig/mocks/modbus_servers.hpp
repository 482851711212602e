#pragma once
/// The two Modbus links of the table.
///
/// TcpServer: listens on HOST:PORT (port 0 picks one), one thread per client connection (up to
/// max_connections; more are accepted and closed at once). A connection with no request for
/// idle_timeout is closed (0: never), so that forgotten clients cannot hold every slot. It frames
/// the MBAP header itself, strictly (see serve() in modbus_servers.cpp; libmodbus's server side
/// ignores the MBAP length and wraps exception function codes), and answers with the
/// protocols/ codec, like the RTU server. Unit ids 1 and 255 are served, others are ignored (no
/// reply).
///
/// RtuServer: a pty (PtyLink) whose master it frames itself, as a serial slave does: a request
/// ends after a silence of t3.5 (1.75 ms above 19200 baud per Modbus over serial line V1.02
/// §2.5.1.1; 2 ms here, for scheduling jitter), the CRC is checked with protocols/, frames for
/// other slaves are ignored, broadcasts (address 0) are executed without a reply. libmodbus's
/// server receive is not used on RTU: it frames by the expected length, and after a frame for
/// another slave it swallows the next message as that slave's reply, which on a point-to-point
/// pty is our next request.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <list>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "fogrig/mocks/modbus_slave.hpp"
#include "fogrig/mocks/pty_link.hpp"
#include "fogrig/mocks/stop_signal.hpp"

namespace fogrig::mocks {

class TcpServer {
 public:
  /// Binds and listens; throws std::system_error naming the address.
  TcpServer(ModbusSlave& slave, const std::string& host, std::uint16_t port,
            unsigned max_connections,
            std::chrono::milliseconds idle_timeout = std::chrono::seconds(60));
  ~TcpServer();
  TcpServer(const TcpServer&) = delete;
  TcpServer& operator=(const TcpServer&) = delete;

  [[nodiscard]] const std::string& host() const noexcept { return host_; }
  [[nodiscard]] std::uint16_t port() const noexcept { return port_; }
  void start();
  void stop() noexcept;
  /// Fault: closes every client connection now (clients see a reset / EOF and may reconnect).
  void drop_connections() noexcept;

 private:
  struct Connection {
    int fd = -1;
    std::thread thread;
    std::atomic<bool> done{false};
  };
  void accept_loop();
  void serve(Connection& c);
  void reap_finished();

  ModbusSlave& slave_;
  std::string host_;
  std::uint16_t port_ = 0;
  unsigned max_connections_;
  std::chrono::milliseconds idle_timeout_;
  int listen_fd_ = -1;
  StopSignal stop_;
  std::thread acceptor_;
  std::mutex mu_;
  std::list<std::unique_ptr<Connection>> connections_;
};

class RtuServer {
 public:
  RtuServer(ModbusSlave& slave, const std::string& link, PtyLink::Settings settings);
  ~RtuServer();
  RtuServer(const RtuServer&) = delete;
  RtuServer& operator=(const RtuServer&) = delete;

  [[nodiscard]] const std::string& link() const noexcept { return link_.link(); }
  void start();
  void stop() noexcept;
  /// Fault: the pty vanishes for `d` (link removed, master closed), then comes back.
  void disconnect_for(std::chrono::milliseconds d) noexcept;

 private:
  void loop();
  void handle_frame(std::span<const std::uint8_t> frame);

  ModbusSlave& slave_;
  PtyLink link_;
  std::chrono::microseconds gap_;
  StopSignal stop_;
  std::thread thread_;
  std::atomic<std::int64_t> disconnect_ms_{0};
};

}  // namespace fogrig::mocks
