#pragma once
/// The web monitor: HTTP + WebSocket (Boost.Beast) on the caller's io_context, serving the
/// embedded page (live view, runs, reports), a read-only JSON API over a run database
/// (docs/monitor.md) and the live stream /api/live fed through the LiveSink interface.
///
/// Threading: construct, start, stop and call the LiveSink methods on the io_context's thread
/// (the runner's; the io_context must be run by one thread). LiveSink calls only update small
/// in-memory buffers; a 50 ms timer builds one update and hands it to every client's bounded
/// queue (drop-oldest), so a slow or dead client never slows the producer. API requests that
/// read the database run on the monitor's own worker thread, never on the io_context.
///
/// Security: binds 127.0.0.1 unless told otherwise (a non-loopback address prints a warning on
/// stderr); answers only GET (and the WebSocket upgrade of /api/live); serves only the embedded
/// page, never files; opens the database read-only through the RunStore API.
#include <chrono>
#include <cstdint>
#include <memory>
#include <span>
#include <string>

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
};

/// Counters for tests and the benchmark.
struct MonitorStats {
  std::uint64_t clients = 0;           ///< live WebSocket clients now
  std::uint64_t updates_built = 0;     ///< live updates built by the timer
  std::uint64_t messages_sent = 0;     ///< live messages written to clients
  std::uint64_t messages_dropped = 0;  ///< dropped from full client queues (oldest first)
  std::uint64_t http_requests = 0;
};

class Monitor : public LiveSink {
 public:
  /// Binds and listens now: throws std::system_error (address in use, bad address) and
  /// std::invalid_argument for a malformed `listen`.
  Monitor(boost::asio::io_context& io, MonitorOptions options);
  ~Monitor() override;
  Monitor(const Monitor&) = delete;
  Monitor& operator=(const Monitor&) = delete;

  /// Starts accepting connections and the update timer.
  void start();
  /// Closes the listener and every connection, stops the timer; the io_context may then run out
  /// of work. Idempotent; also done by the destructor.
  void stop();
  /// The bound port (useful with port 0).
  [[nodiscard]] std::uint16_t port() const;
  /// "http://HOST:PORT/".
  [[nodiscard]] std::string url() const;
  [[nodiscard]] MonitorStats stats() const;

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

 private:
  std::shared_ptr<Impl> impl_;
};

/// The run report as one self-contained HTML page (the embedded page with the run's data
/// inlined: opens without a server or network). Throws what the RunStore throws (unknown run)
/// and std::runtime_error when fogrig was built without the web page (FOGRIG_WEB=OFF).
[[nodiscard]] std::string report_html(const std::string& db_path, std::int64_t run_id);

}  // namespace fogrig::rig
