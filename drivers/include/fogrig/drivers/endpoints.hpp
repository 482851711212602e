#pragma once
/// Where a device is and how to talk to it: what the executable hands to the driver factories
/// (rig/cli/context.hpp). Plain data; the fakes ignore it.
#include <chrono>
#include <memory>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "fogrig/devices/frame_format.hpp"
#include "fogrig/protocols/kvh_frame.hpp"
#include "fogrig/protocols/turntable_map.hpp"
#include "fogrig/drivers/host_port.hpp"
#include "fogrig/drivers/units.hpp"

namespace fogrig::devices {
struct TableMap;  // devices/table_map.hpp: a loaded table map description
}

namespace fogrig::drivers {

/// The turntable's Modbus link: TCP (host, port) or RTU (serial device, 8E1 by default).
struct TurntableEndpoint {
  enum class Transport : std::uint8_t { tcp, rtu };
  Transport transport = Transport::tcp;
  std::string host = "127.0.0.1";  ///< TCP: name or address
  std::uint16_t port = protocols::turntable::kDefaultTcpPort;
  std::string device;  ///< RTU: e.g. /dev/ttyUSB0 or a pty
  unsigned baud = protocols::turntable::kDefaultRtuBaud;
  char parity = 'E';  ///< 'N', 'E' or 'O'
  int stop_bits = 1;  ///< 1, or 2 (8N2)
  int unit_id = protocols::turntable::kUnitId;

  [[nodiscard]] static TurntableEndpoint tcp(std::string host, std::uint16_t port) {
    TurntableEndpoint e;
    e.host = std::move(host);
    e.port = port;
    return e;
  }
  [[nodiscard]] static TurntableEndpoint rtu(std::string device) {
    TurntableEndpoint e;
    e.transport = Transport::rtu;
    e.device = std::move(device);
    return e;
  }
  /// "HOST:PORT" (also "[v6addr]:PORT"; the grammar of host_port.hpp); nullopt when malformed
  /// (parse_host_port() says why).
  [[nodiscard]] static std::optional<TurntableEndpoint> parse_tcp(std::string_view text);
  /// For people (logs, messages): "tcp://HOST:PORT" or "rtu:DEV BAUD 8PS", e.g.
  /// "rtu:/dev/ttyUSB0 115200 8E1".
  [[nodiscard]] std::string describe() const;
};

/// How the turntable driver behaves on its link.
struct TurntableOptions {
  /// The table's register map (docs/devices.md, "Table maps"); null: the shipped fogrig-v1.
  std::shared_ptr<const devices::TableMap> map;
  /// The 32-bit word order of the default map (fogrig-v1 only: a description fixes its own word
  /// orders, so this is ignored when `map` is given).
  protocols::turntable::WordOrder word_order = protocols::turntable::WordOrder::abcd;
  /// libmodbus's response (and byte) timeout: the hard bound of every blocking call.
  std::chrono::milliseconds response_timeout{200};
  /// Extra attempts for reads that timed out or failed their CRC. Writes that move the table are
  /// never retried (their effect is read back instead).
  int read_retries = 2;
  /// Telemetry polling period (default 50 Hz); zero turns periodic polling off, and with it the
  /// watchdog heartbeats, which ride on the polls.
  std::chrono::milliseconds poll_period{20};
  /// After a GO, reads of the axis until its SAMPLE_COUNTER shows the controller ran (bounded).
  int confirm_reads = 3;
  /// Reconnect after a link loss, with backoff doubling from min to max.
  bool reconnect = true;
  std::chrono::milliseconds reconnect_min{100};
  std::chrono::milliseconds reconnect_max{2000};
};

/// The gyro's serial port.
struct GyroEndpoint {
  std::string port;  ///< /dev/ttyUSB0, /dev/pts/N, or a symlink to either
  unsigned baud = protocols::kvh::kDefaultBaud;
  char parity = 'N';  ///< 'N' (8N1) or 'E' (8E1)
};

/// How the gyro driver behaves.
struct GyroOptions {
  /// The frame format (a loaded description, docs/devices.md); null: the shipped kvh-format-a.
  std::shared_ptr<const devices::FrameFormat> format;
  /// What the device sends (and, with `configure`, what is sent to it): the data rate, and the
  /// values of the description's settings named "rotfmt" and "tempunits" when it has them (KVH
  /// Format A's); every other setting at its default.
  protocols::kvh::LinkConfig link;
  /// Send the description's configuration commands at connect (and at every reconnect): enter,
  /// the data rate, each settable setting, leave (Format A: =config,1 / =dr / =rotfmt /
  /// =tempunits / =config,0), each confirmed by its echo. Ignored for a format without commands.
  bool configure = false;
  /// The channel delivered as GyroReading::rate() (a multi-channel gyro: [mounting] channel).
  std::size_t rate_channel = 0;
  std::chrono::milliseconds command_timeout{1000};  ///< per command, waiting for its echo
  /// No frame for this long (device time) is a stall; zero picks max(200 ms, 10 frame periods).
  std::chrono::milliseconds stall_timeout{0};
  std::chrono::milliseconds reconnect_min{50};
  std::chrono::milliseconds reconnect_max{1000};
  std::size_t read_buffer_bytes = 8192;
  /// What configure does about the data rate the frames actually come at (docs/drivers.md,
  /// "Checking the data rate"): nothing (off, for synthetic streams), refuse a rate off the
  /// assumed `link.rate_hz` by more than `rate_tolerance` (errc::rate_mismatch), or adopt the
  /// measured one. `fogrig gyro stream` and `fogrig run` always check.
  enum class RateCheck : std::uint8_t { off, refuse, adopt };
  RateCheck rate_check = RateCheck::off;
  double rate_tolerance = 0.10;
  /// Host time the measurement spans (at least 10 reads and 5 frames; longer for slow rates).
  std::chrono::milliseconds rate_window{500};
  /// Device seconds per host second: fogrig-mock's --speed (frames come that much faster; 1 for
  /// a real gyro); rates measured from arrival times are divided by it, the stall timeout becomes
  /// device_to_wall(stall_timeout, device_speed) (units.hpp), and an outage's length in frames
  /// is its wall duration x device_speed x data rate.
  double device_speed = 1.0;

