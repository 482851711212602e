// An HTTP session per connection (server.hpp): GET only, Host and Origin checked, the page,
// /api/... answered by the bounded worker pool of api_pool.hpp and cancelled when the client goes,
// large responses streamed in chunks, and the upgrade of /api/live to a WebSocket session.
#include <utility>  // before Asio: GCC 12 + C++20

#include "server.hpp"

#include <boost/asio/post.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/http/chunk_encode.hpp>
#include <boost/beast/http/read.hpp>
#include <boost/beast/http/write.hpp>

#include <algorithm>

#include "assets.hpp"

namespace fogrig::rig::serve {

HttpSession::HttpSession(std::shared_ptr<Monitor::Impl> m, tcp::socket socket, ConnSlot slot)
    : m_(std::move(m)), stream_(std::move(socket)), slot_(std::move(slot)) {}

void HttpSession::close() {
  if (closed_) return;
  closed_ = true;
  auto keep = std::move(pending_self_);  // `this` may go with it: at the end of this call
  if (ticket_) ticket_->cancel();
  slot_.release();
  beast::error_code ec;
  stream_.socket().shutdown(tcp::socket::shutdown_both, ec);
  stream_.close();
}

void HttpSession::do_read() {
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

void HttpSession::forbid(const std::string& why) {
  ++m_->stats->forbidden;
  keep_alive_ = false;
  reply(serve::error_response(403, why));
}

void HttpSession::handle() {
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

void HttpSession::submit(const std::string& target) {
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

void HttpSession::watch_client() {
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

void HttpSession::on_api_result(serve::Response r, std::size_t worker) {
  if (closed_) return;
  ++watch_gen_;
  beast::error_code ec;
  stream_.socket().cancel(ec);  // the client watch
  auto keep = std::move(pending_self_);
  if (ticket_ && ticket_->cancelled()) return close();
  chunk_worker_ = static_cast<int>(worker);
  reply(std::move(r));
}

void HttpSession::reply(serve::Response r, bool allow_header, bool retry_after) {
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

void HttpSession::stream_chunks(serve::Response r) {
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

void HttpSession::next_piece() {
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

void HttpSession::write_piece(std::optional<std::string> piece) {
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

}  // namespace fogrig::rig::serve
