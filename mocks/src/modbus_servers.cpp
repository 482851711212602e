#include "fogrig/mocks/modbus_servers.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <iterator>
#include <optional>
#include <span>
#include <system_error>
#include <vector>

#include "fogrig/protocols/modbus_adu.hpp"
#include "fogrig/protocols/turntable_map.hpp"

namespace fogrig::mocks {
namespace {

namespace mb = protocols::modbus;
using Clock = std::chrono::steady_clock;

// A request, once its first byte is in, must arrive whole within this time; a client that
// stalls inside a frame has lost the framing, and the connection is dropped as a device does.
constexpr auto kFrameTimeout = std::chrono::seconds(2);
// A reply the client does not take within this time: the connection is dropped.
constexpr auto kSendTimeout = std::chrono::seconds(2);

enum class Io : std::uint8_t { ok, closed, timeout, stopped };

// Reads exactly `n` bytes before `deadline` (or the stop signal).
Io read_exact(int fd, std::uint8_t* p, std::size_t n, Clock::time_point deadline,
              const StopSignal& stop) {
  while (n > 0) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    if (left.count() <= 0) return Io::timeout;
    pollfd q[2] = {{fd, POLLIN, 0}, {stop.fd(), POLLIN, 0}};
    const int pr = poll(q, 2, static_cast<int>(std::min<std::int64_t>(left.count() + 1, 1000)));
    if (pr < 0 && errno == EINTR) continue;
    if (pr < 0) return Io::closed;
    if (q[1].revents) return Io::stopped;
    if (pr == 0) continue;
    const ssize_t got = recv(fd, p, n, 0);
    if (got < 0 && (errno == EINTR || errno == EAGAIN)) continue;
    if (got <= 0) return Io::closed;
    p += got;
    n -= static_cast<std::size_t>(got);
  }
  return Io::ok;
}

bool send_all(int fd, std::span<const std::uint8_t> b) {
  const auto deadline = Clock::now() + kSendTimeout;
  std::size_t off = 0;
  while (off < b.size()) {
    const ssize_t n = send(fd, b.data() + off, b.size() - off, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n > 0) {
      off += static_cast<std::size_t>(n);
    } else if (n < 0 && (errno == EAGAIN || errno == EINTR)) {
      if (Clock::now() >= deadline) return false;
      pollfd q{fd, POLLOUT, 0};
      poll(&q, 1, 20);
    } else {
      return false;
    }
  }
  return true;
}

// The PDU length a request of one of the map's functions has, from its function code (FC16:
// and its byte count); nullopt for another function, whose length only the MBAP header gives.
std::optional<std::size_t> expected_pdu_length(std::span<const std::uint8_t> pdu, bool bits) {
  if (bits) switch (pdu[0]) {
      case 0x01:  // FC01, FC02, FC05: function, address, quantity or value
      case 0x02:
      case 0x05:
        return 5;
      case 0x0F:  // FC15: function, address, quantity, byte count, data
        return pdu.size() >= 6 ? std::optional<std::size_t>(6u + pdu[5]) : std::nullopt;
      default:
        break;
    }
  switch (pdu[0]) {
    case 0x03:  // FC03, FC04, FC06: function, address, quantity or value
    case 0x04:
    case 0x06:
      return 5;
    case 0x10:  // FC16: function, address, quantity, byte count, data
      return pdu.size() >= 6 ? std::optional<std::size_t>(6u + pdu[5]) : std::nullopt;
    default:
      return std::nullopt;
  }
}

}  // namespace

// ---- TCP -------------------------------------------------------------------------------------

TcpServer::TcpServer(ModbusSlave& slave, const std::string& host, std::uint16_t port,
                     unsigned max_connections, std::chrono::milliseconds idle_timeout)
    : slave_(slave), host_(host), max_connections_(max_connections), idle_timeout_(idle_timeout) {
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(port);
  if (inet_pton(AF_INET, host.c_str(), &addr.sin_addr) != 1)
    throw std::system_error(std::make_error_code(std::errc::invalid_argument),
                            "--tcp: \"" + host + "\" is not an IPv4 address");
  listen_fd_ = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (listen_fd_ < 0) throw std::system_error(errno, std::generic_category(), "socket");
  const int yes = 1;
  setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
  const std::string where = host + ":" + std::to_string(port);
  if (bind(listen_fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0 ||
      listen(listen_fd_, 16) != 0) {
    const int e = errno;
    close(listen_fd_);
    throw std::system_error(e, std::generic_category(), "--tcp: cannot listen on " + where);
  }
  socklen_t len = sizeof addr;
  getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&addr), &len);
  port_ = ntohs(addr.sin_port);
}

