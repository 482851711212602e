// The monitor's server (monitor.hpp; docs/monitor.md): its own thread and io_context with one
// acceptor (a connection cap, idle connections closed to make room, accept errors backed off on
// a timer), an HTTP session per connection (GET only; Host and Origin checked; the page,
// /api/... answered by the bounded worker pool of api_pool.hpp and cancelled when the client
// goes), a WebSocket session per /api/live client with a bounded drop-oldest queue and a small
// read limit. The LiveSink side (Monitor::Feed) stays on the caller's thread and hands its
// buckets over through a lock it only tries.
#include <utility>  // before Asio: GCC 12 + C++20

#include "fogrig/rig/monitor.hpp"

#include <pthread.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core/flat_buffer.hpp>
#include <boost/beast/core/tcp_stream.hpp>
#include <boost/beast/http/chunk_encode.hpp>
#include <boost/beast/http/empty_body.hpp>
#include <boost/beast/http/read.hpp>
#include <boost/beast/http/string_body.hpp>
#include <boost/beast/http/write.hpp>
#include <boost/beast/websocket/stream.hpp>
#include <nlohmann/json.hpp>

#include <array>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <deque>
#include <future>
#include <list>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <vector>

#include "api.hpp"
#include "api_pool.hpp"
#include "assets.hpp"

