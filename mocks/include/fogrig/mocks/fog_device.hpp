#pragma once
/// The simulated gyro as a byte-level device, without I/O: it turns sampled periods into the
/// frames of a description (FogConfig::format, docs/devices.md; KVH Format A by default,
/// docs/protocols.md §1) with protocols/' desc::FrameEncoder, answers the description's text
/// commands (desc::CommandCodec: enter/leave, the data rate, each setting, binary replies),
/// keeps the sequence counter, injects link faults, and counts exactly what it put on the wire.
/// The FOG model is single-axis: its rate goes on the description's first channel (the rig's
/// default [mounting] channel), any other channel carries 0.
///
/// Sequence: +1 for every period sampled while streaming, whether or not the frame reaches the
/// wire (a stall, a full buffer or a pulled cable loses frames, and the gap shows); frozen in
/// configuration mode, where no frames are made; a sequence jump skips values.
#include <cstdint>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "fogrig/mocks/bench.hpp"
#include "fogrig/mocks/config.hpp"
#include "fogrig/mocks/fog_model.hpp"
#include "fogrig/protocols/described_commands.hpp"
#include "fogrig/protocols/described_frame.hpp"
#include "fogrig/protocols/kvh_frame.hpp"

namespace fogrig::mocks {

/// Link faults of the FOG (rates are per frame, BER per bit; counts apply to the next frames).
struct FogFaults {
  double ber = 0.0;             ///< bit error rate on frame bytes
  double drop_byte_rate = 0.0;  ///< probability that a frame loses one byte
  std::uint64_t drop_bytes_next = 0;
  double invalid_rate = 0.0;  ///< probability of status 0x00 (Z invalid)
  std::uint64_t invalid_next = 0;
  double seq_jump_rate = 0.0;          ///< probability that the sequence skips one value
  std::uint64_t seq_jump_pending = 0;  ///< skip this many values once, at the next frame
  bool bit_fail = false;               ///< ?bit reports a failed test
};

/// What the device did. `link_*` counts start over when a reader connects, so they are what a
/// parser that reads from the first byte must report (frames = link_good, crc_errors =
/// link_crc, invalid = link_invalid, seq_gaps / missed = link_seq_gaps / link_missed,
/// resync_bytes = link_damaged_bytes).
struct FogStats {
  std::uint64_t sampled = 0;         ///< periods while streaming (frames made, sent or not)
  std::uint64_t config_periods = 0;  ///< periods in configuration mode (no frame)
  std::uint64_t sent_frames = 0;
  std::uint64_t sent_bytes = 0;
  std::uint64_t stalled = 0;       ///< frames lost to an output stall
  std::uint64_t overrun = 0;       ///< frames lost to a full output buffer
  std::uint64_t disconnected = 0;  ///< frames lost while the pty was gone
  std::uint64_t no_listener = 0;   ///< frames lost with nobody reading the pty
  std::uint64_t seq_jumps = 0;
  std::uint64_t jumped = 0;  ///< sequence values skipped
  std::uint64_t link_bytes = 0;
  std::uint64_t link_frames = 0;         ///< frames put on the wire
  std::uint64_t link_good = 0;           ///< ... intact (valid or not)
  std::uint64_t link_invalid = 0;        ///< ... intact with Z invalid
  std::uint64_t link_crc = 0;            ///< ... damaged after the header (a CRC failure)
  std::uint64_t link_header = 0;         ///< ... damaged in the header (skipped as resync)
  std::uint64_t link_damaged_bytes = 0;  ///< bytes of damaged frames
  std::uint64_t link_seq_gaps = 0;
  std::uint64_t link_missed = 0;
  /// Simulated time of the newest period made (t_s of the last sample): a fault applied now acts
  /// on the frames after it. The table's t_s can be ahead when the streamer thread is late.
  double last_t_s = 0.0;
};

class FogDevice {
 public:
  enum class Drop : std::uint8_t { none, stalled, overrun, disconnected, no_listener };
  using Bytes = std::vector<std::uint8_t>;

  FogDevice(const FogConfig& cfg, std::uint64_t seed);
  FogDevice(const FogDevice&) = delete;  // the line parser points at the codec
  FogDevice& operator=(const FogDevice&) = delete;

  /// Bytes from the host. Replies go to `out`; returns the new data rate when `=dr` set one.
  std::optional<double> receive(std::span<const std::uint8_t> bytes, Bytes& out);
  /// One sampled period: runs the error model; when streaming makes a frame and, unless
  /// `drop`, appends it with the faults applied. Returns the frame's sequence byte (nullopt in
  /// configuration mode, where no frame is made).
  std::optional<std::uint8_t> on_sample(const Sample& s, Drop drop, Bytes& out);
  /// A reader opened the pty: the link counters start over.
  void on_listener_connected();

  [[nodiscard]] FogFaults& faults() noexcept { return faults_; }
  [[nodiscard]] const FogStats& stats() const noexcept { return stats_; }
  [[nodiscard]] bool config_mode() const noexcept { return config_mode_; }
  [[nodiscard]] double data_rate_hz() const noexcept { return cfg_.rate_hz; }
  /// Format A's view of the settings (rotfmt, tempunits); defaults for a format without them.
  [[nodiscard]] protocols::kvh::LinkConfig link_config() const noexcept;
  [[nodiscard]] const devices::FrameFormat& format() const noexcept { return *fmt_; }
  [[nodiscard]] const protocols::desc::FrameConfig& frame_config() const noexcept { return cfg_; }
  [[nodiscard]] const FogModel& model() const noexcept { return model_; }
  /// "key=value ..." of stats() (the STATS line's fog part).
  [[nodiscard]] std::string stats_text() const;

 private:
  void reply(const protocols::desc::TextCommand& c, Bytes& out, std::optional<double>& new_rate);
  void apply_ber(Bytes& frame, bool& header_hit, bool& payload_hit);
  bool chance(double p);

  FogModel model_;
  std::mt19937_64 rng_;  // faults
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
  std::shared_ptr<const devices::FrameFormat> fmt_;
  protocols::desc::FrameConfig cfg_;  // the data rate and the settings in effect
  protocols::desc::FrameEncoder encoder_;
  std::optional<protocols::desc::CommandCodec> codec_;
  std::optional<protocols::desc::CommandLineParser> parser_;
  FogFaults faults_;
  FogStats stats_;
  unsigned baud_;
  bool config_mode_ = false;
  std::uint64_t seq_index_ = 0;  // frames made, plus jumps
  bool have_last_good_ = false;
  std::uint64_t last_good_ = 0;
  double ber_for_ = -1.0;       // the BER the skip below was drawn for
  std::uint64_t ber_skip_ = 0;  // intact bits before the next flip
};

}  // namespace fogrig::mocks
