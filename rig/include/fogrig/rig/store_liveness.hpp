#pragma once
/// Liveness of a run's writer: a run left `running` is interrupted only when the process that
/// wrote it is known dead (RunStore::recover, rig/store/liveness.cpp).
#include <cstdint>
#include <string>
#include <vector>

#include "fogrig/rig/store_types.hpp"

namespace fogrig::rig::store {

/// Whether the process that wrote a run still runs.
enum class Liveness : std::uint8_t { alive, dead, unknown };
/// The calling process, as recorded in the runs it creates.
[[nodiscard]] WriterIdentity current_writer();
/// Checks /proc on this host: dead when the boot id differs, the pid is gone or a zombie, or the
/// pid's start time differs (reused); unknown for another host's process.
[[nodiscard]] Liveness writer_liveness(const WriterIdentity& w);

struct RecoverReport {
  struct Interrupted {
    RunId run_id = 0;
    std::int64_t samples = 0;  ///< committed before the writer died
    std::string reason;
  };
  std::vector<Interrupted> interrupted;  ///< marked `interrupted` now
  std::vector<RunId> still_running;      ///< their writer is alive: left alone
  std::vector<RunId> unknown_writer;     ///< written from another host: left alone
};

}  // namespace fogrig::rig::store