namespace fogrig::rig {

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = net::ip::tcp;
using ojson = nlohmann::ordered_json;
using Clock = std::chrono::steady_clock;

namespace {

tcp::endpoint parse_listen(const std::string& s) {
  std::string host, port;
  if (!s.empty() && s.front() == '[') {
    const auto close = s.find(']');
    if (close == std::string::npos || close + 1 >= s.size() || s[close + 1] != ':')
      throw std::invalid_argument("--listen: expected [IPv6]:PORT, got '" + s + "'");
    host = s.substr(1, close - 1);
    port = s.substr(close + 2);
  } else {
    const auto colon = s.rfind(':');
    if (colon == std::string::npos)
      throw std::invalid_argument("--listen: expected HOST:PORT, got '" + s + "'");
    host = s.substr(0, colon);
    port = s.substr(colon + 1);
  }
  if (host == "localhost") host = "127.0.0.1";
  boost::system::error_code ec;
  const auto addr = net::ip::make_address(host, ec);
  if (ec)
    throw std::invalid_argument("--listen: '" + host + "' is not an IP address (in '" + s + "')");
  unsigned long p = 0;
  try {
    std::size_t used = 0;
    p = std::stoul(port, &used);
    if (used != port.size() || p > 65535) throw std::out_of_range("port");
  } catch (const std::exception&) {
    throw std::invalid_argument("--listen: bad port '" + port + "' (in '" + s + "')");
  }
  return {addr, static_cast<unsigned short>(p)};
}

ojson finite(double v) {
  return std::isfinite(v) ? ojson(v) : ojson(nullptr);
}

struct RawBucket {
  std::int64_t b = 0;
  double t_s = 0.0;
  double device_t_s = 0.0;  // device time of the bucket's first sample: the chart's x
  double min = 0.0, max = 0.0, sum = 0.0, cmd = 0.0;
  std::int64_t n = 0;
  double temp_sum = 0.0;  ///< gyro temperature [degC], averaged over the bucket
  std::int64_t temp_n = 0;
};
struct FiltBucket {
  std::int64_t b = 0;
  double sum = 0.0;
  std::int64_t n = 0;
  bool flag = false;
};

ojson raw_json(const auto& buckets) {
  ojson b = ojson::array(), t = ojson::array(), dev = ojson::array(), mn = ojson::array(),
        mx = ojson::array(), me = ojson::array(), cmd = ojson::array(), temp = ojson::array();
  for (const RawBucket& x : buckets) {
    b.push_back(x.b);
    t.push_back(x.t_s);
    dev.push_back(x.device_t_s);
    mn.push_back(x.n ? finite(x.min) : ojson(nullptr));
    mx.push_back(x.n ? finite(x.max) : ojson(nullptr));
    me.push_back(x.n ? finite(x.sum / static_cast<double>(x.n)) : ojson(nullptr));
    cmd.push_back(finite(x.cmd));
    temp.push_back(x.temp_n ? finite(x.temp_sum / static_cast<double>(x.temp_n)) : ojson(nullptr));
  }
  return ojson{{"b", b},     {"t_s", t},   {"device_t_s", dev}, {"min", mn},
               {"max", mx}, {"mean", me}, {"cmd", cmd},        {"temp_c", temp}};
}

ojson filt_json(const auto& buckets) {
  ojson b = ojson::array(), me = ojson::array(), fl = ojson::array();
  for (const FiltBucket& x : buckets) {
    b.push_back(x.b);
    me.push_back(x.n ? finite(x.sum / static_cast<double>(x.n)) : ojson(nullptr));
    fl.push_back(x.flag ? 1 : 0);
  }
  return ojson{{"b", b}, {"mean", me}, {"flag", fl}};
}

ojson axis_json(const LiveAxis& a) {
  return {{"axis", a.axis},
          {"mode", a.mode},
          {"rate_dps", finite(a.rate_dps)},
          {"position_deg", finite(a.position_deg)},
          {"status", a.status},
          {"status_text", a.status_text},
          {"at_rate", (a.status & 0x0004) != 0},
          {"fault", a.fault}};
}

ojson progress_json(const LiveProgress& p) {
  return {{"step_index", p.step_index},
          {"step_count", p.step_count},
          {"step", p.step},
          {"phase", p.phase},
          {"axis", p.axis},
          {"commanded_dps", finite(p.commanded_dps)},
          {"measured_dps", finite(p.measured_dps)},
          {"step_left_s", finite(p.step_left_s)},
          {"run_left_s", finite(p.run_left_s)},
          {"run_elapsed_s", finite(p.run_elapsed_s)}};
}

ojson counters_json(const LiveCounters& c) {
  return {{"frames", c.frames},
          {"crc_errors", c.crc_errors},
          {"resync_bytes", c.resync_bytes},
          {"seq_gaps", c.seq_gaps},
          {"missed", c.missed},
          {"invalid", c.invalid},
          {"samples_stored", c.samples_stored},
          {"store_queue_depth", c.store_queue_depth},
          {"store_queue_high_water", c.store_queue_high_water},
          {"table_polls", c.table_polls},
          {"table_errors", c.table_errors},
          {"stalls", c.stalls},
          {"unplugs", c.unplugs},
          {"reconnects", c.reconnects}};
}

ojson event_json(const LiveEvent& e) {
  return {{"t_s", finite(e.t_s)},
          {"device_t_s", finite(e.device_t_s)},
          {"kind", e.kind},
          {"severity", e.severity},
          {"message", e.message}};
}

using Message = std::shared_ptr<const std::string>;

std::string dump(const ojson& j) {
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

std::string lower(std::string_view s) {
  std::string out(s);
  for (auto& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

/// Lowers the calling thread's priority by `nice` (Linux: nice values are per thread).
void lower_thread_priority(int nice) {
  if (nice <= 0) return;
  const auto tid = static_cast<id_t>(::gettid());
  errno = 0;
  const int now = ::getpriority(PRIO_PROCESS, tid);
  if (errno == 0) (void)::setpriority(PRIO_PROCESS, tid, now + nice);
}

// ---- the producer -> server hand-off ------------------------------------------------------------

struct FilterBatch {
  std::string label;
  std::deque<FiltBucket> buckets;
};

/// What the producer made since the last hand-off (or, in the Handoff, what the server has not
/// taken yet). Samples are already bucketed, so its size is bounded by buckets, not samples.
struct LiveBatch {
  bool reset = false;  ///< a run started: `run` and `bucket_samples` are set, history restarts
  LiveRunInfo run;
  std::int64_t bucket_samples = 1;
  std::deque<RawBucket> raw;
  std::vector<FilterBatch> filters;
  std::deque<LiveEvent> events;
  std::optional<std::vector<LiveAxis>> table;
  std::optional<LiveProgress> progress;
  std::optional<LiveCounters> counters;
  std::optional<std::pair<std::string, std::string>> status;  ///< status, reason

  [[nodiscard]] bool empty() const {
    bool f = true;
    for (const auto& x : filters) f = f && x.buckets.empty();
    return !reset && raw.empty() && f && events.empty() && !table && !progress && !counters &&
           !status;
  }
};

constexpr std::size_t kMaxEvents = 200;  // an event storm must not grow memory

/// Keeps the newest `max` elements; returns how many were dropped.
template <class Q>
std::uint64_t keep_newest(Q& q, std::size_t max) {
  std::uint64_t n = 0;
  while (q.size() > max) {
    q.pop_front();
    ++n;
  }
  return n;
}

/// Appends `src` (newer) to `dst`; a reset in `src` replaces everything older.
std::uint64_t merge(LiveBatch& dst, LiveBatch&& src, std::size_t max_buckets) {
  if (src.reset) {
    dst = std::move(src);
    return 0;
  }
  std::uint64_t dropped = 0;
  for (auto& b : src.raw) dst.raw.push_back(b);
  dropped += keep_newest(dst.raw, max_buckets);
  for (auto& f : src.filters) {
    if (f.buckets.empty()) continue;
    FilterBatch* d = nullptr;
    for (auto& x : dst.filters)
      if (x.label == f.label) d = &x;
    if (!d) d = &dst.filters.emplace_back(FilterBatch{f.label, {}});
    for (auto& b : f.buckets) d->buckets.push_back(b);
    keep_newest(d->buckets, max_buckets);
  }
  for (auto& e : src.events) dst.events.push_back(std::move(e));
  keep_newest(dst.events, kMaxEvents);
  if (src.table) dst.table = std::move(src.table);
  if (src.progress) dst.progress = std::move(src.progress);
  if (src.counters) dst.counters = std::move(src.counters);
  if (src.status) dst.status = std::move(src.status);
  return dropped;
}

/// The one place both threads touch: the producer only try_locks it.
struct Handoff {
  std::mutex m;
  LiveBatch batch;
};

/// Counters written by both threads and read by stats() from any.
struct SharedStats {
  std::atomic<std::uint64_t> clients{0}, updates_built{0}, messages_sent{0}, messages_dropped{0},
      http_requests{0}, connections{0}, accept_attempts{0}, accept_errors{0},
      connections_evicted{0}, connections_refused{0}, forbidden{0}, ws_too_big{0},
      live_handoffs_deferred{0}, live_buckets_dropped{0};
};

/// The response a connection over the cap gets before it is closed (written without waiting:
/// it fits any fresh socket's send buffer).
const std::string& busy_response() {
  static const std::string r = [] {
    const std::string body =
        R"({"error":"too many connections to the monitor; retry later","status":503})";
    return "HTTP/1.1 503 Service Unavailable\r\nServer: fogrig-monitor\r\n"
           "Content-Type: application/json\r\nCache-Control: no-store\r\nRetry-After: 1\r\n"
           "Connection: close\r\nContent-Length: " +
           std::to_string(body.size()) + "\r\n\r\n" + body;
  }();
  return r;
}

}  // namespace

// ---- the producer side (the caller's thread) ----------------------------------------------------

class Monitor::Feed : public std::enable_shared_from_this<Feed> {
 public:
  Feed(net::io_context& io, const MonitorOptions& o, std::shared_ptr<Handoff> h,
       std::shared_ptr<SharedStats> st)
      : timer(io),
        period(o.update_period),
        live_points_per_s(o.live_points_per_s),
        max_buckets(std::max<std::size_t>(
            1000, static_cast<std::size_t>(2.0 * o.history_s * o.live_points_per_s))),
        handoff(std::move(h)),
        stats(std::move(st)) {}

  void start() {
    if (stopped) return;
    arm();
  }

  void stop() {
    if (stopped) return;
    stopped = true;
    timer.cancel();
    flush_all();
    hand_off(true);  // the run is over: the last status may wait for the server's O(1) swap
  }

  /// Moves `pending` into the hand-off; without `wait`, only if the lock is free right now.
  void hand_off(bool wait) {
    if (pending.empty()) return;
    std::unique_lock l(handoff->m, std::defer_lock);
    if (wait) {
      l.lock();
    } else if (!l.try_lock()) {
      ++stats->live_handoffs_deferred;
      // Bounded while the server holds on: the oldest buckets go first.
      stats->live_buckets_dropped += keep_newest(pending.raw, max_buckets);
      for (auto& f : pending.filters) keep_newest(f.buckets, max_buckets);
      keep_newest(pending.events, kMaxEvents);
      return;
    }
    stats->live_buckets_dropped += merge(handoff->batch, std::move(pending), max_buckets);
    l.unlock();
    pending = LiveBatch{};
    for (const auto& f : filters) pending.filters.push_back(FilterBatch{f.label, {}});
  }

  void flush_raw() {
    if (!cur_raw) return;
    pending.raw.push_back(*cur_raw);
    cur_raw.reset();
  }
  void flush_filter(std::size_t i) {
    auto& f = filters[i];
    if (!f.cur) return;
    pending.filters[i].buckets.push_back(*f.cur);
    f.cur.reset();
  }
  void flush_all() {
    flush_raw();
    for (std::size_t i = 0; i < filters.size(); ++i) flush_filter(i);
  }

  struct Track {
    std::string label;
    std::optional<FiltBucket> cur;
  };

  net::steady_timer timer;
  std::chrono::milliseconds period;
  double live_points_per_s;
  std::size_t max_buckets;
  std::shared_ptr<Handoff> handoff;
  std::shared_ptr<SharedStats> stats;
  bool stopped = false;

  std::int64_t bucket_samples = 1;
  std::optional<RawBucket> cur_raw;
  std::vector<Track> filters;  ///< parallel to pending.filters
  std::size_t last_filter = 0;
  std::vector<LiveAxis> table;
  LiveBatch pending;

 private:
  void arm() {
    timer.expires_after(period);
    timer.async_wait([w = weak_from_this()](const boost::system::error_code& ec) {
      auto self = w.lock();
      if (ec || !self || self->stopped) return;
      self->hand_off(false);
      self->arm();
    });
  }
};

// ---- the server (its own thread) ----------------------------------------------------------------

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

class Monitor::Impl : public std::enable_shared_from_this<Impl> {
 public:
  Impl(net::io_context& ctx, MonitorOptions o, std::shared_ptr<Handoff> h,
       std::shared_ptr<SharedStats> st)
      : io(ctx),
        opt(std::move(o)),
        acceptor(ctx),
        tick_timer(ctx),
        accept_timer(ctx),
        close_timer(ctx),
        handoff(std::move(h)),
        stats(std::move(st)) {
    const auto ep = parse_listen(opt.listen);
    boost::system::error_code ec;
    const auto check = [&](const char* what) {
      if (ec)
        throw std::system_error(ec.value(), std::system_category(),
                                std::string(what) + " " + opt.listen);
    };
    acceptor.open(ep.protocol(), ec);
    check("open");
    acceptor.set_option(net::socket_base::reuse_address(true), ec);
    check("set_option");
    acceptor.bind(ep, ec);
    check("bind");
    acceptor.listen(net::socket_base::max_listen_connections, ec);
    check("listen");
    local = acceptor.local_endpoint(ec);
    check("getsockname");
    if (!ep.address().is_loopback())
      std::fprintf(stderr,
                   "fogrig monitor: WARNING: listening on %s, not a loopback address: anyone who "
                   "can reach this host can read the run data (the monitor has no "
                   "authentication)\n",
                   opt.listen.c_str());
    serve::ApiPoolOptions po;
    po.db_path = opt.db_path;
    po.heavy_workers = std::max<std::size_t>(1, opt.api_workers);
    po.max_queued = std::max<std::size_t>(1, opt.max_queued_requests);
    po.nice = opt.thread_nice;
    pool = std::make_unique<serve::ApiPool>(po);
  }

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

ConnSlot::ConnSlot(std::shared_ptr<Monitor::Impl> m) : m_(std::move(m)) {
  ++m_->connections;
  m_->stats->connections = m_->connections;
}

void ConnSlot::release() noexcept {
  if (!m_) return;
  --m_->connections;
  m_->stats->connections = m_->connections;
  m_.reset();
}

// ---- WebSocket client ---------------------------------------------------------------------------

class WsSession : public std::enable_shared_from_this<WsSession> {
 public:
  WsSession(std::shared_ptr<Monitor::Impl> m, tcp::socket socket, ConnSlot slot)
      : m_(std::move(m)), ws_(std::move(socket)), slot_(std::move(slot)) {
    ++m_->live_clients;
  }
  ~WsSession() { close(); }

  void start(http::request<http::string_body> req) {
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    ws_.set_option(websocket::stream_base::decorator(
        [](websocket::response_type& r) { r.set(http::field::server, "fogrig-monitor"); }));
    // The stream is one-way: a client has nothing to say beyond a ping or a short note, so a
    // message (or a frame header announcing one) over the limit closes it with 1009 "too big"
    // before any of it is buffered (Beast's default would let each client make us hold 16 MiB).
    ws_.read_message_max(std::max<std::size_t>(125, m_->opt.ws_read_message_max));
    ws_.async_accept(req, [self = shared_from_this()](beast::error_code ec) {
      if (ec || self->closed_) return self->close();
      self->m_->add_client(self);
      self->send(self->m_->snapshot());
      self->do_read();
    });
  }

  /// Queues a message; when the queue is full the oldest queued one is dropped (the one being
  /// written stays).
  void send(const Message& m) {
    if (closed_ || closing_) return;
    if (queue_.size() >= std::max<std::size_t>(1, m_->opt.client_queue)) {
      queue_.pop_front();
      ++m_->stats->messages_dropped;
    }
    queue_.push_back(m);
    if (!writing_) do_write();
  }

  /// At the server's stop: closes once what is queued is written (the server's close timer
  /// closes it anyway shortly after).
  void close_when_flushed() {
    closing_ = true;
    if (!writing_ && queue_.empty()) close();
  }

  void close() {
    if (closed_) return;
    closed_ = true;
    queue_.clear();
    beast::error_code ec;
    beast::get_lowest_layer(ws_).socket().shutdown(tcp::socket::shutdown_both, ec);
    beast::get_lowest_layer(ws_).close();
    slot_.release();
    --m_->live_clients;
    m_->client_closed();
  }

  [[nodiscard]] bool closed() const { return closed_; }

 private:
  void do_read() {
    ws_.async_read(in_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) {
        if (ec == websocket::error::message_too_big) ++self->m_->stats->ws_too_big;
        self->close();  // the client went away (or broke the limit); drop its queue
        return;
      }
      self->in_.consume(self->in_.size());  // the stream is one-way; ignore what clients say
      self->do_read();
    });
  }

  void do_write() {
    if (queue_.empty() || closed_) {
      if (closing_) close();
      return;
    }
    writing_ = true;
    in_flight_ = queue_.front();
    queue_.pop_front();
    ws_.text(true);
    ws_.async_write(net::buffer(*in_flight_),
                    [self = shared_from_this()](beast::error_code ec, std::size_t) {
                      self->writing_ = false;
                      self->in_flight_.reset();
                      if (ec) {
                        self->close();
                        return;
                      }
                      ++self->m_->stats->messages_sent;
                      self->do_write();
                    });
  }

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

// ---- HTTP connection ----------------------------------------------------------------------------

class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(std::shared_ptr<Monitor::Impl> m, tcp::socket socket, ConnSlot slot)
      : m_(std::move(m)), stream_(std::move(socket)), slot_(std::move(slot)) {}

  void start() { do_read(); }

  /// Closes the connection and abandons its API request, if any (dropped if queued, its query
  /// interrupted if running). Idempotent.
  void close() {
    if (closed_) return;
    closed_ = true;
    auto keep = std::move(pending_self_);  // `this` may go with it: at the end of this call
    if (ticket_) ticket_->cancel();
    slot_.release();
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_both, ec);
    stream_.close();
  }

  /// Waiting for (the rest of) a request, nothing in progress: may be closed to make room.
  [[nodiscard]] bool idle() const { return !closed_ && state_ == State::reading; }
  [[nodiscard]] Clock::time_point idle_since() const { return idle_since_; }

 private:
  enum class State : std::uint8_t { reading, api, writing };

  void do_read() {
    state_ = State::reading;
    idle_since_ = Clock::now();
    parser_.emplace();
    parser_->header_limit(16 * 1024);
    parser_->body_limit(4096);  // GET only; a small body is read so a POST gets its 405
    stream_.expires_after(std::chrono::seconds(60));
    http::async_read(stream_, buf_, *parser_,
                     [self = shared_from_this()](beast::error_code ec, std::size_t) {
                       if (self->closed_) return;
                       if (ec) {
                         if (ec != http::error::end_of_stream &&
                             ec != net::error::operation_aborted && ec != beast::error::timeout) {
                           // unparseable request: answer 400 and close
                           self->keep_alive_ = false;
                           self->reply(serve::error_response(400, "bad request: " + ec.message()));
                         } else {
                           self->close();
                         }
                         return;
                       }
                       self->handle();
                     });
  }

  void forbid(const std::string& why) {
    ++m_->stats->forbidden;
    keep_alive_ = false;
    reply(serve::error_response(403, why));
  }

  void handle() {
    ++m_->stats->http_requests;
    auto req = parser_->release();
    keep_alive_ = req.keep_alive();
    // DNS rebinding: a page of another site whose name now resolves to 127.0.0.1 reaches us
    // with its own name in Host. Only names that can only mean this server are answered.
    const std::string host(req[http::field::host]);
    if (host.empty()) {
      keep_alive_ = false;
      reply(serve::error_response(400, "a Host header is required"));
      return;
    }
    if (!m_->host_allowed(host)) {
      forbid("Host '" + host +
             "' is not this monitor's (loopback names and addresses, the listen address, "
             "--allow-host names; docs/monitor.md)");
      return;
    }
    // Cross-site requests and WebSocket hijacking: a browser names the page's origin; only
    // the monitor's own page may use the API and the live stream. Non-browser clients send
    // no Origin.
    const std::string origin(req[http::field::origin]);
    if (!origin.empty() && lower(origin) != "http://" + lower(host)) {
      forbid("cross-origin request refused (Origin '" + origin + "', this monitor is http://" +
             host + ")");
      return;
    }
    const std::string target(req.target());
    const std::string path = target.substr(0, target.find('?'));
    const auto decoded = serve::percent_decode(path);
    if (!decoded || !serve::safe_path(*decoded)) {
      keep_alive_ = false;
      reply(serve::error_response(400, "malformed or unsafe path"));
      return;
    }
    if (websocket::is_upgrade(req)) {
      if (path != "/api/live") {
        keep_alive_ = false;
        reply(serve::error_response(404, "WebSocket only on /api/live"));
        return;
      }
      if (m_->live_clients >= std::max<std::size_t>(1, m_->opt.max_live_clients)) {
        keep_alive_ = false;
        reply(serve::error_response(503, "too many live clients (" +
                                             std::to_string(m_->opt.max_live_clients) +
                                             "); retry later"),
              false, true);
        return;
      }
      stream_.expires_never();
      auto ws = std::make_shared<WsSession>(m_, stream_.release_socket(), std::move(slot_));
      closed_ = true;  // the connection is the WebSocket session's now
      m_->ws_sessions.remove_if([](const auto& x) { return x.expired(); });
      m_->ws_sessions.push_back(ws);
      ws->start(std::move(req));
      return;
    }
    if (req.method() != http::verb::get) {
      serve::Response r = serve::error_response(405, "read-only: only GET is allowed");
      reply(std::move(r), true);
      return;
    }
    if (path == "/" || path == "/index.html") {
      serve::Response r;
      r.content_type = "text/html; charset=utf-8";
      r.body = std::string(serve::index_html());
      reply(std::move(r));
      return;
    }
    if (path == "/api/live") {
      reply(serve::error_response(426, "/api/live is a WebSocket: connect with ws://"));
      return;
    }
    if (path == "/api/monitor") {
      serve::Response r;
      r.body = m_->monitor_json();
      reply(std::move(r));
      return;
    }
    if (path.rfind("/api/", 0) != 0) {
      reply(serve::error_response(404, "not found"));
      return;
    }
    submit(target);
  }

  // Database work on the pool, never on this thread; the answer comes back through a post.
  // The job holds the session weakly; the session keeps itself alive while it waits.
  void submit(const std::string& target) {
    state_ = State::api;
    ticket_ = std::make_shared<serve::Ticket>();
    std::weak_ptr<HttpSession> w = weak_from_this();
    net::io_context* io = &m_->io;  // outlives the pool (~Monitor joins the pool first)
    const bool queued = m_->pool->submit(
        serve::classify(target), ticket_, [w, target, io](serve::Api& api, std::size_t worker) {
          auto r = std::make_shared<serve::Response>(api.get(target));
          net::post(*io, [w, r, worker] {
            if (auto s = w.lock()) s->on_api_result(std::move(*r), worker);
          });
        });
    if (!queued) {
      ticket_.reset();
      reply(serve::error_response(503, "busy: too many API requests queued (" +
                                           std::to_string(m_->opt.max_queued_requests) +
                                           " of this kind); retry later"),
            false, true);
      return;
    }
    pending_self_ = shared_from_this();
    watch_client();
  }

  // A client that closes its connection while its request waits or runs: the socket turns
  // readable with nothing to read (EOF) or an error. Then its work is dropped.
  void watch_client() {
    const auto gen = ++watch_gen_;
    stream_.socket().async_wait(
        tcp::socket::wait_read, [self = shared_from_this(), gen](beast::error_code ec) {
          if (self->closed_ || gen != self->watch_gen_ || self->state_ != State::api) return;
          if (ec == net::error::operation_aborted) return;
          if (!ec) {
            char c = 0;
            const auto n =
                ::recv(self->stream_.socket().native_handle(), &c, 1, MSG_PEEK | MSG_DONTWAIT);
            if (n > 0) return;  // a pipelined request: the client is still there
            if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)) {
              self->watch_client();
              return;
            }
          }
          self->close();  // EOF or an error: gone
        });
  }

