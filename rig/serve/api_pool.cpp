#include "api_pool.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>

namespace fogrig::rig::serve {

Work classify(std::string_view target) {
  const auto path = target.substr(0, target.find('?'));
  constexpr std::string_view runs = "/api/runs";
  if (path == runs || path == "/api/runs/") return Work::light;
  if (path.size() > runs.size() + 1 && path.substr(0, runs.size() + 1) == "/api/runs/") {
    const auto id = path.substr(runs.size() + 1);
    if (std::all_of(id.begin(), id.end(), [](char c) { return c >= '0' && c <= '9'; }))
      return Work::light;
  }
  return Work::heavy;
}

void Ticket::cancel() noexcept {
  std::lock_guard l(m_);
  if (cancelled_) return;
  cancelled_ = true;
  if (running_on_) running_on_->interrupt();
}

bool Ticket::cancelled() const noexcept {
  std::lock_guard l(m_);
  return cancelled_;
}

ApiPool::ApiPool(ApiPoolOptions o) : opt_(std::move(o)) {
  const std::size_t n = 1 + std::max<std::size_t>(1, opt_.heavy_workers);
  for (std::size_t i = 0; i < n; ++i) workers_.push_back(std::make_unique<Worker>(opt_.db_path));
  try {
    for (std::size_t i = 0; i < n; ++i) workers_[i]->thread = std::thread([this, i] { work(i); });
  } catch (...) {
    join();
    throw;
  }
}

ApiPool::~ApiPool() {
  join();
}

void ApiPool::purge(std::deque<Job>& q, std::uint64_t& dropped) {
  const auto before = q.size();
  std::erase_if(q, [](const Job& j) { return j.ticket && j.ticket->cancelled(); });
  dropped += before - q.size();
}

bool ApiPool::submit(Work kind, std::shared_ptr<Ticket> ticket, Fn fn, int pin) {
  {
    std::lock_guard l(m_);
    if (stopping_) return false;
    if (pin >= 0 && static_cast<std::size_t>(pin) < workers_.size()) {
      workers_[static_cast<std::size_t>(pin)]->pinned.push_back({std::move(ticket), std::move(fn)});
    } else {
      auto& q = kind == Work::light ? light_ : heavy_;
      if (q.size() >= opt_.max_queued) purge(q, stats_.dropped);  // clients gone since
      if (q.size() >= opt_.max_queued) {
        ++stats_.refused;
        return false;
      }
      q.push_back({std::move(ticket), std::move(fn)});
    }
    ++stats_.queued;
  }
  cv_.notify_all();
  return true;
}

void ApiPool::stop() noexcept {
  {
    std::lock_guard l(m_);
    stopping_ = true;
    auto drop = [&](std::deque<Job>& q) {
      stats_.dropped += q.size();
      stats_.queued -= std::min<std::uint64_t>(stats_.queued, q.size());
      q.clear();
    };
    drop(light_);
    drop(heavy_);
    for (auto& w : workers_) {
      drop(w->pinned);
      if (w->current) w->current->cancel();  // lock order: m_, then the ticket's
    }
  }
  cv_.notify_all();
}

void ApiPool::join() {
  stop();
  for (auto& w : workers_)
    if (w->thread.joinable()) w->thread.join();
}

ApiPoolStats ApiPool::stats() const {
  std::lock_guard l(m_);
  return stats_;
}

void ApiPool::work(std::size_t i) {
  Worker& w = *workers_[i];
  if (opt_.nice > 0) {
    // Per-thread nice (Linux): the acquisition's threads keep precedence over database work.
    const auto tid = static_cast<id_t>(::gettid());
    errno = 0;
    const int now = ::getpriority(PRIO_PROCESS, tid);
    if (errno == 0) (void)::setpriority(PRIO_PROCESS, tid, now + opt_.nice);
  }
  for (;;) {
    Job job;
    {
      std::unique_lock l(m_);
      cv_.wait(l, [&] {
        return stopping_ || !w.pinned.empty() || !light_.empty() || (i > 0 && !heavy_.empty());
      });
      if (stopping_) return;
      // Its own stream pieces first, then small requests, then (not worker 0) big ones.
      auto& q = !w.pinned.empty() ? w.pinned : !light_.empty() ? light_ : heavy_;
      job = std::move(q.front());
      q.pop_front();
      --stats_.queued;
      w.current = job.ticket.get();
    }
    bool run = true;
    if (job.ticket) {
      std::lock_guard t(job.ticket->m_);
      run = !job.ticket->cancelled_;
      if (run) {
        w.api.clear_interrupt();  // before running_on_ is set: a cancel from now on sticks
        job.ticket->running_on_ = &w.api;
      }
    }
    if (run && !job.ticket) w.api.clear_interrupt();
    if (run) {
      try {
        job.fn(w.api, i);
      } catch (...) {  // Fn must not throw; a bug here must not end the worker
      }
    }
    bool cancelled = false;
    if (job.ticket) {
      std::lock_guard t(job.ticket->m_);
      job.ticket->running_on_ = nullptr;
      cancelled = job.ticket->cancelled_;
    }
    {
      std::lock_guard l(m_);
      w.current = nullptr;
      if (!run)
        ++stats_.dropped;
      else if (cancelled)
        ++stats_.interrupted;
      else
        ++stats_.run;
    }
    job = {};  // release what the job holds outside the lock
  }
}

}  // namespace fogrig::rig::serve
