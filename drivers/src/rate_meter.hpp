#pragma once
// The frame rate of a stream, measured from the host arrival times of its reads (private to
// drivers/src; SerialGyroscope owns one). docs/drivers.md, "Checking the data rate".
//
// KVH Format A carries no device time, only a 7-bit sequence, so the rate comes from the host
// clock. A frame waits in the OS buffer (and, on a loaded host, in a late read) before it is
// timed, never the other way: every (frame index k, arrival t_k) lies on or above the line
// t = t0 + k / rate of a delay-free stream. The last frame of a read is the one that waited least
// in it, so only read ends are kept. Their lower convex hull follows that line wherever the host
// was prompt at least once; the hull edge above the mean index is the line that lies below every
// point with the least total distance to them (the linear-programming skew estimate of Moon,
// Skelly and Towsley, "Estimation and removal of clock skew from network delay measurements",
// IEEE INFOCOM 1999). A burst (a starved reader, a USB adapter's 16 ms packets, a mock catching
// up) only lifts points off the line; it does not bend it, unlike a count over the span, which a
// late first or last read shifts directly.
#include <chrono>
#include <cstdint>
#include <optional>
#include <vector>

namespace fogrig::drivers {

class RateMeter {
 public:
  using Clock = std::chrono::steady_clock;

  /// Forgets every point (a new window).
  void reset() { points_.clear(); }
  /// One read's last frame: its device index (frames the device sent before it, missed ones
  /// included) and the read's host arrival time. Points must come in index order.
  void add(std::uint64_t device_index, Clock::time_point arrival);

  [[nodiscard]] std::size_t points() const noexcept { return points_.size(); }
  /// Host time between the first and the last point.
  [[nodiscard]] std::chrono::duration<double> span() const noexcept;
  /// Frames between the first and the last point.
  [[nodiscard]] std::uint64_t frames() const noexcept;
  /// Frames per host second; nullopt with fewer than two points (or no time between them).
  [[nodiscard]] std::optional<double> rate_hz() const;

 private:
  struct Point {
    double k;  // frames since the first point
    double t;  // seconds since the first point
  };
  std::vector<Point> points_;
  std::uint64_t k0_ = 0;
  Clock::time_point t0_{};
};

}  // namespace fogrig::drivers
