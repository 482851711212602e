#pragma once
// The monitor's server side (monitor.hpp; docs/monitor.md), shared by its parts: the server
// (server.cpp: the acceptor with its connection cap, the Host check, the live broadcast), an HTTP
// session per connection (http_session.cpp) and a WebSocket session per /api/live client
// (ws_session.cpp). Everything here runs on the server's own thread and io_context.
#include <utility>  // before Asio: GCC 12 + C++20

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core/flat_buffer.hpp>
#include <boost/beast/core/tcp_stream.hpp>
#include <boost/beast/http/empty_body.hpp>
#include <boost/beast/http/parser.hpp>
#include <boost/beast/http/serializer.hpp>
#include <boost/beast/http/string_body.hpp>
#include <boost/beast/websocket/stream.hpp>

#include <chrono>
#include <cstdint>
#include <deque>
#include <functional>
#include <list>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "api.hpp"
#include "api_pool.hpp"
#include "fogrig/rig/monitor.hpp"
#include "live_data.hpp"

namespace fogrig::rig::serve {

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = net::ip::tcp;
using Clock = std::chrono::steady_clock;

/// A live message, shared by every client's queue.
using Message = std::shared_ptr<const std::string>;

/// `s` in lower case (ASCII): Host and Origin compare without case.
std::string lower(std::string_view s);
/// Lowers the calling thread's priority by `nice` (Linux: nice values are per thread).
void lower_thread_priority(int nice);
/// The listen address (MonitorOptions::listen); throws std::invalid_argument.
tcp::endpoint parse_listen(const std::string& s);
/// The response a connection over the cap gets before it is closed (written without waiting:
/// it fits any fresh socket's send buffer).
const std::string& busy_response();

class WsSession;
class HttpSession;

/// One connection's place under the cap; released when the connection closes.
class ConnSlot {
 public:
  ConnSlot() = default;
  explicit ConnSlot(std::shared_ptr<Monitor::Impl> m);
  ConnSlot(ConnSlot&& o) noexcept : m_(std::move(o.m_)) {}
  ConnSlot& operator=(ConnSlot&& o) noexcept {
    if (this != &o) {
      release();
      m_ = std::move(o.m_);
    }
    return *this;
  }
  ConnSlot(const ConnSlot&) = delete;
  ConnSlot& operator=(const ConnSlot&) = delete;
  ~ConnSlot() { release(); }
  void release() noexcept;

 private:
  std::shared_ptr<Monitor::Impl> m_;
};

/// A /api/live client (ws_session.cpp): a bounded drop-oldest queue and a small read limit.
class WsSession : public std::enable_shared_from_this<WsSession> {
 public:
  WsSession(std::shared_ptr<Monitor::Impl> m, tcp::socket socket, ConnSlot slot);
  ~WsSession() { close(); }

  void start(http::request<http::string_body> req);

  /// Queues a message; when the queue is full the oldest queued one is dropped (the one being
  /// written stays).
  void send(const Message& m);

  /// At the server's stop: closes once what is queued is written (the server's close timer
  /// closes it anyway shortly after).
  void close_when_flushed();

  void close();

  [[nodiscard]] bool closed() const { return closed_; }

 private:
  void do_read();

  void do_write();

  std::shared_ptr<Monitor::Impl> m_;
  websocket::stream<beast::tcp_stream> ws_;
  ConnSlot slot_;
  beast::flat_buffer in_;
  std::deque<Message> queue_;
  Message in_flight_;
  bool writing_ = false;
  bool closing_ = false;
  bool closed_ = false;
};

/// One HTTP connection (http_session.cpp): GET only, Host and Origin checked, /api/... on the
/// worker pool (cancelled when the client goes), an upgrade of /api/live to a WsSession.
class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(std::shared_ptr<Monitor::Impl> m, tcp::socket socket, ConnSlot slot);

  void start() { do_read(); }

  /// Closes the connection and abandons its API request, if any (dropped if queued, its query
  /// interrupted if running). Idempotent.
  void close();

  /// Waiting for (the rest of) a request, nothing in progress: may be closed to make room.
  [[nodiscard]] bool idle() const { return !closed_ && state_ == State::reading; }
  [[nodiscard]] Clock::time_point idle_since() const { return idle_since_; }

 private:
  enum class State : std::uint8_t { reading, api, writing };

  void do_read();

