#pragma once
// What the monitor's wire tests share: a Monitor served on a background io_context thread (the
// LiveSink calls posted there, as the runner's thread would make them), blocking HTTP and
// WebSocket clients on 127.0.0.1 with bounded reads.
#include <utility>  // before Asio: GCC 12 + C++20

#include <gtest/gtest.h>
#include <sys/socket.h>

#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/beast/core/buffers_to_string.hpp>
#include <boost/beast/core/flat_buffer.hpp>
#include <boost/beast/http/read.hpp>
#include <boost/beast/http/string_body.hpp>
#include <boost/beast/http/write.hpp>
#include <boost/beast/websocket/stream.hpp>
#include <cmath>
#include <future>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>

#include "fogrig/rig/monitor.hpp"

namespace fogrig::test::monitor {

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = net::ip::tcp;
using json = nlohmann::json;
namespace rig = fogrig::rig;

/// A Monitor on an io_context run by a background thread; LiveSink calls are posted there.
class Served {
 public:
  explicit Served(const std::string& db, std::size_t queue = 32)
      : Served([&] {
          rig::MonitorOptions o;
          o.listen = "127.0.0.1:0";
          o.db_path = db;
          o.client_queue = queue;
          o.live_points_per_s = 100.0;
          return o;
        }()) {}
  explicit Served(const rig::MonitorOptions& o) {
    monitor_ = std::make_unique<rig::Monitor>(io_, o);
    monitor_->start();
    thread_ = std::thread([this] { io_.run(); });
  }
  ~Served() {
    on_io([this] { monitor_->stop(); });
    work_.reset();
    io_.stop();
    thread_.join();
    monitor_.reset();
  }
  Served(const Served&) = delete;
  Served& operator=(const Served&) = delete;
  /// Runs fn on the io thread and waits for it (bounded).
  template <class F>
  void on_io(F fn) {
    std::promise<void> done;
    net::post(io_, [&] {
      fn();
      done.set_value();
    });
    ASSERT_EQ(done.get_future().wait_for(std::chrono::seconds(20)), std::future_status::ready)
        << "the io_context did not run a posted call: the producer is blocked";
  }
  rig::MonitorStats stats() { return monitor_->stats(); }
  rig::Monitor& monitor() { return *monitor_; }
  [[nodiscard]] std::uint16_t port() const { return monitor_->port(); }

