#pragma once
/// Gyro frames driven by a loaded description (devices::FrameFormat, docs/devices.md): the
/// streaming parser the drivers feed (scan for sync, need the whole frame, check the checksum,
/// on a bad checksum drop one byte and rescan; count resyncs, checksum failures, sequence gaps
/// and missed frames with the description's wrap, invalid frames; flag the first frames after a
/// configuration change suspect) and the encoder the mock streams with.
///
/// With drivers/descriptions/gyros/kvh-format-a.toml it behaves exactly as the hand-written
/// kvh::FrameParser / kvh::encode (tests/protocols/described_frame_test.cpp).
/// Pure: no I/O, no clock (the caller passes each chunk's arrival time).
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "fogrig/devices/frame_format.hpp"
#include "fogrig/devices/readings.hpp"

namespace fogrig::protocols::desc {

/// The checksum of `bytes` (the value a frame carries), zero-extended.
[[nodiscard]] std::uint32_t checksum(devices::ChecksumKind kind,
                                     std::span<const std::uint8_t> bytes) noexcept;
/// Whether the record `bytes` (at least c.at + size long) carries the checksum of its covered bytes.
[[nodiscard]] bool checksum_ok(const devices::Checksum& c, std::span<const std::uint8_t> bytes) noexcept;
/// Writes the checksum of the covered bytes into `bytes` at c.at.
void put_checksum(const devices::Checksum& c, std::span<std::uint8_t> bytes) noexcept;

/// What the host assumes the device sends: its data rate and the value of each setting.
struct FrameConfig {
  double rate_hz = 1000.0;
  std::vector<std::size_t> settings;  ///< value index per FrameFormat::settings

  /// The description's defaults (default_hz, each setting's default).
  [[nodiscard]] static FrameConfig defaults(const devices::FrameFormat& f);
  /// Sets a setting by name and value; false when either is unknown.
  bool set(const devices::FrameFormat& f, std::string_view setting, std::string_view value);
  /// The value of a setting, "" when unknown.
  [[nodiscard]] std::string_view value(const devices::FrameFormat& f, std::string_view setting) const;
  friend bool operator==(const FrameConfig&, const FrameConfig&) = default;
};

/// Line budget of a free-running stream: frame length x bits per byte x rate.
struct LinkBudget {
  double bits_per_s = 0.0;
  double utilisation = 0.0;  ///< bits_per_s / baud
  bool feasible = false;     ///< utilisation <= 1 and the rate within [min_hz, max_hz]
};
[[nodiscard]] LinkBudget link_budget(const devices::FrameFormat& f, double rate_hz, unsigned baud) noexcept;

/// A raw channel field -> deg/s; a temperature field -> degC (the conversions of a config).
[[nodiscard]] double channel_to_dps(const devices::FrameFormat& f, std::size_t channel,
                                    double raw, const FrameConfig& cfg) noexcept;
/// deg/s -> the channel field's value (unrounded; the encoder rounds and saturates).
[[nodiscard]] double dps_to_channel(const devices::FrameFormat& f, std::size_t channel,
                                    double rate_dps, const FrameConfig& cfg) noexcept;

class FrameParser {
 public:
  FrameParser(std::shared_ptr<const devices::FrameFormat> format, FrameConfig cfg);
  explicit FrameParser(std::shared_ptr<const devices::FrameFormat> format);

  [[nodiscard]] const devices::FrameFormat& format() const noexcept { return *fmt_; }
  /// Changes how fields are interpreted and flags the next suspect_after_config frames suspect.
  void set_config(const FrameConfig& cfg);
  [[nodiscard]] const FrameConfig& config() const noexcept { return cfg_; }
  /// Flags the next `n` good frames suspect.
  void mark_suspect(unsigned n) noexcept { suspect_left_ = n; }
  void mark_suspect() noexcept { suspect_left_ = fmt_->suspect_after_config; }

  /// Feeds one chunk received at `arrival`; calls `sink(const devices::FrameSample&)` per good
  /// frame, in order.
  template <class Sink>
  void feed(std::span<const std::uint8_t> chunk, std::chrono::steady_clock::time_point arrival,
            Sink&& sink) {
    append(chunk);
    std::size_t pos = 0;
    devices::FrameSample s;
    while (next(pos, arrival, s)) sink(static_cast<const devices::FrameSample&>(s));
    consume(pos);
  }
  /// Appends the samples to `out`; returns how many were added.
  std::size_t feed(std::span<const std::uint8_t> chunk,
                   std::chrono::steady_clock::time_point arrival,
                   std::vector<devices::FrameSample>& out);

  [[nodiscard]] const devices::FrameCounters& counters() const noexcept { return counters_; }
  /// Bytes held back, waiting for the rest of a frame (less than one frame).
  [[nodiscard]] std::size_t pending() const noexcept { return buf_.size(); }
  /// Forgets buffered bytes, counters and the sequence history; the configuration is kept.
  void reset() noexcept;
  /// Forgets buffered bytes and the last sequence only (a link closed and reopened): the next
  /// frame starts a new history.
  void restart_stream() noexcept;

 private:
  void append(std::span<const std::uint8_t> chunk);
  bool next(std::size_t& pos, std::chrono::steady_clock::time_point arrival, devices::FrameSample& s);
  void consume(std::size_t pos);

  std::shared_ptr<const devices::FrameFormat> fmt_;
  FrameConfig cfg_;
  std::vector<std::uint8_t> buf_;
  devices::FrameCounters counters_;
  unsigned suspect_left_ = 0;
  bool have_seq_ = false;
  std::uint64_t last_seq_ = 0;
  std::uint64_t device_frames_ = 0;
  bool have_time_ = false;
  std::uint64_t last_time_raw_ = 0;
  std::uint64_t time_unwrapped_ = 0;
};

/// What the encoder writes into a frame.
struct FrameValues {
  std::array<double, devices::kMaxChannels> rate_dps{};  ///< per channel [deg/s]
  double temperature_c = 0.0;
  std::uint64_t sequence = 0;  ///< written modulo the sequence's modulo
  double device_time_s = 0.0;  ///< written modulo the clock's wrap
  /// The status field as sent; nullopt: composed from `valid` and `channel_valid` (every
  /// validity bit in its good state when valid, in its bad state when not).
  std::optional<std::uint64_t> status;
  bool valid = true;
  std::array<bool, devices::kMaxChannels> channel_valid{true, true, true};
};

class FrameEncoder {
 public:
  FrameEncoder(std::shared_ptr<const devices::FrameFormat> format, FrameConfig cfg);
  explicit FrameEncoder(std::shared_ptr<const devices::FrameFormat> format);
  [[nodiscard]] const devices::FrameFormat& format() const noexcept { return *fmt_; }
  [[nodiscard]] const FrameConfig& config() const noexcept { return cfg_; }
  void set_config(const FrameConfig& cfg) { cfg_ = cfg; }
  /// One frame: sync, the described fields (integers rounded and saturated, NaN as 0), every
  /// other byte 0, the checksum. `out` must hold format().length bytes.
  void encode(const FrameValues& v, std::span<std::uint8_t> out) const noexcept;
  [[nodiscard]] std::vector<std::uint8_t> encode(const FrameValues& v) const;

 private:
  std::shared_ptr<const devices::FrameFormat> fmt_;
  FrameConfig cfg_;
};

}  // namespace fogrig::protocols::desc
