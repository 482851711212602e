// A WebSocket session per /api/live client (server.hpp): a bounded drop-oldest queue of live
// messages and a small read limit (the stream is one-way).
#include <utility>  // before Asio: GCC 12 + C++20

#include "server.hpp"

#include <algorithm>

namespace fogrig::rig::serve {

WsSession::WsSession(std::shared_ptr<Monitor::Impl> m, tcp::socket socket, ConnSlot slot)
    : m_(std::move(m)), ws_(std::move(socket)), slot_(std::move(slot)) {
  ++m_->live_clients;
}

void WsSession::start(http::request<http::string_body> req) {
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

void WsSession::send(const Message& m) {
  if (closed_ || closing_) return;
  if (queue_.size() >= std::max<std::size_t>(1, m_->opt.client_queue)) {
    queue_.pop_front();
    ++m_->stats->messages_dropped;
  }
  queue_.push_back(m);
  if (!writing_) do_write();
}

void WsSession::close_when_flushed() {
  closing_ = true;
  if (!writing_ && queue_.empty()) close();
}

void WsSession::close() {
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

void WsSession::do_read() {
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

void WsSession::do_write() {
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

}  // namespace fogrig::rig::serve
