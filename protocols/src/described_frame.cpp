#include "fogrig/protocols/described_frame.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "fogrig/protocols/crc.hpp"
#include "wire_value.hpp"

namespace fogrig::protocols::desc {
namespace {

using devices::ChecksumKind;
using devices::Dimension;
using devices::FrameFormat;
using devices::StatusBit;

std::uint64_t field_bits(const devices::Field& f, const std::uint8_t* frame) noexcept {
  const std::uint64_t raw = detail::read_bytes(frame + f.offset, devices::byte_size(f.type), f.endian);
  return detail::masked(raw, f.mask);
}

double field_value(const devices::Field& f, std::uint64_t bits) noexcept {
  return detail::value_of(f.type, bits, detail::width_of(f.type, f.mask));
}

void put_field(const devices::Field& f, std::uint8_t* frame, std::uint64_t bits) noexcept {
  const std::size_t n = devices::byte_size(f.type);
  if (f.mask == 0) {
    detail::write_bytes(frame + f.offset, n, f.endian, bits);
    return;
  }
  // A masked field shares its bytes (a counter in the status byte): merge.
  std::uint64_t raw = detail::read_bytes(frame + f.offset, n, f.endian);
  raw = (raw & ~f.mask) | ((bits << std::countr_zero(f.mask)) & f.mask);
  detail::write_bytes(frame + f.offset, n, f.endian, raw);
}

double convert(const devices::Conversion& c, double raw) noexcept {
  return c.unit->to(c.scale.apply(raw));
}

}  // namespace

std::uint32_t checksum(ChecksumKind kind, std::span<const std::uint8_t> bytes) noexcept {
  switch (kind) {
    case ChecksumKind::crc32_mpeg2: return crc32_mpeg2(bytes);
    case ChecksumKind::crc16_ccitt_false: return crc16_ccitt_false(bytes);
    case ChecksumKind::crc16_modbus: return crc16_modbus(bytes);
    case ChecksumKind::xor8: {
      std::uint8_t x = 0;
      for (const auto b : bytes) x ^= b;
      return x;
    }
    case ChecksumKind::sum8: {
      unsigned sum = 0;
      for (const auto b : bytes) sum += b;
      return sum & 0xFFu;
    }
  }
  return 0;
}

bool checksum_ok(const devices::Checksum& c, std::span<const std::uint8_t> bytes) noexcept {
  const std::uint32_t want = checksum(c.kind, bytes.subspan(c.first, c.last - c.first + 1));
  const auto have = detail::read_bytes(bytes.data() + c.at, devices::checksum_size(c.kind), c.endian);
  return have == want;
}

void put_checksum(const devices::Checksum& c, std::span<std::uint8_t> bytes) noexcept {
  const std::uint32_t v = checksum(c.kind, bytes.subspan(c.first, c.last - c.first + 1));
  detail::write_bytes(bytes.data() + c.at, devices::checksum_size(c.kind), c.endian, v);
}

FrameConfig FrameConfig::defaults(const FrameFormat& f) {
  FrameConfig c;
  c.rate_hz = f.rate.default_hz;
  c.settings = f.default_settings();
  return c;
}

bool FrameConfig::set(const FrameFormat& f, std::string_view setting, std::string_view value) {
  const int s = f.find_setting(setting);
  if (s < 0) return false;
  const int v = f.settings[static_cast<std::size_t>(s)].find(value);
  if (v < 0) return false;
  if (settings.size() != f.settings.size()) settings = f.default_settings();
  settings[static_cast<std::size_t>(s)] = static_cast<std::size_t>(v);
  return true;
}

std::string_view FrameConfig::value(const FrameFormat& f, std::string_view setting) const {
  const int s = f.find_setting(setting);
  if (s < 0 || static_cast<std::size_t>(s) >= settings.size()) return {};
  const auto& st = f.settings[static_cast<std::size_t>(s)];
  const auto v = settings[static_cast<std::size_t>(s)];
  return v < st.values.size() ? std::string_view(st.values[v]) : std::string_view{};
}

LinkBudget link_budget(const FrameFormat& f, double rate_hz, unsigned baud) noexcept {
  LinkBudget lb;
  lb.bits_per_s = f.bits_per_s(rate_hz);
  lb.utilisation = baud == 0 ? std::numeric_limits<double>::infinity()
                             : lb.bits_per_s / static_cast<double>(baud);
  lb.feasible = std::isfinite(rate_hz) && rate_hz >= f.rate.min_hz && rate_hz <= f.rate.max_hz &&
                lb.utilisation <= 1.0;
  return lb;
}

double channel_to_dps(const FrameFormat& f, std::size_t channel, double raw,
                      const FrameConfig& cfg) noexcept {
  const auto& c = f.channels[channel].conv.at(cfg.settings);
  const double eng = c.scale.apply(raw);
  // An angle increment over one sample period: times the data rate makes it a rate (in the
  // unit per second), converted like the increment (rad -> deg).
  if (c.unit->dimension == Dimension::angle) return c.unit->to(eng * cfg.rate_hz);
  return c.unit->to(eng);
}

double dps_to_channel(const FrameFormat& f, std::size_t channel, double rate_dps,
                      const FrameConfig& cfg) noexcept {
  const auto& c = f.channels[channel].conv.at(cfg.settings);
  const double eng = c.unit->dimension == Dimension::angle ? c.unit->from(rate_dps) / cfg.rate_hz
                                                           : c.unit->from(rate_dps);
  return c.scale.invert(eng);
}

// ---- parser ----------------------------------------------------------------------------------

FrameParser::FrameParser(std::shared_ptr<const FrameFormat> format, FrameConfig cfg)
    : fmt_(std::move(format)), cfg_(std::move(cfg)) {
  if (cfg_.settings.size() != fmt_->settings.size()) cfg_.settings = fmt_->default_settings();
}

FrameParser::FrameParser(std::shared_ptr<const FrameFormat> format)
    : FrameParser(format, FrameConfig::defaults(*format)) {}

void FrameParser::set_config(const FrameConfig& cfg) {
  cfg_ = cfg;
  if (cfg_.settings.size() != fmt_->settings.size()) cfg_.settings = fmt_->default_settings();
  mark_suspect();
}

std::size_t FrameParser::feed(std::span<const std::uint8_t> chunk,
                              std::chrono::steady_clock::time_point arrival,
                              std::vector<devices::FrameSample>& out) {
  const std::size_t before = out.size();
  feed(chunk, arrival, [&out](const devices::FrameSample& s) { out.push_back(s); });
  return out.size() - before;
}

void FrameParser::reset() noexcept {
  buf_.clear();
  counters_ = {};
  suspect_left_ = 0;
  have_seq_ = false;
  last_seq_ = 0;
  device_frames_ = 0;
  have_time_ = false;
  last_time_raw_ = 0;
  time_unwrapped_ = 0;
}

void FrameParser::restart_stream() noexcept {
  buf_.clear();
  have_seq_ = false;
}

void FrameParser::append(std::span<const std::uint8_t> chunk) {
  counters_.bytes += chunk.size();
  buf_.insert(buf_.end(), chunk.begin(), chunk.end());
}

void FrameParser::consume(std::size_t pos) {
  buf_.erase(buf_.begin(), buf_.begin() + static_cast<std::ptrdiff_t>(pos));
}

bool FrameParser::next(std::size_t& pos, std::chrono::steady_clock::time_point arrival,
                       devices::FrameSample& s) {
  const FrameFormat& f = *fmt_;
  const std::uint8_t* data = buf_.data();
  const std::size_t size = buf_.size();
  const std::size_t sync_len = f.sync.size();
  while (pos < size) {
    // Hunt for the first sync byte; everything passed over is resync.
    const void* hit = std::memchr(data + pos, f.sync[0], size - pos);
    if (hit == nullptr) {
      counters_.resync_bytes += size - pos;
      pos = size;
      return false;
    }
    const auto at = static_cast<std::size_t>(static_cast<const std::uint8_t*>(hit) - data);
    counters_.resync_bytes += at - pos;
    pos = at;
    // As much of the sync as we have; a partial match at the end waits for more bytes.
    const std::size_t have = std::min(size - pos, sync_len);
    if (!std::equal(f.sync.begin(), f.sync.begin() + static_cast<std::ptrdiff_t>(have), data + pos)) {
      ++counters_.resync_bytes;
      ++pos;
      continue;
    }
    if (size - pos < f.length) return false;
    const std::span<const std::uint8_t> frame(data + pos, f.length);
    if (!checksum_ok(f.checksum, frame)) {
      // A bad checksum: drop one byte and rescan (the sync may have been a fake).
      ++counters_.crc_errors;
      ++counters_.resync_bytes;
      ++pos;
      continue;
    }
    pos += f.length;

    s = devices::FrameSample{};
    s.arrival = arrival;
    s.index = counters_.frames;
    s.channels = f.channels.size();
    // Validity: every bit with a rule in its good state; a channel's own bits and the frame's.
    bool frame_ok = true;
    std::array<bool, devices::kMaxChannels> ch_ok{true, true, true};
    if (f.status) {
      s.status = field_bits(*f.status, frame.data());
      for (const auto& b : f.status_bits) {
        if (b.rule == StatusBit::Rule::info) continue;
        const bool set = ((s.status >> b.bit) & 1u) != 0;
        const bool good = b.rule == StatusBit::Rule::ok_when_set ? set : !set;
        if (good) continue;
        if (b.channel < 0)
          frame_ok = false;
        else
          ch_ok[static_cast<std::size_t>(b.channel)] = false;
      }
    }
    s.valid = frame_ok;
    for (std::size_t c = 0; c < s.channels; ++c) {
      s.channel_valid[c] = frame_ok && ch_ok[c];
      s.valid = s.valid && ch_ok[c];
    }
    if (f.sequence) {
      s.sequence = field_bits(f.sequence->field, frame.data());
      const std::uint64_t mod = f.sequence->modulo;
      if (have_seq_) {
        const std::uint64_t expected = (last_seq_ + 1u) % mod;
        if (s.sequence != expected) {
          s.missed_before = static_cast<std::uint32_t>((s.sequence + mod - expected) % mod);
          ++counters_.seq_gaps;
          counters_.missed += s.missed_before;
          device_frames_ += s.missed_before;
        }
      }
      have_seq_ = true;
      last_seq_ = s.sequence;
    }
    s.device_index = device_frames_++;
    if (suspect_left_ > 0) {
      s.suspect = true;
      --suspect_left_;
      ++counters_.suspect;
    }
    if (!s.valid) ++counters_.invalid;
    for (std::size_t c = 0; c < s.channels; ++c) {
      const auto& field = f.channels[c].field;
      s.raw_bits[c] = field_bits(field, frame.data());
      s.raw[c] = field_value(field, s.raw_bits[c]);
      s.rate_dps[c] = channel_to_dps(f, c, s.raw[c], cfg_);
    }
    if (f.temperature) {
      const double raw = field_value(f.temperature->field, field_bits(f.temperature->field, frame.data()));
      s.temperature_c = convert(f.temperature->conv.at(cfg_.settings), raw);
    }
    if (f.time) {
      // The device clock wraps at `modulo` counts; unwrapped by the forward difference.
      const std::uint64_t raw = field_bits(f.time->field, frame.data());
      const std::uint64_t mod = f.time->modulo;
      if (have_time_) {
        const std::uint64_t d = mod == 0 ? raw - last_time_raw_ : (raw + mod - last_time_raw_ % mod) % mod;
        time_unwrapped_ += d;
      } else {
        time_unwrapped_ = raw;
      }
      have_time_ = true;
      last_time_raw_ = raw;
      s.device_time_s = convert(f.time->conv.at(cfg_.settings), static_cast<double>(time_unwrapped_));
    }
    ++counters_.frames;
    return true;
  }
  return false;
}

// ---- encoder ---------------------------------------------------------------------------------

FrameEncoder::FrameEncoder(std::shared_ptr<const FrameFormat> format, FrameConfig cfg)
    : fmt_(std::move(format)), cfg_(std::move(cfg)) {
  if (cfg_.settings.size() != fmt_->settings.size()) cfg_.settings = fmt_->default_settings();
}

FrameEncoder::FrameEncoder(std::shared_ptr<const FrameFormat> format)
    : FrameEncoder(format, FrameConfig::defaults(*format)) {}

void FrameEncoder::encode(const FrameValues& v, std::span<std::uint8_t> out) const noexcept {
  const FrameFormat& f = *fmt_;
  std::fill(out.begin(), out.begin() + static_cast<std::ptrdiff_t>(f.length), std::uint8_t{0});
  std::copy(f.sync.begin(), f.sync.end(), out.begin());
  auto put = [&](const devices::Field& field, double value) {
    const unsigned w = detail::width_of(field.type, field.mask);
    put_field(field, out.data(), detail::bits_saturated(field.type, value, w));
  };
  for (std::size_t c = 0; c < f.channels.size(); ++c)
    put(f.channels[c].field, dps_to_channel(f, c, v.rate_dps[c], cfg_));
  if (f.temperature) {
    const auto& conv = f.temperature->conv.at(cfg_.settings);
    put(f.temperature->field, conv.scale.invert(conv.unit->from(v.temperature_c)));
  }
  if (f.status) {
    std::uint64_t status = 0;
    if (v.status) {
      status = *v.status;
    } else {
      for (const auto& b : f.status_bits) {
        if (b.rule == StatusBit::Rule::info) continue;
        const bool good = v.valid && (b.channel < 0 || v.channel_valid[static_cast<std::size_t>(b.channel)]);
        const bool set = b.rule == StatusBit::Rule::ok_when_set ? good : !good;
        if (set) status |= std::uint64_t{1} << b.bit;
      }
    }
    put_field(*f.status, out.data(), status);
  }
  if (f.sequence) put_field(f.sequence->field, out.data(), v.sequence % f.sequence->modulo);
  if (f.time) {
    const auto& conv = f.time->conv.at(cfg_.settings);
    const double counts = std::round(conv.scale.invert(conv.unit->from(v.device_time_s)));
    std::uint64_t raw = 0;
    if (std::isfinite(counts) && counts > 0.0)
      raw = counts >= 18446744073709549568.0 ? ~std::uint64_t{0} : static_cast<std::uint64_t>(counts);
    if (f.time->modulo != 0) raw %= f.time->modulo;
    put_field(f.time->field, out.data(), raw);
  }
  put_checksum(f.checksum, out.first(f.length));
}

std::vector<std::uint8_t> FrameEncoder::encode(const FrameValues& v) const {
  std::vector<std::uint8_t> b(fmt_->length);
  encode(v, b);
  return b;
}

}  // namespace fogrig::protocols::desc
