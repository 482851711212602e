#pragma once
/// The gyro as the rig sees it (STYLE.md §3.5): a lifecycle, samples and link events pushed to
/// subscribers, live counters. The real device (SerialGyroscope: any binary frame a description
/// declares, docs/devices.md; KVH Format A by default, docs/protocols.md §1) on a serial port or
/// pty, and the in-process fakes of the rig's unit tests implement it. Readings are neutral
/// (1 to 3 rate channels in deg/s, validity, temperature, device index and time): nothing here
/// knows the wire.
///
/// Lifecycle (ros2_control's names):
/// - Unconfigured: port closed.
/// - Inactive: port open (and the device configured, if asked); bytes are read and parsed, the
///   counters and events are live, but samples are not delivered.
/// - Active: every good frame is delivered to the sample subscriber, in order.
///
/// Threading: every handler and subscriber runs on the implementation's strand. Calls are made
/// from that strand (or before the io_context runs). Completion handlers are called exactly once,
/// unless the object is destroyed first (then they are dropped).
///
/// Faults never end the stream by themselves: a stall (no frame within the stall timeout) is an
/// event; an unplug (EIO, HUP, the path vanishing) closes the port, raises link_down, and the
/// implementation reopens it with bounded backoff; the first frame afterwards raises a `gap`
/// event (start, end, frames missed) and streaming resumes. Samples already delivered are never
/// retracted, and device time stays monotonic across the gap.
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <array>
#include <functional>
#include <optional>
#include <string>
#include <system_error>

#include "fogrig/drivers/errc.hpp"
#include "fogrig/drivers/units.hpp"
#include "fogrig/devices/readings.hpp"
#include "fogrig/protocols/kvh_frame.hpp"

namespace fogrig::drivers {

/// One good frame as delivered, in neutral terms (whatever the frame format).
struct GyroReading {
  static constexpr std::size_t kMaxChannels = devices::kMaxChannels;
  Timestamp arrival{};             ///< host steady clock of the read that completed the frame
  std::uint64_t index = 0;         ///< good frames before this one on this connection
  /// Frames the device sent before this one since configure, across reconnects (an outage's
  /// frames: its duration times the data rate, snapped to the sequence modulo its wrap).
  std::uint64_t device_index = 0;
  /// Rebuilt device time since the first frame: device_index / data rate. Monotonic even when the
  /// host is late.
  Seconds device_time{0.0};
  std::uint64_t sequence = 0;       ///< the frame counter as sent (0 without one)
  std::uint64_t status = 0;         ///< the status field as sent (0 without one)
  bool is_valid = true;             ///< every validity bit of the frame and its channels good
  bool is_suspect = false;          ///< one of the first frames after a configuration change
  std::uint32_t missed_before = 0;  ///< frames missing between the previous good frame and this
  std::size_t channels = 1;         ///< rate channels the frame carries (1..3)
  std::array<double, kMaxChannels> rate_dps{};  ///< per channel [deg/s]
  std::array<bool, kMaxChannels> channel_valid{true, true, true};
  /// The channel recorded as the gyro's rate (GyroOptions::rate_channel: [mounting] channel).
  std::size_t rate_channel = 0;
  std::optional<double> temperature_c;   ///< [degC], when the frame carries one
  std::optional<double> device_clock_s;  ///< the frame's own clock, unwrapped [s], when it has one

  [[nodiscard]] Timestamp host_arrival() const noexcept { return arrival; }
  [[nodiscard]] DegPerSec rate() const noexcept {
    return {rate_dps[rate_channel < kMaxChannels ? rate_channel : 0]};
  }
  [[nodiscard]] bool valid() const noexcept { return is_valid; }
  [[nodiscard]] bool suspect() const noexcept { return is_suspect; }
};

/// Link health counters of the frame parser (frames, crc_errors, resync_bytes, seq_gaps, missed,
/// invalid, suspect); devices::format_summary(c) is the summary line.
using GyroLinkCounters = devices::FrameCounters;

/// Something about the link (not a sample).
struct GyroEvent {
  enum class Kind : std::uint8_t {
    stall,          ///< no frame for the stall timeout; `start` = the last frame's arrival
    stall_cleared,  ///< frames again after a stall; `start`..`end`, `frames_missed`
    link_down,      ///< the port was closed after an unplug (`error`: EIO, HUP, path gone)
    link_up,        ///< the port is open again (before the first frame)
    gap,            ///< the outage of an unplug: last frame before (`start`), first after (`end`)
    configured,     ///< the device acknowledged its configuration (`detail` lists the commands)
    config_failed,  ///< a configuration command was not confirmed (`error`, `detail`)
  };
  Kind kind = Kind::stall;
  Timestamp at{};                   ///< when the event was raised (host steady clock)
  Timestamp start{};                ///< stall / gap: arrival of the last frame before it
  Timestamp end{};                  ///< stall_cleared / gap: arrival of the first frame after it
  std::uint64_t frames_missed = 0;  ///< stall_cleared / gap: frames the device sent meanwhile
  std::error_code error;
  std::string detail;
};
[[nodiscard]] std::string_view to_string(GyroEvent::Kind k) noexcept;

/// The data rate measured from the frames' arrival times when the port was configured
/// (GyroOptions::rate_check; docs/drivers.md, "Checking the data rate"). A delta-angle stream is
/// scaled by the rate, and device time and every sample count are frames / rate: a device
/// sending at another rate than the one assumed makes every value wrong by their ratio.
struct RateMeasurement {
  double assumed_hz = 0.0;   ///< the link configuration's rate when the measurement ended
  double measured_hz = 0.0;  ///< frames per device second (0: not measured)
  double speed = 1.0;        ///< device seconds per host second (fogrig-mock --speed)
  std::uint64_t frames = 0;  ///< frames the measurement spanned
  Seconds span{0.0};         ///< host time it spanned
  bool adopted = false;      ///< RateCheck::adopt took the measured rate
  /// The parser's counters when the measurement ended: frames before it were timed, not
  /// delivered (a summary of what was delivered subtracts these).
  GyroLinkCounters parser_at_end;

