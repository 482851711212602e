#include "fogrig/mocks/fog_device.hpp"

#include <charconv>
#include <iomanip>
#include <sstream>
#include <variant>

#include "fogrig/devices/description.hpp"
#include "fogrig/protocols/kvh_commands.hpp"

namespace fogrig::mocks {
namespace {

namespace kvh = protocols::kvh;
namespace desc = protocols::desc;

std::shared_ptr<const devices::FrameFormat> format_of(const FogConfig& cfg) {
  return cfg.format ? cfg.format : devices::shipped_gyro(devices::kDefaultGyro);
}

desc::FrameConfig initial_config(const devices::FrameFormat& f, const FogConfig& cfg) {
  desc::FrameConfig c = desc::FrameConfig::defaults(f);
  c.rate_hz = cfg.data_rate_hz;
  c.set(f, "rotfmt", kvh::to_string(cfg.rotfmt));
  c.set(f, "tempunits", kvh::to_string(cfg.temp_units));
  return c;
}

}  // namespace

FogDevice::FogDevice(const FogConfig& cfg, std::uint64_t seed)
    : model_(cfg.model, seed),
      rng_(seed ^ 0x9E3779B97F4A7C15ull),
      fmt_(format_of(cfg)),
      cfg_(initial_config(*fmt_, cfg)),
      encoder_(fmt_, cfg_),
      baud_(cfg.baud) {
  if (fmt_->commands) {
    codec_.emplace(fmt_);
    parser_.emplace(*codec_);
  }
}

kvh::LinkConfig FogDevice::link_config() const noexcept {
  kvh::LinkConfig c;
  c.rate_hz = cfg_.rate_hz;
  if (const auto r = kvh::parse_rotfmt(cfg_.value(*fmt_, "rotfmt"))) c.rotfmt = *r;
  if (const auto u = kvh::parse_temp_units(cfg_.value(*fmt_, "tempunits"))) c.temp_units = *u;
  return c;
}

bool FogDevice::chance(double p) {
  return p > 0.0 && uniform_(rng_) < p;
}

std::optional<double> FogDevice::receive(std::span<const std::uint8_t> bytes, Bytes& out) {
  std::optional<double> new_rate;
  if (!parser_) return new_rate;  // a device without commands ignores what it is sent
  parser_->feed(bytes, [&](const desc::ParsedCommand& line) {
    if (const auto* err = std::get_if<desc::CommandError>(&line)) {
      const std::string e = codec_->error(err->what);
      out.insert(out.end(), e.begin(), e.end());
      return;
    }
    reply(std::get<desc::TextCommand>(line), out, new_rate);
  });
  return new_rate;
}

// The line was validated against the description (known name, a value it accepts).
void FogDevice::reply(const desc::TextCommand& c, Bytes& out, std::optional<double>& new_rate) {
  const auto text = [&](std::string_view name, std::string_view value) {
    const std::string s = codec_->echo(name, value);
    out.insert(out.end(), s.begin(), s.end());
  };
  const auto error = [&](std::string_view what) {
    const std::string e = codec_->error(what);
    out.insert(out.end(), e.begin(), e.end());
  };
  const auto& cmds = codec_->commands();
  if (const std::size_t n = codec_->binary_payload_size(c.name); n > 0) {
    // The built-in test record: every test passed (Format A's 0x7F per byte), one failed with
    // the bit_fail fault.
    std::vector<std::uint8_t> payload(n, kvh::kBitAllGood);
    if (faults_.bit_fail) payload[0] = 0x3F;
    const auto b = codec_->binary_reply(c.name, payload);
    out.insert(out.end(), b.begin(), b.end());
    return;
  }
  const bool is_enter = cmds.enter && c.name == cmds.enter->first;
  const bool is_leave = cmds.leave && c.name == cmds.leave->first;
  if (is_enter || is_leave) {
    // One command with two values (config,1 / config,0), or two commands.
    const auto& on = cmds.enter ? *cmds.enter : *cmds.leave;
    const auto& off = cmds.leave ? *cmds.leave : *cmds.enter;
    if (c.set) {
      if (is_enter && c.value == on.second) config_mode_ = true;
      else if (is_leave && c.value == off.second) config_mode_ = false;
      else return error("bad_value:" + c.name);
    }
    return text(c.name, config_mode_ ? on.second : off.second);
  }
  if (!fmt_->rate.command.empty() && c.name == fmt_->rate.command) {
    if (c.set) {
      double hz = 0.0;  // parse_line checked that it is a number in the described range
      std::from_chars(c.value.data(), c.value.data() + c.value.size(), hz);
      if (!desc::link_budget(*fmt_, hz, baud_).feasible)
        return error("bad_value:" + c.name);  // the baud cannot carry it
      cfg_.rate_hz = hz;
      encoder_.set_config(cfg_);
      new_rate = hz;
    }
    return text(c.name, desc::CommandCodec::number(cfg_.rate_hz));
  }
  for (std::size_t i = 0; i < fmt_->settings.size(); ++i) {
    const auto& st = fmt_->settings[i];
    if (st.command.empty() || st.command != c.name) continue;
    if (c.set && !cfg_.set(*fmt_, st.name, c.value)) return error("bad_value:" + c.name);
    encoder_.set_config(cfg_);
    return text(c.name, cfg_.value(*fmt_, st.name));
  }
  error("unknown_command:" + c.name);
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
    (bit < 8 * fmt_->sync.size() ? header_hit : payload_hit) = true;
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
  desc::FrameValues v;
  v.rate_dps[0] = o.rate_dps;  // the model's single axis on the first channel
  bool invalid = false;
  if (faults_.invalid_next > 0) {
    --faults_.invalid_next;
    invalid = true;
  } else {
    invalid = chance(faults_.invalid_rate);
  }
  v.valid = !invalid;
  for (auto& cv : v.channel_valid) cv = !invalid;
  const std::uint64_t modulo = fmt_->sequence ? fmt_->sequence->modulo : 256;
  v.sequence = seq_index_ % modulo;
  v.temperature_c = o.temperature_c;
  v.device_time_s = s.t_s - s.dt_s;  // the device clock at the start of the period
  const auto seq_byte = static_cast<std::uint8_t>(v.sequence & 0xFFu);
  const std::uint64_t index = seq_index_++;
  switch (drop) {
    case Drop::none:
      break;
    case Drop::stalled:
      ++stats_.stalled;
      return seq_byte;
    case Drop::overrun:
      ++stats_.overrun;
      return seq_byte;
    case Drop::disconnected:
      ++stats_.disconnected;
      return seq_byte;
    case Drop::no_listener:
      ++stats_.no_listener;
      return seq_byte;
  }
  // A delta-angle channel is this frame's own period's angle: encode at the period's rate.
  if (encoder_.config().rate_hz != 1.0 / s.dt_s) {  // a copy only when the period changes
    desc::FrameConfig period = cfg_;
    period.rate_hz = 1.0 / s.dt_s;
    encoder_.set_config(period);
  }
  Bytes frame = encoder_.encode(v);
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
    (pos < fmt_->sync.size() ? header_hit : payload_hit) = true;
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
    return seq_byte;
  }
  ++stats_.link_good;
  if (invalid) ++stats_.link_invalid;
  if (have_last_good_ && index > last_good_ + 1) {
    ++stats_.link_seq_gaps;
    stats_.link_missed += index - last_good_ - 1;
  }
  have_last_good_ = true;
  last_good_ = index;
  return seq_byte;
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
