#include "fogrig/mocks/fog_device.hpp"

#include <charconv>
#include <iomanip>
#include <sstream>
#include <variant>

namespace fogrig::mocks {
namespace {

namespace kvh = protocols::kvh;

}  // namespace

FogDevice::FogDevice(const FogConfig& cfg, std::uint64_t seed)
    : model_(cfg.model, seed),
      rng_(seed ^ 0x9E3779B97F4A7C15ull),
      rate_hz_(cfg.data_rate_hz),
      baud_(cfg.baud),
      rotfmt_(cfg.rotfmt),
      temp_units_(cfg.temp_units) {}

bool FogDevice::chance(double p) {
  return p > 0.0 && uniform_(rng_) < p;
}

std::optional<double> FogDevice::receive(std::span<const std::uint8_t> bytes, Bytes& out) {
  std::optional<double> new_rate;
  parser_.feed(bytes, [&](const kvh::ParsedLine& line) {
    if (const auto* err = std::get_if<kvh::CommandError>(&line)) {
      const std::string e = kvh::encode_error(err->what);
      out.insert(out.end(), e.begin(), e.end());
      return;
    }
    reply(std::get<kvh::Command>(line), out, new_rate);
  });
  return new_rate;
}

void FogDevice::reply(const kvh::Command& c, Bytes& out, std::optional<double>& new_rate) {
  const auto text = [&](std::string_view name, std::string_view value) {
    const std::string s = kvh::encode_echo(name, value);
    out.insert(out.end(), s.begin(), s.end());
  };
  const bool set = c.kind == kvh::CommandKind::set;
  if (c.name == "bit") {
    kvh::BitStatus st{};
    st.fill(kvh::kBitAllGood);
    if (faults_.bit_fail) st[0] = 0x3F;  // one test failed
    const auto b = kvh::encode_bit_reply(st);
    out.insert(out.end(), b.begin(), b.end());
    return;
  }
  if (c.name == "config") {
    if (set) config_mode_ = c.value == "1";
    return text("config", config_mode_ ? "1" : "0");
  }
  if (c.name == "dr") {
    if (set) {
      double hz = 0.0;  // parse_command_line checked that it is a number in range
      std::from_chars(c.value.data(), c.value.data() + c.value.size(), hz);
      if (!kvh::link_budget(hz, baud_).feasible) {
        const std::string e = kvh::encode_error("bad_value:dr");  // the baud cannot carry it
        out.insert(out.end(), e.begin(), e.end());
        return;
      }
      rate_hz_ = hz;
      new_rate = hz;
    }
    return text("dr", kvh::format_rate(rate_hz_));
  }
  if (c.name == "rotfmt") {
    if (set) rotfmt_ = *kvh::parse_rotfmt(c.value);
    return text("rotfmt", kvh::to_string(rotfmt_));
  }
  if (c.name == "tempunits") {
    if (set) temp_units_ = *kvh::parse_temp_units(c.value);
    return text("tempunits", kvh::to_string(temp_units_));
  }
}

void FogDevice::apply_ber(Bytes& frame, bool& header_hit, bool& payload_hit) {
  if (faults_.ber <= 0.0) return;
  if (ber_for_ != faults_.ber) {
    ber_for_ = faults_.ber;
    ber_skip_ = std::geometric_distribution<std::uint64_t>(ber_for_)(rng_);
  }
  const std::uint64_t total = frame.size() * 8u;
  std::uint64_t bit = 0;
  for (;;) {
    if (ber_skip_ >= total - bit) {
      ber_skip_ -= total - bit;
      return;
    }
    bit += ber_skip_;
    frame[bit / 8] ^= static_cast<std::uint8_t>(0x80u >> (bit % 8));
    (bit < 32 ? header_hit : payload_hit) = true;
    ++bit;
    ber_skip_ = std::geometric_distribution<std::uint64_t>(ber_for_)(rng_);
  }
}

std::optional<std::uint8_t> FogDevice::on_sample(const Sample& s, Drop drop, Bytes& out) {
  const FogModel::Output o = model_.next(s.t_s, s.dt_s, s.input_dps());
  stats_.last_t_s = s.t_s;
  if (config_mode_) {
    ++stats_.config_periods;
    return std::nullopt;
  }
  ++stats_.sampled;
  std::uint64_t jump = 0;
  if (faults_.seq_jump_pending > 0) {
    jump = faults_.seq_jump_pending;
    faults_.seq_jump_pending = 0;
  } else if (chance(faults_.seq_jump_rate)) {
    jump = 1;
  }
  if (jump > 0) {
    seq_index_ += jump;
    ++stats_.seq_jumps;
    stats_.jumped += jump;
  }
  kvh::Frame f;
  const kvh::LinkConfig period{rotfmt_, 1.0 / s.dt_s, temp_units_};  // this frame's own period
  f.z = kvh::dps_to_rotation(o.rate_dps, period);
  bool invalid = false;
  if (faults_.invalid_next > 0) {
    --faults_.invalid_next;
    invalid = true;
  } else {
    invalid = chance(faults_.invalid_rate);
  }
  f.status = invalid ? 0x00 : kvh::kStatusZValid;
  f.sequence = static_cast<std::uint8_t>(seq_index_ % kvh::kSequenceModulo);
  f.temperature = kvh::c_to_temperature(o.temperature_c, temp_units_);
  const std::uint64_t index = seq_index_++;
  switch (drop) {
    case Drop::none:
      break;
    case Drop::stalled:
      ++stats_.stalled;
      return f.sequence;
    case Drop::overrun:
      ++stats_.overrun;
      return f.sequence;
    case Drop::disconnected:
      ++stats_.disconnected;
      return f.sequence;
    case Drop::no_listener:
      ++stats_.no_listener;
      return f.sequence;
  }
  const auto encoded = kvh::encode(f);
  Bytes frame(encoded.begin(), encoded.end());
  bool header_hit = false;
  bool payload_hit = false;
  apply_ber(frame, header_hit, payload_hit);
  bool drop_byte = false;
  if (faults_.drop_bytes_next > 0) {
    --faults_.drop_bytes_next;
    drop_byte = true;
  } else {
    drop_byte = chance(faults_.drop_byte_rate);
  }
  if (drop_byte) {
    const auto pos = std::uniform_int_distribution<std::size_t>(0, frame.size() - 1)(rng_);
    frame.erase(frame.begin() + static_cast<std::ptrdiff_t>(pos));
    (pos < 4 ? header_hit : payload_hit) = true;
  }
  out.insert(out.end(), frame.begin(), frame.end());
  ++stats_.sent_frames;
  stats_.sent_bytes += frame.size();
  ++stats_.link_frames;
  stats_.link_bytes += frame.size();
  if (header_hit || payload_hit) {
    // A damaged header hides the frame (the parser skips it while hunting for a header); a
    // damaged body fails the CRC. Either way the parser skips all its bytes.
    ++(header_hit ? stats_.link_header : stats_.link_crc);
    stats_.link_damaged_bytes += frame.size();
    return f.sequence;
  }
  ++stats_.link_good;
  if (invalid) ++stats_.link_invalid;
  if (have_last_good_ && index > last_good_ + 1) {
    ++stats_.link_seq_gaps;
    stats_.link_missed += index - last_good_ - 1;
  }
  have_last_good_ = true;
  last_good_ = index;
  return f.sequence;
}

void FogDevice::on_listener_connected() {
  stats_.link_bytes = stats_.link_frames = stats_.link_good = stats_.link_invalid = 0;
  stats_.link_crc = stats_.link_header = stats_.link_damaged_bytes = 0;
  stats_.link_seq_gaps = stats_.link_missed = 0;
  have_last_good_ = false;
}

std::string FogDevice::stats_text() const {
  std::ostringstream s;
  const FogStats& t = stats_;
  s << "fog_sampled=" << t.sampled << " fog_config_periods=" << t.config_periods
    << " fog_sent_frames=" << t.sent_frames << " fog_sent_bytes=" << t.sent_bytes
    << " fog_stalled=" << t.stalled << " fog_overrun=" << t.overrun
    << " fog_disconnected=" << t.disconnected << " fog_no_listener=" << t.no_listener
    << " fog_seq_jumps=" << t.seq_jumps << " fog_jumped=" << t.jumped
    << " fog_link_bytes=" << t.link_bytes << " fog_link_frames=" << t.link_frames
    << " fog_link_good=" << t.link_good << " fog_link_invalid=" << t.link_invalid
    << " fog_link_crc=" << t.link_crc << " fog_link_header=" << t.link_header
    << " fog_link_damaged_bytes=" << t.link_damaged_bytes
    << " fog_link_seq_gaps=" << t.link_seq_gaps << " fog_link_missed=" << t.link_missed
    << " fog_t_s=" << std::fixed << std::setprecision(6) << t.last_t_s;
  return s.str();
}

}  // namespace fogrig::mocks
