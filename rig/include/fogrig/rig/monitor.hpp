#pragma once
/// The web monitor: HTTP + WebSocket (Boost.Beast), serving the embedded page (live view, runs,
/// reports), a read-only JSON API over a run database (docs/monitor.md) and the live stream
/// /api/live fed through the LiveSink interface.
///
/// Threading: the server has its own thread and io_context, and its API workers their own
/// threads (at a lower priority, `thread_nice`), so nothing a client does runs on the caller's
/// (the runner's) io_context. Construct, start, stop, destroy the Monitor and call the LiveSink
/// methods on the caller's io_context thread (run by one thread). LiveSink calls only update
/// small in-memory buckets there; every update period they are handed to the server through a
/// bounded buffer guarded by a lock the caller only ever *tries* (never waits on): when the
/// server holds it, the hand-off is retried at the next period, and when the server falls behind
/// the oldest buckets are dropped (counted). The server builds one update per period and hands
/// it to every client's bounded queue (drop-oldest), so a slow or dead client never slows the
/// producer.
///
/// Limits (docs/monitor.md, "Limits"): at most `max_connections` connections (an idle one is
/// closed to make room, else a 503), accept errors (EMFILE, ENFILE) back off on a timer, at most
/// `max_queued_requests` queued API requests of each kind (then 503), a dedicated worker for small
/// requests, requests of clients that have gone are dropped (or their query interrupted), client
/// WebSocket messages at most `ws_read_message_max` bytes.
///
/// Security: binds 127.0.0.1 unless told otherwise (a non-loopback address prints a warning on
/// stderr); answers only requests whose Host is a loopback name or address, the listen address or
/// one of `allowed_hosts`, and only same-origin requests from browsers (403 otherwise: DNS
/// rebinding, cross-site WebSocket hijacking); answers only GET (and the WebSocket upgrade of
/// /api/live); serves only the embedded page, never files; opens the database read-only through
/// the RunStore API.
#include <chrono>
#include <cstdint>
#include <functional>
#include <future>
#include <memory>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "fogrig/rig/live_feed.hpp"

namespace boost::asio {
class io_context;
}

namespace fogrig::rig {

struct MonitorOptions {
  /// "HOST:PORT" (IPv4, or "[v6]:PORT"); port 0 picks a free one (see Monitor::port()).
  std::string listen = "127.0.0.1:8080";
  /// Run database for /api/runs...; opened on first use (it may not exist yet at start).
  std::string db_path = "fogrig.db";
  std::chrono::milliseconds update_period{50};  ///< live update period (about 20/s)
  std::size_t client_queue = 32;     ///< live messages queued per client, then drop-oldest
  double history_s = 60.0;           ///< live history sent to a client that connects
  double live_points_per_s = 100.0;  ///< live raw buckets per second (min/max each)