TcpServer::~TcpServer() {
  stop();
  if (listen_fd_ >= 0) close(listen_fd_);
}

void TcpServer::start() {
  acceptor_ = std::thread([this] { accept_loop(); });
}

void TcpServer::stop() noexcept {
  if (stop_.raised() && !acceptor_.joinable()) return;
  stop_.raise();
  if (acceptor_.joinable()) acceptor_.join();
  std::list<std::unique_ptr<Connection>> all;
  {
    std::lock_guard lock(mu_);
    for (auto& c : connections_)
      if (c->fd >= 0) shutdown(c->fd, SHUT_RDWR);
    all.swap(connections_);
  }
  for (auto& c : all)  // joined without the lock: a finishing thread takes it to close
    if (c->thread.joinable()) c->thread.join();
}

void TcpServer::drop_connections() noexcept {
  std::lock_guard lock(mu_);
  for (auto& c : connections_) {
    if (c->fd >= 0 && !c->done) {
      shutdown(c->fd, SHUT_RDWR);
      ++slave_.stats().disconnects;
    }
  }
}

void TcpServer::reap_finished() {
  std::list<std::unique_ptr<Connection>> finished;
  {
    std::lock_guard lock(mu_);
    for (auto it = connections_.begin(); it != connections_.end();) {
      auto next = std::next(it);
      if ((*it)->done) finished.splice(finished.end(), connections_, it);
      it = next;
    }
  }
  for (auto& c : finished)
    if (c->thread.joinable()) c->thread.join();
}

void TcpServer::accept_loop() {
  while (!stop_.raised()) {
    pollfd p[2] = {{listen_fd_, POLLIN, 0}, {stop_.fd(), POLLIN, 0}};
    if (poll(p, 2, 500) <= 0) {
      reap_finished();
      continue;
    }
    if (p[1].revents) break;
    const int fd = accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
    if (fd < 0) continue;
    reap_finished();
    std::lock_guard lock(mu_);
    if (connections_.size() >= max_connections_) {
      ++slave_.stats().refused;
      spdlog::warn("modbus tcp: refusing a connection, {} already open", connections_.size());
      close(fd);
      continue;
    }
    const int one = 1;
    setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    ++slave_.stats().connections;
    auto c = std::make_unique<Connection>();
    c->fd = fd;
    Connection* raw = c.get();
    connections_.push_back(std::move(c));
    raw->thread = std::thread([this, raw] { serve(*raw); });
  }
}