  void on_api_result(serve::Response r, std::size_t worker) {
    if (closed_) return;
    ++watch_gen_;
    beast::error_code ec;
    stream_.socket().cancel(ec);  // the client watch
    auto keep = std::move(pending_self_);
    if (ticket_ && ticket_->cancelled()) return close();
    chunk_worker_ = static_cast<int>(worker);
    reply(std::move(r));
  }

  void reply(serve::Response r, bool allow_header = false, bool retry_after = false) {
    if (closed_) return;
    if (r.next_chunk) {
      stream_chunks(std::move(r));
      return;
    }
    state_ = State::writing;
    auto res = std::make_shared<http::response<http::string_body>>(
        static_cast<http::status>(r.status), 11);
    res->set(http::field::server, "fogrig-monitor");
    res->set(http::field::content_type, r.content_type);
    res->set(http::field::cache_control, "no-store");
    res->set("X-Content-Type-Options", "nosniff");
    if (allow_header) res->set(http::field::allow, "GET");
    if (retry_after) res->set(http::field::retry_after, "1");
    if (r.content_type.rfind("text/html", 0) == 0)
      res->set("Content-Security-Policy",
               "default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; "
               "img-src data:; connect-src 'self'");
    res->keep_alive(keep_alive_);
    res->body() = std::move(r.body);
    res->prepare_payload();
    stream_.expires_after(std::chrono::seconds(60));
    http::async_write(stream_, *res,
                      [self = shared_from_this(), res](beast::error_code ec, std::size_t) {
                        if (self->closed_) return;
                        if (ec || !self->keep_alive_) {
                          self->close();
                          return;
                        }
                        self->do_read();
                      });
  }