  /// The stall timeout in device time.
  [[nodiscard]] std::chrono::milliseconds device_stall_timeout() const {
    if (stall_timeout.count() > 0) return stall_timeout;
    const auto ten_periods = std::chrono::milliseconds(
        static_cast<long long>(10'000.0 / (link.rate_hz > 0 ? link.rate_hz : 1.0)) + 1);
    return ten_periods > std::chrono::milliseconds(200) ? ten_periods
                                                        : std::chrono::milliseconds(200);
  }
  /// The stall timeout as the driver's timer runs it (wall clock).
  [[nodiscard]] std::chrono::steady_clock::duration effective_stall_timeout() const {
    return device_to_wall(device_stall_timeout(), device_speed);
  }
};

// ---- inline definitions --------------------------------------------------------------------

inline std::optional<TurntableEndpoint> TurntableEndpoint::parse_tcp(std::string_view text) {
  const auto hp = try_parse_host_port(text, PortRule::required);
  if (!hp) return std::nullopt;
  return tcp(hp->host, *hp->port);
}

inline std::string TurntableEndpoint::describe() const {
  if (transport == Transport::tcp) return "tcp://" + format_host_port(host, port);
  // For people: "rtu:/dev/ttyUSB0 115200 8E1" (device, baud, data bits / parity / stop bits).
  return "rtu:" + device + " " + std::to_string(baud) + " 8" + std::string(1, parity) +
         std::to_string(stop_bits);
}

}  // namespace fogrig::drivers