 private:
  net::io_context io_;
  std::unique_ptr<rig::Monitor> monitor_;
  std::optional<net::executor_work_guard<net::io_context::executor_type>> work_{
      net::make_work_guard(io_)};
  std::thread thread_;
};

struct Reply {
  unsigned status = 0;
  std::string content_type;
  std::string body;
  bool chunked = false;
  std::string retry_after;
};

/// Runs the asynchronous operation `start` begins on `io` for at most `limit`: a missing answer
/// fails the test (an exception) instead of hanging it. (SO_RCVTIMEO does not bound Asio's
/// blocking reads: after the timeout they poll again without one.)
template <class Start>
void bounded(net::io_context& io, std::chrono::milliseconds limit, Start start,
             const char* what = "an answer") {
  // Shared: after a timeout the handler may still run later, when the io_context does.
  auto ec = std::make_shared<beast::error_code>(net::error::would_block);
  io.restart();
  start([ec](beast::error_code e, auto&&...) { *ec = e; });
  io.run_for(limit);
  if (*ec == net::error::would_block) {
    io.stop();
    throw std::runtime_error(std::string("no ") + what + " within the time limit");
  }
  if (*ec) throw beast::system_error(*ec);
}

/// One request on a fresh connection; `headers` replace or add to Host: 127.0.0.1.
inline Reply request(std::uint16_t port, http::verb verb, const std::string& target,
                     const std::map<std::string, std::string>& headers = {}) {
  net::io_context io;
  tcp::socket s(io);
  s.connect({net::ip::make_address("127.0.0.1"), port});
  http::request<http::string_body> req{verb, target, 11};
  req.set(http::field::host, "127.0.0.1");
  for (const auto& [k, v] : headers) req.set(k, v);
  req.keep_alive(false);
  if (verb == http::verb::post) req.body() = "{}";
  req.prepare_payload();
  http::write(s, req);
  beast::flat_buffer buf;
  http::response_parser<http::string_body> p;
  p.body_limit(64 * 1024 * 1024);
  bounded(io, std::chrono::seconds(120), [&](auto h) { http::async_read(s, buf, p, h); });
  auto res = p.release();
  return {res.result_int(), std::string(res[http::field::content_type]), res.body(), res.chunked(),
          std::string(res[http::field::retry_after])};
}

inline Reply get(std::uint16_t port, const std::string& target,
                 const std::map<std::string, std::string>& headers = {}) {
  return request(port, http::verb::get, target, headers);
}

inline Reply raw_request(std::uint16_t port, const std::string& text) {
  net::io_context io;
  tcp::socket s(io);
  s.connect({net::ip::make_address("127.0.0.1"), port});
  net::write(s, net::buffer(text));
  beast::flat_buffer buf;
  http::response<http::string_body> res;
  bounded(io, std::chrono::seconds(60), [&](auto h) { http::async_read(s, buf, res, h); });
  return {res.result_int(), std::string(res[http::field::content_type]), res.body(), res.chunked(),
          std::string(res[http::field::retry_after])};
}

struct WsClient {
  net::io_context io;
  websocket::stream<tcp::socket> ws{io};
  /// Connects and upgrades (throws when refused); `origin` is sent when not empty.
  explicit WsClient(std::uint16_t port, int rcvbuf = 0, const std::string& origin = {},
                    const std::string& host = "127.0.0.1") {
    if (rcvbuf > 0) {
      ws.next_layer().open(tcp::v4());
      ws.next_layer().set_option(net::socket_base::receive_buffer_size(rcvbuf));
    }
    ws.next_layer().connect({net::ip::make_address("127.0.0.1"), port});
    if (!origin.empty())
      ws.set_option(websocket::stream_base::decorator(
          [origin](websocket::request_type& r) { r.set(http::field::origin, origin); }));
    bounded(
        io, std::chrono::seconds(10), [&](auto h) { ws.async_handshake(host, "/api/live", h); },
        "WebSocket handshake");
  }
  /// Reads until a snapshot of a run arrives (the run start resets the stream).
  json read_run_snapshot() {
    for (;;) {
      auto j = read();
      if (j["type"] == "snapshot" && !j["run"].is_null()) return j;
    }
  }
  json read() {
    beast::flat_buffer b;
    bounded(
        io, std::chrono::seconds(10), [&](auto h) { ws.async_read(b, h); }, "live message");
    return json::parse(beast::buffers_to_string(b.data()));
  }
};

/// A run of 3 steps with filters ckf and dfakf at rate_hz, as the runner announces it.
inline void start_run(rig::Monitor& m, double rate_hz = 100.0, double speed = 1.0) {
  rig::LiveRunInfo info;
  info.speed = speed;
  info.run_id = 7;
  info.plan_name = "unit";
  info.filters = {"ckf", "dfakf"};
  info.gyro_rate_hz = rate_hz;
  info.step_count = 3;
  m.on_run_started(info);
}

/// Samples from..from+n of a 10 +/- 1 deg/s sine with two filters (ckf, dfakf), the gyro warming
/// by 0.01 degC a sample.
inline void feed(rig::Monitor& m, std::uint64_t from, std::uint64_t n, double rate_hz = 100.0) {
  for (std::uint64_t i = from; i < from + n; ++i) {
    const double t = static_cast<double>(i) / rate_hz;
    m.on_sample({i, t, 10.0 + std::sin(t), 25.0 + 0.01 * static_cast<double>(i), true, 10.0});
    m.on_filtered({i, "ckf", 10.0, false});
    m.on_filtered({i, "dfakf", 10.5, i % 50 == 0});
  }
}

}  // namespace fogrig::test::monitor
