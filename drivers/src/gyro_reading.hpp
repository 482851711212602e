#pragma once
// A parsed frame as the rig sees it (GyroReading), shared by the live driver and the decoder.
#include <memory>

#include "fogrig/devices/description.hpp"
#include "fogrig/devices/readings.hpp"
#include "fogrig/drivers/endpoints.hpp"
#include "fogrig/drivers/gyroscope.hpp"
#include "fogrig/protocols/described_frame.hpp"

namespace fogrig::drivers::detail {

inline GyroReading to_reading(const devices::FrameSample& s, std::size_t rate_channel) {
  GyroReading r;
  r.arrival = s.arrival;
  r.index = s.index;
  r.sequence = s.sequence;
  r.status = s.status;
  r.is_valid = s.valid;
  r.is_suspect = s.suspect;
  r.missed_before = s.missed_before;
  r.channels = s.channels;
  r.rate_dps = s.rate_dps;
  r.channel_valid = s.channel_valid;
  r.rate_channel = rate_channel < s.channels ? rate_channel : 0;
  r.temperature_c = s.temperature_c;
  r.device_clock_s = s.device_time_s;
  r.device_index = s.device_index;
  return r;
}

inline std::shared_ptr<const devices::FrameFormat> format_or_default(
    std::shared_ptr<const devices::FrameFormat> f) {
  return f ? f : devices::shipped_gyro(devices::kDefaultGyro);
}

// What the parser assumes and configure sends: the data rate, and the settings the link
// configuration names (Format A's rotfmt and tempunits) when the description has them.
inline protocols::desc::FrameConfig frame_config(const devices::FrameFormat& f,
                                                 const protocols::kvh::LinkConfig& link) {
  protocols::desc::FrameConfig c = protocols::desc::FrameConfig::defaults(f);
  c.rate_hz = link.rate_hz;
  c.set(f, "rotfmt", protocols::kvh::to_string(link.rotfmt));
  c.set(f, "tempunits", protocols::kvh::to_string(link.temp_units));
  return c;
}

}  // namespace fogrig::drivers::detail
