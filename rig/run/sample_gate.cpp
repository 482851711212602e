#include "sample_gate.hpp"

#include <algorithm>
#include <cmath>

namespace fogrig::rig {

void SampleGate::track(double arrival_s, double device_s) {
  const double off = arrival_s - device_s / speed_;
  if (!have_latency_ || device_s < last_device_s_) {
    // First sample, or the device time restarted: nothing before it is comparable.
    latency_min_s_ = off;
    gate_device_s_ = -std::numeric_limits<double>::infinity();
    have_latency_ = true;
  } else {
    latency_min_s_ = std::min(latency_min_s_ + kLatencyCreep * (arrival_s - last_arrival_s_), off);
  }
  last_arrival_s_ = arrival_s;
  last_device_s_ = device_s;
}

std::optional<SampleGate::Backlog> SampleGate::gate(double now_s) {
  if (!have_latency_) return std::nullopt;
  const double est = (now_s - latency_min_s_) * speed_;
  gate_device_s_ = std::min(est, last_device_s_ + kMaxBacklogWallS * speed_);
  // Samples produced before now and not yet here (the newest one arrived is not late).
  const double behind_s = gate_device_s_ - last_device_s_ - 1.0 / rate_hz_;
  if (behind_s / speed_ < kBacklogEventWallS) return std::nullopt;
  return Backlog{static_cast<std::int64_t>(std::floor(behind_s * rate_hz_)),
                 behind_s / speed_ * 1e3};
}

std::optional<double> SampleGate::position(double now_s, std::int64_t next_index) const {
  if (!have_latency_ || next_index == 0) return std::nullopt;
  const double device_now = (now_s - latency_min_s_) * speed_;
  return static_cast<double>(next_index - 1) + (device_now - last_device_s_) * rate_hz_;
}

std::int64_t SampleGate::counted_in_gap(std::uint64_t prev_device_index,
                                        std::uint64_t device_index) const {
  const auto gate_index = std::isfinite(gate_device_s_)
                              ? static_cast<std::int64_t>(std::ceil(gate_device_s_ * rate_hz_))
                              : std::numeric_limits<std::int64_t>::min();
  const auto first_missing = static_cast<std::int64_t>(prev_device_index + 1);
  const auto dev = static_cast<std::int64_t>(device_index);
  return std::max<std::int64_t>(0, dev - std::max(first_missing, gate_index));
}

}  // namespace fogrig::rig