// MBAP framing (Modbus Messaging on TCP/IP Implementation Guide V1.0b §3.1.3), done here as a
// controller does it, not by libmodbus's modbus_receive(): that one frames a request by its
// function code, ignoring the MBAP length, and its modbus_reply_exception() builds the exception
// function code as FC + 0x80 in a byte, so a request with FC 0x83 got `03 01`, a normal FC03
// reply (docs/mock.md, "Modbus TCP").
//
// Per request: the 7-byte header; protocol id 0 and a length of 2..254 (unit id + a PDU of at
// most 253 bytes), else a framing error; the PDU, exactly length - 1 bytes. For the map's
// functions the length must also match the one the PDU implies (FC03/04/06: 5 bytes, FC16:
// 6 + its byte count): a mismatch means client and server disagree on where the next frame
// starts, so it is a framing error too. A framing error drops the connection (counted
// mb_framing_errors): no reply could be trusted to land on a frame boundary. Other function codes
// (any byte, 0x80..0xFF included) take the MBAP length as theirs and get exception 01, with
// the function code's bit 7 set (never wrapping: 0x83 is answered 83 01).
void TcpServer::serve(Connection& c) {
  spdlog::info("modbus tcp: client connected (fd {})", c.fd);
  std::array<std::uint8_t, 7 + 253> q{};
  auto idle_since = Clock::now();
  while (!stop_.raised()) {
    // Idle: nothing arrived since the last request (or the connection); closed after the idle
    // timeout, so that forgotten clients cannot hold every slot.
    if (idle_timeout_.count() > 0 && Clock::now() - idle_since >= idle_timeout_) {
      ++slave_.stats().idle_closed;
      spdlog::info("modbus tcp: closing a connection idle for {} ms", idle_timeout_.count());
      break;
    }
    auto wait = std::chrono::milliseconds(1000);
    if (idle_timeout_.count() > 0)
      wait = std::min(wait, std::chrono::ceil<std::chrono::milliseconds>(
                                idle_timeout_ - (Clock::now() - idle_since)));
    pollfd p[2] = {{c.fd, POLLIN, 0}, {stop_.fd(), POLLIN, 0}};
    const int pr = poll(p, 2, static_cast<int>(std::max<std::int64_t>(wait.count(), 1)));
    if (pr < 0 && errno == EINTR) continue;
    if (pr < 0) break;
    if (p[1].revents) break;
    if (pr == 0) continue;
    const auto deadline = Clock::now() + kFrameTimeout;
    Io io = read_exact(c.fd, q.data(), 7, deadline, stop_);
    const auto tid = static_cast<std::uint16_t>((q[0] << 8) | q[1]);
    const auto proto = static_cast<unsigned>((q[2] << 8) | q[3]);
    const auto length = static_cast<std::size_t>((q[4] << 8) | q[5]);
    const std::uint8_t unit = q[6];
    bool framing_error = false;
    if (io == Io::ok) {
      framing_error = proto != 0 || length < 2 || length > 254;
      if (!framing_error) io = read_exact(c.fd, q.data() + 7, length - 1, deadline, stop_);
    }
    if (io == Io::stopped || io == Io::closed) break;  // stopping, or closed / reset
    const std::span<const std::uint8_t> pdu(q.data() + 7, framing_error ? 0 : length - 1);
    if (io == Io::ok && !framing_error) {
      const auto expected = expected_pdu_length(pdu, slave_.bit_functions());
      framing_error = ((pdu[0] == 0x10 || (pdu[0] == 0x0F && slave_.bit_functions())) && !expected) ||
                      (expected && *expected != pdu.size());
    }
    if (io == Io::timeout || framing_error) {
      ++slave_.stats().framing_errors;
      if (io == Io::timeout)
        spdlog::warn("modbus tcp: a request stalled inside its frame: dropping the connection");
      else
        spdlog::warn(
            "modbus tcp: framing error (protocol id {}, MBAP length {}{}): dropping the "
            "connection",
            proto, length, pdu.empty() ? "" : " that the function code's PDU does not have");
      break;
    }
    idle_since = Clock::now();
    if (unit != slave_.unit_id() && unit != 0xFF) continue;  // another unit's
    const auto res = slave_.process(pdu, idle_since);
    if (!res.send) {
      ++slave_.stats().dropped;
      continue;
    }
    if (res.delay.count() > 0) {
      ++slave_.stats().delayed;
      if (stop_.wait_for(res.delay)) break;
    }
    if (!send_all(c.fd, mb::tcp_adu(tid, unit, ModbusSlave::response_pdu(res)))) break;
    ++slave_.stats().replies;
    idle_since = Clock::now();
  }
  spdlog::info("modbus tcp: client disconnected");
  std::lock_guard lock(mu_);  // drop_connections() must never see a reused descriptor number
  shutdown(c.fd, SHUT_RDWR);
  close(c.fd);
  c.fd = -1;
  c.done = true;
}

// ---- RTU -------------------------------------------------------------------------------------

RtuServer::RtuServer(ModbusSlave& slave, const std::string& link, PtyLink::Settings settings)
    : slave_(slave), link_(link, settings) {
  const double bits = 1.0 + 8.0 + (settings.parity == 'N' ? 0.0 : 1.0) + settings.stop_bits;
  const double t35_us = 3.5 * bits / settings.baud * 1e6;
  gap_ = std::chrono::microseconds(static_cast<std::int64_t>(std::max(2000.0, t35_us)));
}

RtuServer::~RtuServer() {
  stop();
}

void RtuServer::start() {
  thread_ = std::thread([this] { loop(); });
}

void RtuServer::stop() noexcept {
  stop_.raise();
  if (thread_.joinable()) thread_.join();
}

