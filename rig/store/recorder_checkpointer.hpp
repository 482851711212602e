#pragma once
// The recorder's checkpointer (run_recorder.hpp): the write-ahead log is copied into the file by
// a thread of its own on its own connection, asked by the writer's commits, so that no commit
// waits for a checkpoint. Internal to rig/store.
#include <SQLiteCpp/Database.h>
#include <sqlite3.h>

#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <thread>

#include "fogrig/rig/run_recorder.hpp"

namespace fogrig::rig::store {

class RunRecorder::Checkpointer {
 public:
  /// SQLite's own automatic checkpoint threshold, restored when recording ends.
  static constexpr int kAutoCheckpointFrames = 1000;

  Checkpointer(RunStore& store, int threshold_frames);
  ~Checkpointer();
  Checkpointer(const Checkpointer&) = delete;
  Checkpointer& operator=(const Checkpointer&) = delete;

  [[nodiscard]] std::uint64_t count() const;

 private:
  // Called by SQLite on the committing thread (store mutex held): only signals.
  static int hook(void* self, sqlite3*, const char*, int frames);
  void loop();

  const int threshold_;
  RunStore& store_;
  SQLite::Database db_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  bool requested_ = false;
  bool stop_ = false;
  std::uint64_t done_ = 0;
  std::thread thread_;
};

}  // namespace fogrig::rig::store
