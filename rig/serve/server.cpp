// The monitor's server (server.hpp): its own thread and io_context with one acceptor (a
// connection cap, idle connections closed to make room, accept errors backed off on a timer), the
// Host check, the live state a client that connects is sent, and the update broadcast to every
// WebSocket client each period.
#include <utility>  // before Asio: GCC 12 + C++20

#include "server.hpp"

#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <boost/asio/post.hpp>
#include <boost/asio/write.hpp>

#include <cctype>
#include <cerrno>
#include <cstdio>
#include <stdexcept>

#include "fogrig/drivers/host_port.hpp"

namespace fogrig::rig {
namespace serve {

// The listen address by the one endpoint grammar (fogrig/drivers/host_port.hpp), port 0 allowed
// (a free one); `localhost` is 127.0.0.1; the host must be an IP address (a listener binds one).
tcp::endpoint parse_listen(const std::string& s) {
  drivers::HostPort hp;
  try {
    hp = drivers::parse_host_port(s, drivers::PortRule::zero_ok);
  } catch (const drivers::HostPortError& e) {
    throw std::invalid_argument(std::string("--listen: ") + e.what());
  }
  const std::string host = hp.host == "localhost" ? "127.0.0.1" : hp.host;
  boost::system::error_code ec;
  const auto addr = net::ip::make_address(host, ec);
  if (ec)
    throw std::invalid_argument("--listen: '" + host + "' is not an IP address (in '" + s + "')");
  return {addr, *hp.port};
}

std::string lower(std::string_view s) {
  std::string out(s);
  for (auto& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

void lower_thread_priority(int nice) {
  if (nice <= 0) return;
  const auto tid = static_cast<id_t>(::gettid());
  errno = 0;
  const int now = ::getpriority(PRIO_PROCESS, tid);
  if (errno == 0) (void)::setpriority(PRIO_PROCESS, tid, now + nice);
}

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

}  // namespace serve

using namespace serve;  // NOLINT: the server's parts, in this file's definitions of Impl

Monitor::Impl::Impl(net::io_context& ctx, MonitorOptions o, std::shared_ptr<Handoff> h,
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
  // HOST or HOST:PORT (an IPv6 address in brackets), by the one endpoint grammar.
  const auto hp = drivers::try_parse_host_port(lower(host_header), drivers::PortRule::optional);
  if (!hp) return false;
  std::string name = hp->host;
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

}  // namespace fogrig::rig