void RtuServer::disconnect_for(std::chrono::milliseconds d) noexcept {
  disconnect_ms_ = std::max<std::int64_t>(1, d.count());
}

void RtuServer::handle_frame(std::span<const std::uint8_t> frame) {
  std::uint8_t address = 0;
  const auto pdu = mb::rtu_pdu(frame, &address);
  if (!pdu) {
    ++slave_.stats().crc_errors;
    return;  // a slave ignores a frame with a bad CRC
  }
  if (address != slave_.unit_id() && address != 0) return;  // another slave's
  const auto res = slave_.process(*pdu, Clock::now());
  if (address == 0) return;  // broadcast: executed, never answered
  if (!res.send) {
    ++slave_.stats().dropped;
    return;
  }
  if (res.delay.count() > 0) {
    ++slave_.stats().delayed;
    if (stop_.wait_for(res.delay)) return;
  }
  const auto adu = mb::rtu_adu(static_cast<std::uint8_t>(slave_.unit_id()), ModbusSlave::response_pdu(res));
  std::size_t off = 0;
  const auto deadline = Clock::now() + std::chrono::milliseconds(500);
  while (off < adu.size() && link_.connected() && Clock::now() < deadline) {
    const ssize_t n = write(link_.fd(), adu.data() + off, adu.size() - off);
    if (n > 0) {
      off += static_cast<std::size_t>(n);
    } else if (n < 0 && errno == EAGAIN) {
      pollfd p{link_.fd(), POLLOUT, 0};
      poll(&p, 1, 10);
    } else if (n < 0 && errno == EINTR) {
      continue;
    } else {
      return;  // the client went away
    }
  }
  if (off == adu.size()) ++slave_.stats().replies;
}

void RtuServer::loop() {
  std::vector<std::uint8_t> buf;
  Clock::time_point last_byte{};
  Clock::time_point reconnect_at{};
  while (!stop_.raised()) {
    if (const std::int64_t ms = disconnect_ms_.exchange(0); ms > 0) {
      spdlog::warn("modbus rtu: link {} disconnected for {} ms (fault)", link_.link(), ms);
      link_.disconnect();
      buf.clear();
      reconnect_at = Clock::now() + std::chrono::milliseconds(ms);
    }
    if (!link_.connected()) {
      if (Clock::now() >= reconnect_at) {
        try {
          link_.connect();
          spdlog::info("modbus rtu: link {} back ({})", link_.link(), link_.slave_path());
        } catch (const std::exception& e) {
          spdlog::error("modbus rtu: {}", e.what());
          stop_.wait_for(std::chrono::milliseconds(100));
        }
      } else {
        stop_.wait_for(
            std::min<Clock::duration>(reconnect_at - Clock::now(), std::chrono::milliseconds(50)));
      }
      continue;
    }
    pollfd probe{link_.fd(), POLLIN, 0};
    poll(&probe, 1, 0);
    if ((probe.revents & POLLHUP) && !(probe.revents & POLLIN)) {
      buf.clear();  // nobody has the port open
      stop_.wait_for(std::chrono::milliseconds(10));
      continue;
    }
    std::chrono::nanoseconds timeout = std::chrono::milliseconds(100);
    if (!buf.empty())
      timeout = std::max<std::chrono::nanoseconds>(std::chrono::nanoseconds(0),
                                                   last_byte + gap_ - Clock::now());
    pollfd p[2] = {{link_.fd(), POLLIN, 0}, {stop_.fd(), POLLIN, 0}};
    const auto ns = timeout.count();
    timespec ts{static_cast<time_t>(ns / 1000000000), static_cast<long>(ns % 1000000000)};
    const int pr = ppoll(p, 2, &ts, nullptr);
    if (p[1].revents) break;
    if (pr > 0 && (p[0].revents & POLLIN)) {
      std::uint8_t tmp[512];
      const ssize_t n = read(link_.fd(), tmp, sizeof tmp);
      if (n > 0) {
        buf.insert(buf.end(), tmp, tmp + n);
        last_byte = Clock::now();
        if (buf.size() > 1024)
          buf.erase(buf.begin(), buf.end() - 256);  // line noise, not a request
        continue;
      }
    }
    if (!buf.empty() && Clock::now() - last_byte >= gap_) {
      handle_frame(buf);
      buf.clear();
    }
  }
}

}  // namespace fogrig::mocks