  // Chunked transfer: each piece is made on the worker whose Api made the response, written on
  // this thread, then the next is asked for, so a large export holds one piece in memory.
  void stream_chunks(serve::Response r) {
    state_ = State::writing;
    chunk_res_.emplace(http::status::ok, 11);
    chunk_res_->set(http::field::server, "fogrig-monitor");
    chunk_res_->set(http::field::content_type, r.content_type);
    if (!r.content_disposition.empty())
      chunk_res_->set(http::field::content_disposition, r.content_disposition);
    chunk_res_->chunked(true);
    chunk_res_->keep_alive(false);
    keep_alive_ = false;
    next_chunk_ =
        std::make_shared<std::function<std::optional<std::string>()>>(std::move(r.next_chunk));
    chunk_sr_.emplace(*chunk_res_);
    stream_.expires_after(std::chrono::seconds(60));
    http::async_write_header(stream_, *chunk_sr_,
                             [self = shared_from_this()](beast::error_code ec, std::size_t) {
                               if (self->closed_) return;
                               if (ec) return self->close();
                               self->next_piece();
                             });
  }

  void next_piece() {
    state_ = State::api;
    std::weak_ptr<HttpSession> w = weak_from_this();
    net::io_context* io = &m_->io;
    const bool queued = m_->pool->submit(
        serve::Work::heavy, ticket_,
        [w, fn = next_chunk_, io](serve::Api&, std::size_t) {
          std::optional<std::string> piece;
          try {
            piece = (*fn)();
          } catch (const std::exception&) {
            piece.reset();  // the body ends early; the client sees a short file
          }
          net::post(*io, [w, piece = std::move(piece)]() mutable {
            if (auto s = w.lock()) s->write_piece(std::move(piece));
          });
        },
        chunk_worker_);
    if (!queued) return close();  // the server stops
    pending_self_ = shared_from_this();
  }

