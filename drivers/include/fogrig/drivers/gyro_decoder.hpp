#pragma once
/// Decoding gyro frames without a port: the drivers' frame parser for a capture file
/// (`fogrig decode`) or a self-check, with the same readings and counters as the live driver
/// (SerialGyroscope). The frame is a description's (docs/devices.md; null: the shipped
/// kvh-format-a); the rig sees neutral readings only.
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>

#include "fogrig/devices/frame_format.hpp"
#include "fogrig/drivers/gyroscope.hpp"

namespace fogrig::drivers {

class GyroDecoder {
 public:
  /// `link`: the data rate and (when the description has them) rotfmt / tempunits, as
  /// GyroOptions::link; `rate_channel`: the channel GyroReading::rate() returns.
  GyroDecoder(std::shared_ptr<const devices::FrameFormat> format,
              const protocols::kvh::LinkConfig& link, std::size_t rate_channel = 0);
  ~GyroDecoder();
  GyroDecoder(const GyroDecoder&) = delete;
  GyroDecoder& operator=(const GyroDecoder&) = delete;

  using Sink = std::function<void(const GyroReading&)>;
  /// Feeds one chunk received at `arrival`; `sink` gets every good frame, in order (device
  /// index and time counted from the first frame, missed frames included).
  void feed(std::span<const std::uint8_t> bytes, Timestamp arrival, const Sink& sink);
  [[nodiscard]] const GyroLinkCounters& counters() const noexcept;
  [[nodiscard]] const devices::FrameFormat& format() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace fogrig::drivers