  void forbid(const std::string& why);

  void handle();

  // Database work on the pool, never on this thread; the answer comes back through a post.
  // The job holds the session weakly; the session keeps itself alive while it waits.
  void submit(const std::string& target);

  // A client that closes its connection while its request waits or runs: the socket turns
  // readable with nothing to read (EOF) or an error. Then its work is dropped.
  void watch_client();

  void on_api_result(serve::Response r, std::size_t worker);

  void reply(serve::Response r, bool allow_header = false, bool retry_after = false);

  // Chunked transfer: each piece is made on the worker whose Api made the response, written on
  // this thread, then the next is asked for, so a large export holds one piece in memory.
  void stream_chunks(serve::Response r);

  void next_piece();

  void write_piece(std::optional<std::string> piece);

  std::shared_ptr<Monitor::Impl> m_;
  beast::tcp_stream stream_;
  ConnSlot slot_;
  beast::flat_buffer buf_;
  std::optional<http::request_parser<http::string_body>> parser_;
  State state_ = State::reading;
  Clock::time_point idle_since_ = Clock::now();
  bool keep_alive_ = true;
  bool closed_ = false;
  std::shared_ptr<serve::Ticket> ticket_;
  std::shared_ptr<HttpSession> pending_self_;  ///< alive while the pool works for it
  std::uint64_t watch_gen_ = 0;
  int chunk_worker_ = -1;
  std::optional<http::response<http::empty_body>> chunk_res_;
  std::optional<http::response_serializer<http::empty_body>> chunk_sr_;
  std::shared_ptr<std::function<std::optional<std::string>()>> next_chunk_;
  std::string piece_;
};

}  // namespace fogrig::rig::serve

namespace fogrig::rig {

using serve::Clock;
using serve::FilterBatch;
using serve::Handoff;
using serve::HttpSession;
using serve::Message;
using serve::RawBucket;
using serve::SharedStats;
using serve::tcp;
using serve::WsSession;
namespace net = serve::net;

/// The server (server.cpp): the acceptor and its limits, the sessions, the live state and the
/// broadcast; on the server's thread only (stats and the hand-off are shared with the producer).
class Monitor::Impl : public std::enable_shared_from_this<Impl> {
 public:
  Impl(net::io_context& ctx, MonitorOptions o, std::shared_ptr<Handoff> h,
       std::shared_ptr<SharedStats> st);

  void start();
  void stop_net();
  void do_accept();
  void accept_after(std::chrono::milliseconds wait);
  bool on_accepted(tcp::socket socket);
  bool evict_idle();
  void tick();
  void take_and_broadcast();
  void broadcast(const Message& m);
  [[nodiscard]] Message snapshot() const;
  void add_client(const std::shared_ptr<WsSession>& s);
  void client_closed();
  [[nodiscard]] bool host_allowed(std::string_view host) const;
  [[nodiscard]] std::string monitor_json() const;
  [[nodiscard]] MonitorStats read_stats() const;

  net::io_context& io;
  MonitorOptions opt;
  tcp::acceptor acceptor;
  tcp::endpoint local;
  net::steady_timer tick_timer, accept_timer, close_timer;
  std::shared_ptr<Handoff> handoff;
  std::shared_ptr<SharedStats> stats;
  std::unique_ptr<serve::ApiPool> pool;

  // server thread only
  bool stopped = false;
  bool accept_pending = false, accept_waiting = false;
  std::chrono::milliseconds backoff{0};
  Clock::time_point last_accept_log{};
  std::size_t connections = 0, live_clients = 0;
  std::list<std::weak_ptr<WsSession>> clients;      ///< upgraded: updates go to these
  std::list<std::weak_ptr<WsSession>> ws_sessions;  ///< every WebSocket session, for stop
  std::list<std::weak_ptr<HttpSession>> http_sessions;
  std::uint64_t seq = 0;

  // live state as the server has it (the snapshot for a client that connects)
  std::optional<LiveRunInfo> run;
  std::string status = "idle";
  std::string reason;
  std::int64_t bucket_samples = 1;
  std::deque<RawBucket> history_raw;
  std::vector<FilterBatch> history_filters;
  std::vector<LiveAxis> table;
  std::optional<LiveProgress> progress;
  std::optional<LiveCounters> counters;
  std::deque<LiveEvent> history_events;
};

}  // namespace fogrig::rig