  void write_piece(std::optional<std::string> piece) {
    if (closed_) return;
    auto keep = std::move(pending_self_);
    state_ = State::writing;
    stream_.expires_after(std::chrono::seconds(60));
    if (!piece) {
      net::async_write(
          stream_, http::make_chunk_last(),
          [self = shared_from_this()](beast::error_code, std::size_t) { self->close(); });
      return;
    }
    piece_ = std::move(*piece);
    net::async_write(stream_, http::make_chunk(net::buffer(piece_)),
                     [self = shared_from_this()](beast::error_code ec, std::size_t) {
                       if (self->closed_) return;
                       if (ec) return self->close();
                       self->next_piece();
                     });
  }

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

// ---- Impl ---------------------------------------------------------------------------------------

void Monitor::Impl::start() {
  do_accept();
  tick_timer.expires_after(opt.update_period);
  tick_timer.async_wait([self = shared_from_this()](beast::error_code ec) {
    if (!ec) self->tick();
  });
}

void Monitor::Impl::stop_net() {
  if (stopped) return;
  stopped = true;
  beast::error_code ec;
  acceptor.close(ec);
  tick_timer.cancel();
  accept_timer.cancel();
  take_and_broadcast();  // the last status ("completed", ...) to whoever is connected
  for (auto& w : http_sessions)
    if (auto s = w.lock()) s->close();
  http_sessions.clear();
  for (auto& w : ws_sessions)
    if (auto s = w.lock()) s->close_when_flushed();
  if (live_clients > 0) {
    close_timer.expires_after(std::chrono::milliseconds(250));
    close_timer.async_wait([self = shared_from_this()](beast::error_code e) {
      if (e) return;
      for (auto& w : self->ws_sessions)
        if (auto s = w.lock()) s->close();
      self->ws_sessions.clear();
      self->clients.clear();
    });
  }
}

void Monitor::Impl::client_closed() {
  if (stopped && live_clients == 0) close_timer.cancel();
}

void Monitor::Impl::do_accept() {
  if (stopped || accept_pending || accept_waiting) return;
  accept_pending = true;
  ++stats->accept_attempts;
  acceptor.async_accept([self = shared_from_this()](beast::error_code ec, tcp::socket socket) {
    self->accept_pending = false;
    if (self->stopped || ec == net::error::operation_aborted) return;
    if (ec) {
      // EMFILE/ENFILE (and ENOBUFS/ENOMEM) leave the connection in the backlog: the listener is
      // readable again at once, so re-arming now, with nothing changed, is a busy loop.
      ++self->stats->accept_errors;
      const bool out_of_fds =
          ec == net::error::no_descriptors ||
          (ec.category() == boost::system::system_category() &&
           (ec.value() == ENFILE || ec.value() == ENOBUFS || ec.value() == ENOMEM));
      const auto& o = self->opt;
      const auto now = Clock::now();
      if (now - self->last_accept_log > std::chrono::seconds(10)) {
        self->last_accept_log = now;
        std::fprintf(stderr,
                     "fogrig monitor: cannot accept a connection: %s (%zu open); closing idle "
                     "ones, retrying with back-off up to %lld ms\n",
                     ec.message().c_str(), self->connections,
                     static_cast<long long>(o.accept_backoff_max.count()));
      }
      // Closing the idlest connection frees a descriptor: the next attempt can succeed now, and
      // each such retry takes a connection off the backlog (progress, not a spin). Only when
      // there is nothing to close does the acceptor wait.
      if (out_of_fds && self->evict_idle()) {
        self->do_accept();
        return;
      }
      self->backoff =
          std::clamp(self->backoff.count() == 0 ? o.accept_backoff_min : self->backoff * 2,
                     o.accept_backoff_min, o.accept_backoff_max);
      self->accept_after(self->backoff);
      return;
    }
    self->backoff = std::chrono::milliseconds(0);
    if (self->on_accepted(std::move(socket))) {
      self->do_accept();
    } else {
      // At the cap with every connection busy: a flood of connects must not be a busy loop
      // either; the ones that wait stay in the kernel's backlog meanwhile.
      self->accept_after(self->opt.accept_backoff_min);
    }
  });
}

void Monitor::Impl::accept_after(std::chrono::milliseconds wait) {
  accept_waiting = true;
  accept_timer.expires_after(wait);
  accept_timer.async_wait([self = shared_from_this()](beast::error_code ec) {
    self->accept_waiting = false;
    if (!ec) self->do_accept();
  });
}

bool Monitor::Impl::on_accepted(tcp::socket socket) {
  http_sessions.remove_if([](const auto& w) { return w.expired(); });
  if (connections >= std::max<std::size_t>(1, opt.max_connections) && !evict_idle()) {
    ++stats->connections_refused;
    beast::error_code ec;
    socket.non_blocking(true, ec);
    // What the client sent already is read first: closing with unread input would reset the
    // connection and could discard the answer before the client reads it.
    std::array<char, 4096> drain{};
    (void)socket.read_some(net::buffer(drain), ec);
    socket.write_some(net::buffer(busy_response()), ec);
    socket.shutdown(tcp::socket::shutdown_send, ec);
    socket.close(ec);
    return false;
  }
  auto s = std::make_shared<HttpSession>(shared_from_this(), std::move(socket),
                                         ConnSlot(shared_from_this()));
  http_sessions.push_back(s);
  s->start();
  return true;
}

bool Monitor::Impl::evict_idle() {
  std::shared_ptr<HttpSession> oldest;
  for (auto& w : http_sessions)
    if (auto s = w.lock(); s && s->idle() && (!oldest || s->idle_since() < oldest->idle_since()))
      oldest = s;
  if (!oldest) return false;
  ++stats->connections_evicted;
  oldest->close();
  return true;
}

bool Monitor::Impl::host_allowed(std::string_view host_header) const {
  const std::string h = lower(host_header);
  std::string name;
  if (!h.empty() && h.front() == '[') {
    const auto close = h.find(']');
    if (close == std::string::npos) return false;
    if (close + 1 < h.size() && h[close + 1] != ':') return false;
    name = h.substr(1, close - 1);
  } else {
    const auto colon = h.find(':');
    if (colon != std::string::npos && h.find(':', colon + 1) != std::string::npos) return false;
    name = h.substr(0, colon);
  }
  if (!name.empty() && name.back() == '.') name.pop_back();
  if (name.empty()) return false;
  if (name == "localhost") return true;
  for (const auto& a : opt.allowed_hosts)
    if (lower(a) == name) return true;
  boost::system::error_code ec;
  const auto addr = net::ip::make_address(name, ec);
  if (ec) return false;  // a name: only the ones above
  // An address literal cannot be rebound: it is the address the browser connected to. On a
  // wildcard listener any of this host's addresses is the listen address.
  return addr.is_loopback() || addr == local.address() || local.address().is_unspecified();
}

void Monitor::Impl::add_client(const std::shared_ptr<WsSession>& s) {
  if (stopped) {
    s->close();
    return;
  }
  clients.push_back(s);
}

void Monitor::Impl::broadcast(const Message& m) {
  for (auto it = clients.begin(); it != clients.end();) {
    auto s = it->lock();
    if (!s || s->closed()) {
      it = clients.erase(it);
      continue;
    }
    s->send(m);
    ++it;
  }
}

Message Monitor::Impl::snapshot() const {
  ojson j;
  j["type"] = "snapshot";
  j["seq"] = seq;
  if (run) {
    j["run"] = {{"run_id", run->run_id},
                {"plan_name", run->plan_name},
                {"campaign", run->campaign},
                {"filters", run->filters},
                {"gyro_rate_hz", run->gyro_rate_hz},
                {"speed", run->speed},
                {"step_count", run->step_count},
                {"expected_duration_s", run->expected_duration_s}};
  } else {
    j["run"] = nullptr;
  }
  j["status"] = status;
  j["reason"] = reason;
  j["bucket_samples"] = bucket_samples;
  j["history_s"] = opt.history_s;
  j["raw"] = raw_json(history_raw);
  ojson f = ojson::object();
  for (const auto& t : history_filters) f[t.label] = filt_json(t.buckets);
  j["filtered"] = f;
  ojson tab = ojson::array();
  for (const auto& a : table) tab.push_back(axis_json(a));
  j["table"] = tab;
  j["progress"] = progress ? progress_json(*progress) : ojson(nullptr);
  j["counters"] = counters ? counters_json(*counters) : ojson(nullptr);
  ojson ev = ojson::array();
  for (const auto& e : history_events) ev.push_back(event_json(e));
  j["events"] = ev;
  return std::make_shared<const std::string>(dump(j));
}

void Monitor::Impl::tick() {
  if (stopped) return;
  // Re-arm from the previous expiry: a steady ~20/s whatever the build time.
  tick_timer.expires_at(tick_timer.expiry() + opt.update_period);
  tick_timer.async_wait([self = shared_from_this()](beast::error_code ec) {
    if (!ec) self->tick();
  });
  take_and_broadcast();
}

void Monitor::Impl::take_and_broadcast() {
  clients.remove_if([](const auto& w) {
    auto s = w.lock();
    return !s || s->closed();
  });
  stats->clients = clients.size();
  LiveBatch b;
  {
    std::lock_guard l(handoff->m);  // the producer only try_locks: it never waits for this
    std::swap(b, handoff->batch);
  }
  if (b.empty()) return;
  if (b.reset) {
    run = b.run;
    bucket_samples = b.bucket_samples;
    history_raw.clear();
    history_filters.clear();
    for (const auto& f : b.run.filters) history_filters.push_back(FilterBatch{f, {}});
    table.clear();
    progress.reset();
    counters.reset();
    history_events.clear();
  }
  // The history a new client gets: the last history_s of raw buckets, the filters' buckets
  // from the oldest raw one on.
  for (const auto& x : b.raw) history_raw.push_back(x);
  if (!history_raw.empty()) {
    const double newest = history_raw.back().t_s;
    while (!history_raw.empty() && history_raw.front().t_s < newest - opt.history_s)
      history_raw.pop_front();
  }
  const std::int64_t oldest_b = history_raw.empty() ? 0 : history_raw.front().b;
  for (const auto& f : b.filters) {
    FilterBatch* h = nullptr;
    for (auto& x : history_filters)
      if (x.label == f.label) h = &x;
    if (!h) h = &history_filters.emplace_back(FilterBatch{f.label, {}});
    for (const auto& x : f.buckets) h->buckets.push_back(x);
  }
  for (auto& h : history_filters)
    while (!h.buckets.empty() && h.buckets.front().b < oldest_b) h.buckets.pop_front();
  for (const auto& e : b.events) history_events.push_back(e);
  keep_newest(history_events, kMaxEvents);
  if (b.table) table = *b.table;
  if (b.progress) progress = b.progress;
  if (b.counters) counters = b.counters;
  if (b.status) std::tie(status, reason) = *b.status;

  if (b.reset) {
    ++seq;
    ++stats->updates_built;
    if (!clients.empty()) broadcast(snapshot());
    return;
  }
  if (clients.empty()) return;
  ojson j;
  j["type"] = "update";
  j["seq"] = ++seq;
  j["status"] = status;
  if (b.status) j["reason"] = reason;
  j["raw"] = raw_json(b.raw);
  ojson f = ojson::object();
  for (const auto& t : b.filters)
    if (!t.buckets.empty()) f[t.label] = filt_json(t.buckets);
  j["filtered"] = f;
  if (b.table) {
    ojson tab = ojson::array();
    for (const auto& a : table) tab.push_back(axis_json(a));
    j["table"] = tab;
  }
  if (b.progress) j["progress"] = progress_json(*progress);
  if (b.counters) j["counters"] = counters_json(*counters);
  ojson ev = ojson::array();
  for (const auto& e : b.events) ev.push_back(event_json(e));
  j["events"] = ev;
  ++stats->updates_built;
  broadcast(std::make_shared<const std::string>(dump(j)));
}

MonitorStats Monitor::Impl::read_stats() const {
  MonitorStats s;
  const auto& k = *stats;
  s.clients = k.clients;
  s.updates_built = k.updates_built;
  s.messages_sent = k.messages_sent;
  s.messages_dropped = k.messages_dropped;
  s.http_requests = k.http_requests;
  s.connections = k.connections;
  s.accept_attempts = k.accept_attempts;
  s.accept_errors = k.accept_errors;
  s.connections_evicted = k.connections_evicted;
  s.connections_refused = k.connections_refused;
  s.forbidden = k.forbidden;
  s.ws_too_big = k.ws_too_big;
  s.live_handoffs_deferred = k.live_handoffs_deferred;
  s.live_buckets_dropped = k.live_buckets_dropped;
  const auto p = pool->stats();
  s.requests_run = p.run;
  s.requests_refused = p.refused;
  s.requests_dropped = p.dropped;
  s.requests_interrupted = p.interrupted;
  s.requests_queued = p.queued;
  return s;
}

std::string Monitor::Impl::monitor_json() const {
  const auto s = read_stats();
  return dump(ojson{{"connections", s.connections},
                    {"max_connections", opt.max_connections},
                    {"live_clients", live_clients},
                    {"max_live_clients", opt.max_live_clients},
                    {"accept_attempts", s.accept_attempts},
                    {"accept_errors", s.accept_errors},
                    {"connections_evicted", s.connections_evicted},
                    {"connections_refused", s.connections_refused},
                    {"forbidden", s.forbidden},
                    {"ws_too_big", s.ws_too_big},
                    {"http_requests", s.http_requests},
                    {"api_workers", 1 + std::max<std::size_t>(1, opt.api_workers)},
                    {"max_queued_requests", opt.max_queued_requests},
                    {"requests_queued", s.requests_queued},
                    {"requests_run", s.requests_run},
                    {"requests_refused", s.requests_refused},
                    {"requests_dropped", s.requests_dropped},
                    {"requests_interrupted", s.requests_interrupted},
                    {"updates_built", s.updates_built},
                    {"messages_sent", s.messages_sent},
                    {"messages_dropped", s.messages_dropped},
                    {"live_handoffs_deferred", s.live_handoffs_deferred},
                    {"live_buckets_dropped", s.live_buckets_dropped}});
}

// ---- Monitor ------------------------------------------------------------------------------------

Monitor::Monitor(net::io_context& io, MonitorOptions options)
    : server_io_(std::make_unique<net::io_context>(1)) {
  auto handoff = std::make_shared<Handoff>();
  auto stats = std::make_shared<SharedStats>();
  feed_ = std::make_shared<Feed>(io, options, handoff, stats);
  impl_ = std::make_shared<Impl>(*server_io_, std::move(options), handoff, stats);
}

Monitor::~Monitor() {
  stop();
  // Running API work ends fast (its queries are interrupted); then the server thread, once its
  // connections are closed (live clients get at most 250 ms to take what was queued). A
  // connection that would hold it longer does not hold the exit: after 1 s the io_context stops.
  impl_->pool->join();
  if (thread_.joinable()) {
    if (done_.wait_for(std::chrono::seconds(1)) != std::future_status::ready) server_io_->stop();
    thread_.join();
  }
  feed_.reset();
  impl_.reset();
  server_io_.reset();  // what a stopped io_context still holds goes with it
}

void Monitor::start() {
  if (thread_.joinable() || stopping_) return;
  std::promise<void> done;
  done_ = done.get_future();
  auto* io = server_io_.get();
  const int nice = impl_->opt.thread_nice;
  net::post(*io, [impl = impl_] { impl->start(); });
  thread_ = std::thread([io, nice, done = std::move(done)]() mutable {
    (void)pthread_setname_np(pthread_self(), "fogrig-monitor");
    lower_thread_priority(nice);
    io->run();
    done.set_value();
  });
  feed_->start();
}

void Monitor::stop() {
  if (stopping_) return;
  stopping_ = true;
  feed_->stop();
  impl_->pool->stop();
  if (thread_.joinable()) net::post(*server_io_, [impl = impl_] { impl->stop_net(); });
}

std::uint16_t Monitor::port() const {
  return impl_->local.port();
}

std::string Monitor::url() const {
  const auto a = impl_->local.address();
  const std::string host = a.is_v6() ? "[" + a.to_string() + "]" : a.to_string();
  return "http://" + host + ":" + std::to_string(impl_->local.port()) + "/";
}

MonitorStats Monitor::stats() const {
  return impl_->read_stats();
}

void Monitor::post_to_server(std::function<void()> fn) {
  net::post(*server_io_, std::move(fn));
}

// ---- LiveSink (the caller's thread: cheap, never waits) -----------------------------------------

void Monitor::on_run_started(const LiveRunInfo& info) {
  auto& f = *feed_;
  f.cur_raw.reset();
  f.filters.clear();
  f.last_filter = 0;
  f.table.clear();
  f.pending = LiveBatch{};
  f.pending.reset = true;
  f.pending.run = info;
  f.pending.status = std::make_pair(std::string("running"), std::string());
  // About live_points_per_s buckets per wall second, whatever the device speed: at --speed 100
  // a bucket per sample would be 100x the messages and 60 s of history 600 000 buckets.
  const double speed = info.speed > 0.0 && std::isfinite(info.speed) ? info.speed : 1.0;
  f.bucket_samples = std::max<std::int64_t>(
      1, std::llround(info.gyro_rate_hz * speed / std::max(1.0, f.live_points_per_s)));
  f.pending.bucket_samples = f.bucket_samples;
  for (const auto& label : info.filters) {
    f.filters.push_back({label, {}});
    f.pending.filters.push_back(FilterBatch{label, {}});
  }
  f.hand_off(false);
}

void Monitor::on_sample(const LiveSample& s) {
  auto& f = *feed_;
  const std::int64_t b = static_cast<std::int64_t>(s.index) / f.bucket_samples;
  if (f.cur_raw && f.cur_raw->b != b) f.flush_raw();
  if (!f.cur_raw) {
    f.cur_raw = RawBucket{};
    f.cur_raw->b = b;
    f.cur_raw->t_s = s.t_s;
    f.cur_raw->device_t_s = s.device_t_s;
  }
  auto& r = *f.cur_raw;
  r.cmd = s.commanded_dps;
  if (std::isfinite(s.temperature_c)) {
    r.temp_sum += s.temperature_c;
    ++r.temp_n;
  }
  if (s.valid && std::isfinite(s.rate_dps)) {
    if (r.n == 0) {
      r.min = r.max = s.rate_dps;
    } else {
      r.min = std::min(r.min, s.rate_dps);
      r.max = std::max(r.max, s.rate_dps);
    }
    r.sum += s.rate_dps;
    ++r.n;
  }
  // A bucket is complete at its last index: flush now rather than at the next sample.
  if ((static_cast<std::int64_t>(s.index) + 1) % f.bucket_samples == 0) f.flush_raw();
}

void Monitor::on_filtered(const LiveFiltered& x) {
  auto& f = *feed_;
  if (f.filters.empty()) return;
  if (f.last_filter >= f.filters.size() || f.filters[f.last_filter].label != x.filter) {
    f.last_filter = f.filters.size();
    for (std::size_t i = 0; i < f.filters.size(); ++i)
      if (f.filters[i].label == x.filter) f.last_filter = i;
    if (f.last_filter == f.filters.size()) {  // a label the run did not announce: track it too
      f.filters.push_back({std::string(x.filter), {}});
      f.pending.filters.push_back(FilterBatch{std::string(x.filter), {}});
    }
  }
  const std::size_t i = f.last_filter;
  auto& t = f.filters[i];
  const std::int64_t b = static_cast<std::int64_t>(x.index) / f.bucket_samples;
  if (t.cur && t.cur->b != b) f.flush_filter(i);
  if (!t.cur) t.cur = FiltBucket{b, 0.0, 0, false};
  if (std::isfinite(x.value_dps)) {
    t.cur->sum += x.value_dps;
    ++t.cur->n;
  }
  t.cur->flag = t.cur->flag || x.flag;
  if ((static_cast<std::int64_t>(x.index) + 1) % f.bucket_samples == 0) f.flush_filter(i);
}

void Monitor::on_table(std::span<const LiveAxis> axes) {
  auto& f = *feed_;
  for (const auto& a : axes) {
    bool found = false;
    for (auto& x : f.table)
      if (x.axis == a.axis) {
        x = a;
        found = true;
      }
    if (!found) f.table.push_back(a);
  }
  f.pending.table = f.table;
}

void Monitor::on_progress(const LiveProgress& p) {
  feed_->pending.progress = p;
}

void Monitor::on_counters(const LiveCounters& c) {
  feed_->pending.counters = c;
}

void Monitor::on_event(const LiveEvent& e) {
  auto& q = feed_->pending.events;
  q.push_back(e);
  keep_newest(q, kMaxEvents);
}

void Monitor::on_run_finished(const std::string& status, const std::string& reason) {
  auto& f = *feed_;
  f.flush_all();
  f.pending.status = std::make_pair(status, reason);
  f.hand_off(false);
}

}  // namespace fogrig::rig
