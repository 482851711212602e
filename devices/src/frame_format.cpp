#include "fogrig/devices/frame_format.hpp"

#include <array>

namespace fogrig::devices {
namespace {

constexpr std::array<std::string_view, 5> kChecksums{"crc32-mpeg2", "crc16-ccitt-false",
                                                      "crc16-modbus", "xor8", "sum8"};

}  // namespace

std::string_view to_string(ChecksumKind k) noexcept { return kChecksums[static_cast<std::size_t>(k)]; }

std::optional<ChecksumKind> parse_checksum_kind(std::string_view s) noexcept {
  for (std::size_t i = 0; i < kChecksums.size(); ++i)
    if (kChecksums[i] == s) return static_cast<ChecksumKind>(i);
  return std::nullopt;
}

std::size_t checksum_size(ChecksumKind k) noexcept {
  switch (k) {
    case ChecksumKind::crc32_mpeg2: return 4;
    case ChecksumKind::crc16_ccitt_false:
    case ChecksumKind::crc16_modbus: return 2;
    case ChecksumKind::xor8:
    case ChecksumKind::sum8: return 1;
  }
  return 0;
}

int Setting::find(std::string_view value) const noexcept {
  for (std::size_t i = 0; i < values.size(); ++i)
    if (values[i] == value) return static_cast<int>(i);
  return -1;
}

const Conversion& Converted::at(std::span<const std::size_t> values) const noexcept {
  if (setting < 0 || static_cast<std::size_t>(setting) >= values.size()) return by_value.front();
  const std::size_t v = values[static_cast<std::size_t>(setting)];
  return v < by_value.size() ? by_value[v] : by_value.front();
}

int FrameFormat::find_setting(std::string_view wanted) const noexcept {
  for (std::size_t i = 0; i < settings.size(); ++i)
    if (settings[i].name == wanted) return static_cast<int>(i);
  return -1;
}

int FrameFormat::find_channel(std::string_view wanted) const noexcept {
  for (std::size_t i = 0; i < channels.size(); ++i)
    if (channels[i].field.name == wanted) return static_cast<int>(i);
  return -1;
}

std::vector<std::size_t> FrameFormat::default_settings() const {
  std::vector<std::size_t> v;
  v.reserve(settings.size());
  for (const auto& s : settings) v.push_back(s.default_index);
  return v;
}

}  // namespace fogrig::devices