  // ---- limits (docs/monitor.md, "Limits") ----
  std::size_t max_connections = 64;        ///< open connections (HTTP and WebSocket) at most
  std::size_t max_live_clients = 32;       ///< of which WebSocket clients at most
  std::size_t api_workers = 2;             ///< workers for big API requests (+1 for small ones)
  std::size_t max_queued_requests = 32;    ///< queued API requests per kind, then 503
  std::size_t ws_read_message_max = 1024;  ///< bytes a client's WebSocket message may have
  std::chrono::milliseconds accept_backoff_min{20};  ///< first wait after an accept error
  std::chrono::milliseconds accept_backoff_max{1000};
  /// Added to the nice value of the server's and the workers' threads (Linux: per thread), so
  /// a busy monitor takes CPU from the acquisition last. 0 leaves them at the caller's.
  int thread_nice = 10;
  /// Host names (besides loopback names and addresses and the listen address) that requests may
  /// carry in their Host header, e.g. the bench PC's name when listening on the LAN.
  std::vector<std::string> allowed_hosts;
};

/// Counters for tests, the benchmark and GET /api/monitor.
struct MonitorStats {
  std::uint64_t clients = 0;           ///< live WebSocket clients now
  std::uint64_t updates_built = 0;     ///< live updates built by the timer
  std::uint64_t messages_sent = 0;     ///< live messages written to clients
  std::uint64_t messages_dropped = 0;  ///< dropped from full client queues (oldest first)
  std::uint64_t http_requests = 0;
  std::uint64_t connections = 0;             ///< open now (HTTP and WebSocket)
  std::uint64_t accept_attempts = 0;         ///< accept calls made
  std::uint64_t accept_errors = 0;           ///< of which failed (EMFILE, ENFILE, ...)
  std::uint64_t connections_evicted = 0;     ///< idle connections closed to make room
  std::uint64_t connections_refused = 0;     ///< answered 503 at the connection cap
  std::uint64_t forbidden = 0;               ///< 403: Host or Origin not allowed
  std::uint64_t ws_too_big = 0;              ///< WebSocket clients closed for a message too big
  std::uint64_t requests_run = 0;            ///< API requests (and export pieces) run to the end
  std::uint64_t requests_refused = 0;        ///< API requests answered 503: queue full
  std::uint64_t requests_dropped = 0;        ///< API requests of clients gone, never run
  std::uint64_t requests_interrupted = 0;    ///< API requests whose client went while they ran
  std::uint64_t requests_queued = 0;         ///< API requests queued now
  std::uint64_t live_handoffs_deferred = 0;  ///< producer hand-offs retried (server held the lock)
  std::uint64_t live_buckets_dropped = 0;    ///< live buckets dropped: the server fell behind
};

class Monitor : public LiveSink {
 public:
  /// Binds and listens now: throws std::system_error (address in use, bad address) and
  /// std::invalid_argument for a malformed `listen`.
  Monitor(boost::asio::io_context& io, MonitorOptions options);
  ~Monitor() override;
  Monitor(const Monitor&) = delete;
  Monitor& operator=(const Monitor&) = delete;

  /// Starts the server thread (accepting connections, the update timer) and the hand-off timer
  /// on the caller's io_context.
  void start();
  /// Hands the last live data over, closes the listener and every connection (live clients get
  /// what was queued for them, for at most 250 ms), drops queued API work and interrupts running
  /// work; does not wait for it (the destructor does, briefly). The caller's io_context may then
  /// run out of work. Idempotent; also done by the destructor.
  void stop();
  /// The bound port (useful with port 0).
  [[nodiscard]] std::uint16_t port() const;
  /// "http://HOST:PORT/".
  [[nodiscard]] std::string url() const;
  /// Thread-safe.
  [[nodiscard]] MonitorStats stats() const;
  /// Runs fn on the server's thread (tests: a stalled server must not stall the producer).
  void post_to_server(std::function<void()> fn);

  // LiveSink: cheap, never block (see live_feed.hpp).
  void on_run_started(const LiveRunInfo& info) override;
  void on_sample(const LiveSample& s) override;
  void on_filtered(const LiveFiltered& f) override;
  void on_table(std::span<const LiveAxis> axes) override;
  void on_progress(const LiveProgress& p) override;
  void on_counters(const LiveCounters& c) override;
  void on_event(const LiveEvent& e) override;
  void on_run_finished(const std::string& status, const std::string& reason) override;

  class Impl;
  class Feed;

 private:
  std::unique_ptr<boost::asio::io_context> server_io_;  ///< outlives impl_ (see ~Monitor)
  std::shared_ptr<Impl> impl_;
  std::shared_ptr<Feed> feed_;
  std::thread thread_;      ///< the server's
  std::future<void> done_;  ///< ready when the server thread's io_context has run out of work
  bool stopping_ = false;
};

/// The run report as one self-contained HTML page (the embedded page with the run's data
/// inlined: opens without a server or network). Throws what the RunStore throws (unknown run)
/// and std::runtime_error when fogrig was built without the web page (FOGRIG_WEB=OFF).
[[nodiscard]] std::string report_html(const std::string& db_path, std::int64_t run_id);

}  // namespace fogrig::rig
