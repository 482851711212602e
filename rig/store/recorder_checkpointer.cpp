#include "recorder_checkpointer.hpp"

#include <SQLiteCpp/Exception.h>
#include <SQLiteCpp/Statement.h>

namespace fogrig::rig::store {

RunRecorder::Checkpointer::Checkpointer(RunStore& store, int threshold_frames)
    : threshold_(threshold_frames),
      store_(store),
      db_(store.path(), SQLite::OPEN_READWRITE | SQLite::OPEN_NOMUTEX, 5000) {
  {
    // Replaces the automatic checkpoint on the store's connection with a request to us.
    std::lock_guard lk(store_.mutex_);
    sqlite3_wal_hook(store_.db_->getHandle(), &Checkpointer::hook, this);
  }
  thread_ = std::thread([this] { loop(); });
}

RunRecorder::Checkpointer::~Checkpointer() {
  {
    std::lock_guard lk(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  thread_.join();
  std::lock_guard lk(store_.mutex_);
  sqlite3_wal_autocheckpoint(store_.db_->getHandle(), kAutoCheckpointFrames);  // back to SQLite's
}

std::uint64_t RunRecorder::Checkpointer::count() const {
  std::lock_guard lk(mutex_);
  return done_;
}

int RunRecorder::Checkpointer::hook(void* self, sqlite3*, const char*, int frames) {
  auto* c = static_cast<Checkpointer*>(self);
  if (frames >= c->threshold_) {
    {
      std::lock_guard lk(c->mutex_);
      c->requested_ = true;
    }
    c->cv_.notify_one();
  }
  return SQLITE_OK;
}

void RunRecorder::Checkpointer::loop() {
  std::unique_lock lk(mutex_);
  for (;;) {
    cv_.wait(lk, [&] { return stop_ || requested_; });
    if (stop_) return;
    requested_ = false;
    lk.unlock();
    // PASSIVE: copies what it can without blocking the writer or readers; a busy file is
    // simply tried again at the next request. (Through SQL: with Debian's SQLite 3.40 the C
    // call sqlite3_wal_checkpoint_v2() on this connection reported "not in WAL mode", -1.)
    bool copied = false;
    try {
      SQLite::Statement q(db_, "PRAGMA wal_checkpoint(PASSIVE)");
      copied = q.executeStep() && q.getColumn(2).getInt() > 0;  // busy, log frames, copied
    } catch (const SQLite::Exception&) {
      // e.g. SQLITE_BUSY: the next commit asks again
    }
    lk.lock();
    if (copied) ++done_;
  }
}

}  // namespace fogrig::rig::store
