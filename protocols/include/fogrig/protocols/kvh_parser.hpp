#pragma once
/// Streaming parser of KVH Format A frames (docs/protocols.md §1, "Parser rules").
/// Takes arbitrary byte chunks (split anywhere, including inside the header) and yields samples.
/// Pure: the caller passes the host arrival time of each chunk; the parser never reads a clock.
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "fogrig/protocols/kvh_frame.hpp"

namespace fogrig::protocols::kvh {

/// One good (CRC-checked) frame, converted.
struct GyroSample {
  std::chrono::steady_clock::time_point arrival{};  ///< host monotonic time of the chunk that completed it
  std::uint64_t index = 0;         ///< good frames before this one since reset()
  std::uint64_t device_index = 0;  ///< frames the device sent before this one (index + missed so far)
  std::uint8_t sequence = 0;       ///< device sequence 0..127
  std::uint8_t status = 0;         ///< raw status byte
  bool valid = false;              ///< status bit 2 (Z valid)
  bool suspect = false;            ///< one of the first frames after a configuration change
  std::uint32_t missed_before = 0; ///< frames missing between the previous good frame and this one
  double temperature_c = 0.0;      ///< [degC]
  double rate_dps = 0.0;           ///< rotation value converted to [deg/s] per LinkConfig
  float raw_z = 0.0f;              ///< Z as sent

  /// Device time [s] rebuilt from the sequence: device_index / rate_hz. Monotonic even when the
  /// host is late, and it counts missed frames.
  [[nodiscard]] double device_time_s(double rate_hz) const noexcept {
    return static_cast<double>(device_index) / rate_hz;
  }
};

/// Link health counters. Invariant: bytes == 36*frames + resync_bytes + pending()
/// (the byte dropped after each CRC failure is counted as resync).
struct ParserCounters {
  std::uint64_t bytes = 0;         ///< bytes fed
  std::uint64_t frames = 0;        ///< good frames (header + CRC ok), valid or not
  std::uint64_t crc_errors = 0;    ///< candidate frames (header found) whose CRC failed
  std::uint64_t resync_bytes = 0;  ///< bytes skipped while hunting for a header
  std::uint64_t seq_gaps = 0;      ///< discontinuities in the sequence (127 -> 0 is none)
  std::uint64_t missed = 0;        ///< frames missed, summed over the gaps
  std::uint64_t invalid = 0;       ///< good frames with status bit 2 clear
  std::uint64_t suspect = 0;       ///< frames flagged suspect after a configuration change

  friend bool operator==(const ParserCounters&, const ParserCounters&) = default;
};

/// `frames=N crc_errors=N resync_bytes=N seq_gaps=N missed=N invalid=N` (the summary line of
/// `fogrig decode` and `fogrig gyro stream`; a contract for users' scripts).
[[nodiscard]] std::string format_summary(const ParserCounters& c);

/// Frames flagged suspect after a configuration change (docs/protocols.md §1).
inline constexpr unsigned kSuspectFramesAfterConfig = 2;

class FrameParser {
 public:
  explicit FrameParser(LinkConfig cfg = {}) : cfg_(cfg) {}

  /// Changes how Z and the temperature are interpreted, and flags the next
  /// kSuspectFramesAfterConfig good frames suspect.
  void set_config(const LinkConfig& cfg);
  [[nodiscard]] const LinkConfig& config() const noexcept { return cfg_; }
  /// Flags the next `n` good frames suspect (e.g. after the device was reconfigured).
  void mark_suspect(unsigned n = kSuspectFramesAfterConfig) noexcept { suspect_left_ = n; }

  /// Feeds one chunk received at `arrival`; calls `sink(const GyroSample&)` per good frame, in order.
  template <class Sink>
  void feed(std::span<const std::uint8_t> chunk, std::chrono::steady_clock::time_point arrival,
            Sink&& sink) {
    append(chunk);
    std::size_t pos = 0;
    GyroSample s;
    while (next(pos, arrival, s)) sink(static_cast<const GyroSample&>(s));
    consume(pos);
  }
  /// Convenience: appends the samples to `out`; returns how many were added.
  std::size_t feed(std::span<const std::uint8_t> chunk,
                   std::chrono::steady_clock::time_point arrival, std::vector<GyroSample>& out);

  [[nodiscard]] const ParserCounters& counters() const noexcept { return counters_; }
  /// Bytes held back, waiting for the rest of a frame (at most 35).
  [[nodiscard]] std::size_t pending() const noexcept { return buf_.size(); }
  /// Forgets buffered bytes, counters and the sequence history (e.g. after a reconnect the
  /// caller keeps its own totals). The configuration is kept.
  void reset() noexcept;
  /// Forgets buffered bytes and the last sequence only (a link that was closed and reopened):
  /// the next frame starts a new history and the gap across the outage is the caller's to report.
  void restart_stream() noexcept;

 private:
  void append(std::span<const std::uint8_t> chunk);
  // Scans buf_ from pos; on a good frame fills s, advances pos past it, returns true.
  bool next(std::size_t& pos, std::chrono::steady_clock::time_point arrival, GyroSample& s);
  void consume(std::size_t pos);

  LinkConfig cfg_;
  std::vector<std::uint8_t> buf_;
  ParserCounters counters_;
  unsigned suspect_left_ = 0;
  bool have_seq_ = false;
  std::uint8_t last_seq_ = 0;
  std::uint64_t device_frames_ = 0;  // frames the device sent (good + missed) so far
};

}  // namespace fogrig::protocols::kvh