  [[nodiscard]] bool measured() const noexcept { return measured_hz > 0.0; }
  /// |measured / assumed - 1|.
  [[nodiscard]] double deviation() const noexcept {
    return assumed_hz > 0.0 ? std::abs(measured_hz / assumed_hz - 1.0) : 0.0;
  }
  /// "100.0 Hz (500 frames over 0.50 s at speed x10)".
  [[nodiscard]] std::string describe() const;
};

/// Live counters: the parser's, summed over every connection, plus the link's.
struct GyroCounters {
  GyroLinkCounters parser;  ///< frames, crc_errors, resync_bytes, seq_gaps, missed...
  std::uint64_t delivered = 0;            ///< samples given to the subscriber
  std::uint64_t stalls = 0;
  std::uint64_t unplugs = 0;     ///< link_down events
  std::uint64_t reconnects = 0;  ///< link_up events after the first open
  std::uint64_t gap_frames = 0;  ///< frames missed across unplugs (estimated from time)
  std::uint64_t read_calls = 0;  ///< completed async reads (bytes per read = parser.bytes / this)
  RateMeasurement rate;          ///< the data rate measured at configure (rate_check)
};

class Gyroscope {
 public:
  enum class State : std::uint8_t { unconfigured, inactive, active };
  using Done = std::function<void(std::error_code)>;
  using SampleSink = std::function<void(const GyroReading&)>;
  using EventSink = std::function<void(const GyroEvent&)>;

  virtual ~Gyroscope() = default;
  Gyroscope(const Gyroscope&) = delete;  // one owner per physical device
  Gyroscope& operator=(const Gyroscope&) = delete;

  [[nodiscard]] virtual State state() const noexcept = 0;
  /// Unconfigured -> Inactive: open the port; when configured to, send the device its data rate,
  /// rotation format and temperature units (each confirmed by its echo). Setup failures (port
  /// missing, busy, not confirmed) complete with their error; the state stays Unconfigured.
  virtual void async_configure(Done done) = 0;
  ///
  /// With a rate check (GyroOptions::rate_check), configure also times the first frames
  /// (GyroOptions::rate_window; none of them is delivered) and completes once the measured data
  /// rate is known: errc::rate_mismatch when it is off the assumed one by more than
  /// rate_tolerance (refuse; the port is closed again), or the measured rate adopted (adopt);
  /// errc::timeout when too few frames came to measure it. counters().rate has the figures.
  /// Inactive -> Active: start delivering samples.
  virtual void async_activate(Done done) = 0;
  /// Active -> Inactive: stop delivering (the port stays open, counters keep counting).
  virtual void async_deactivate(Done done) = 0;
  /// Any state -> Unconfigured: close the port.
  virtual void async_close(Done done) = 0;

  /// What the parser assumes the device sends (data rate, rotation format, temperature units).
  [[nodiscard]] virtual protocols::kvh::LinkConfig link_config() const noexcept = 0;
  [[nodiscard]] virtual GyroCounters counters() const noexcept = 0;
  /// One subscriber each; a new call replaces it.
  virtual void subscribe_samples(SampleSink sink) = 0;
  virtual void subscribe_events(EventSink sink) = 0;

 protected:
  Gyroscope() = default;
};

inline std::string RateMeasurement::describe() const {
  char b[160];
  if (speed != 1.0)
    std::snprintf(b, sizeof b, "%.1f Hz (%llu frames over %.2f s at speed x%g)", measured_hz,
                  static_cast<unsigned long long>(frames), span.count(), speed);
  else
    std::snprintf(b, sizeof b, "%.1f Hz (%llu frames over %.2f s)", measured_hz,
                  static_cast<unsigned long long>(frames), span.count());
  return b;
}

inline std::string_view to_string(GyroEvent::Kind k) noexcept {
  switch (k) {
    case GyroEvent::Kind::stall:
      return "STALL";
    case GyroEvent::Kind::stall_cleared:
      return "STALL_CLEARED";
    case GyroEvent::Kind::link_down:
      return "LINK_DOWN";
    case GyroEvent::Kind::link_up:
      return "LINK_UP";
    case GyroEvent::Kind::gap:
      return "GAP";
    case GyroEvent::Kind::configured:
      return "CONFIGURED";
    case GyroEvent::Kind::config_failed:
      return "CONFIG_FAILED";
  }
  return "UNKNOWN";
}

}  // namespace fogrig::drivers
