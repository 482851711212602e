#include "rate_meter.hpp"

#include <algorithm>

namespace fogrig::drivers {

void RateMeter::add(std::uint64_t device_index, Clock::time_point arrival) {
  if (points_.empty()) {
    k0_ = device_index;
    t0_ = arrival;
  } else if (device_index <= k0_ + static_cast<std::uint64_t>(points_.back().k)) {
    return;  // not a newer frame (a read that ended inside a frame already counted)
  }
  points_.push_back({static_cast<double>(device_index - k0_),
                     std::chrono::duration<double>(arrival - t0_).count()});
}

std::chrono::duration<double> RateMeter::span() const noexcept {
  if (points_.empty()) return std::chrono::duration<double>(0.0);
  return std::chrono::duration<double>(points_.back().t);
}

std::uint64_t RateMeter::frames() const noexcept {
  return points_.empty() ? 0 : static_cast<std::uint64_t>(points_.back().k);
}

std::optional<double> RateMeter::rate_hz() const {
  if (points_.size() < 2) return std::nullopt;
  // Lower convex hull (Andrew's monotone chain; the points are sorted by k already).
  std::vector<Point> hull;
  hull.reserve(points_.size());
  const auto cross = [](const Point& o, const Point& a, const Point& b) {
    return (a.k - o.k) * (b.t - o.t) - (a.t - o.t) * (b.k - o.k);
  };
  for (const Point& p : points_) {
    while (hull.size() >= 2 && cross(hull[hull.size() - 2], hull.back(), p) <= 0.0) hull.pop_back();
    hull.push_back(p);
  }
  double mean_k = 0.0;
  for (const Point& p : points_) mean_k += p.k;
  mean_k /= static_cast<double>(points_.size());
  // The edge above the mean index (the first one reaching it, when it falls on a vertex).
  std::size_t i = 1;
  while (i + 1 < hull.size() && hull[i].k < mean_k) ++i;
  const double dk = hull[i].k - hull[i - 1].k;
  const double dt = hull[i].t - hull[i - 1].t;
  if (!(dt > 0.0) || !(dk > 0.0)) return std::nullopt;
  return dk / dt;
}

}  // namespace fogrig::drivers
