#pragma once
// The monitor's API workers (docs/monitor.md, "Limits"): a bounded number of threads, each with
// its own read-only Api (its own SQLite connection), and a bounded queue per kind of request, so
// that a burst of big requests (/samples, the CSV export, the analyses) can neither grow memory
// without bound nor make a small one (/api/runs, /api/runs/{id}) wait behind them: one worker
// answers only small requests, the others take small ones first. Work whose client has gone is
// dropped before it starts, and the query of work already running is interrupted.
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "api.hpp"

namespace fogrig::rig::serve {

/// The kind of a request: `light` is /api/runs and /api/runs/{id} (a few index lookups);
/// everything else under /api/ is `heavy`.
enum class Work : std::uint8_t { light, heavy };
[[nodiscard]] Work classify(std::string_view target);

/// One queued request's handle. The connection keeps it and cancels it when its client goes.
class Ticket {
 public:
  /// Abandons the work: it is dropped if it has not started; its query is interrupted if it
  /// runs. Thread-safe, idempotent.
  void cancel() noexcept;
  [[nodiscard]] bool cancelled() const noexcept;

 private:
  friend class ApiPool;
  mutable std::mutex m_;
  bool cancelled_ = false;
  Api* running_on_ = nullptr;  ///< the Api running it now, guarded by m_
};

struct ApiPoolOptions {
  std::string db_path;
  std::size_t heavy_workers = 2;  ///< plus one worker for light requests only
  std::size_t max_queued = 32;    ///< queued (not running) requests per kind; more are refused
  int nice = 0;                   ///< added to the workers' nice value (Linux, per thread)
};

struct ApiPoolStats {
  std::uint64_t run = 0;          ///< requests (and export pieces) run to their end
  std::uint64_t refused = 0;      ///< refused because the queue of their kind was full
  std::uint64_t dropped = 0;      ///< cancelled before they started: never run
  std::uint64_t interrupted = 0;  ///< cancelled while running (their query interrupted)
  std::uint64_t queued = 0;       ///< queued now
};

class ApiPool {
 public:
  /// fn(api, worker): runs on worker `worker` with that worker's Api; must not throw.
  using Fn = std::function<void(Api&, std::size_t)>;

  explicit ApiPool(ApiPoolOptions o);
  ~ApiPool();
  ApiPool(const ApiPool&) = delete;
  ApiPool& operator=(const ApiPool&) = delete;

  /// Queues fn. `pin` >= 0 runs it on that worker (the next piece of a streamed body made by
  /// that worker's Api; not bounded by max_queued, a stream has one piece in flight). Returns
  /// false, without queueing, when the queue of its kind is full or the pool is stopping.
  bool submit(Work kind, std::shared_ptr<Ticket> ticket, Fn fn, int pin = -1);
  /// Stops taking work, drops what is queued, interrupts what runs; does not wait.
  void stop() noexcept;
  /// stop(), then joins the workers (a job in C++ code, not in a query, runs to its end).
  void join();
  [[nodiscard]] ApiPoolStats stats() const;

 private:
  struct Job {
    std::shared_ptr<Ticket> ticket;
    Fn fn;
  };
  struct Worker {
    explicit Worker(const std::string& db) : api(db) {}
    Api api;
    std::deque<Job> pinned;
    Ticket* current = nullptr;  ///< guarded by m_
    std::thread thread;
  };
  void work(std::size_t i);
  static void purge(std::deque<Job>& q, std::uint64_t& dropped);

  ApiPoolOptions opt_;
  mutable std::mutex m_;
  std::condition_variable cv_;
  std::deque<Job> light_, heavy_;
  std::vector<std::unique_ptr<Worker>> workers_;  ///< [0]: light only
  bool stopping_ = false;
  ApiPoolStats stats_;
};

}  // namespace fogrig::rig::serve
