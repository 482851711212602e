#pragma once
/// Sample gating against the gyro backlog (docs/plans.md "Gyro backlog").
///
/// Holds and dwells are counted in samples, and they begin on a table event (a command done, a
/// poll showing AT_RATE). The samples that arrive next were not necessarily produced after it:
/// on a starved host, or with a deep OS buffer, the serial link carries a backlog, and counting
/// from the next arrival would put the previous rate's samples into the dwell. So each sample's
/// host latency is measured against the device clock: off = arrival - device_time / speed. Its
/// minimum over the run is the latency without backlog (plus the clocks' offset); a table event
/// at host time `now` therefore happened at device time (now - min) * speed, and holds and
/// dwells count only samples from that device time on. The minimum may creep up at 100 ppm so
/// that a device clock slower than the host's does not read as a growing backlog.
///
/// Pure: host times are given as seconds of the steady clock (the runner reads the clock).
#include <cstdint>
#include <limits>
#include <optional>

namespace fogrig::rig {

class SampleGate {
 public:
  SampleGate(double rate_hz, double speed) : rate_hz_(rate_hz), speed_(speed) {}

  /// A sample produced at `device_s` (device time) arrived at host time `arrival_s`.
  void track(double arrival_s, double device_s);

  /// A backlog deep enough to report (at least 50 ms of wall time) when a gate is set.
  struct Backlog {
    std::int64_t samples = 0;
    double wall_ms = 0.0;
  };
  /// From host time `now_s` on, only samples the gyro produced from then advance the steps.
  /// Returns the backlog the gate skips when it is worth an event.
  std::optional<Backlog> gate(double now_s);

  /// True when a sample produced at `device_s` came before the current gate (a backlog's).
  [[nodiscard]] bool before(double device_s) const { return device_s < gate_device_s_; }

  /// The device time at host time `now_s` as a position on the sample index (the newest
  /// sample's index `next_index - 1` plus the device time since it); nullopt before a sample.
  [[nodiscard]] std::optional<double> position(double now_s, std::int64_t next_index) const;

  /// Of the frames lost between `prev_device_index` and `device_index` (prev+1 .. device-1,
  /// a gap), how many the gyro produced after the gate: device time went on through the gap.
  [[nodiscard]] std::int64_t counted_in_gap(std::uint64_t prev_device_index,
                                            std::uint64_t device_index) const;

 private:
  static constexpr double kLatencyCreep = 1e-4;
  static constexpr double kMaxBacklogWallS = 10.0;    // never skip more than this (wall)
  static constexpr double kBacklogEventWallS = 0.05;  // a backlog this deep is an event

  double rate_hz_, speed_;
  bool have_latency_ = false;
  double latency_min_s_ = 0.0, last_arrival_s_ = 0.0, last_device_s_ = 0.0;
  double gate_device_s_ = -std::numeric_limits<double>::infinity();
};

}  // namespace fogrig::rig
