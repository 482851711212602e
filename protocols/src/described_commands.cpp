#include "fogrig/protocols/described_commands.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>
#include <stdexcept>

namespace fogrig::protocols::desc {
namespace {

bool printable(std::uint8_t b) { return b >= 0x20 && b < 0x7F; }

// A template such as "={name},{value}": literals around placeholders.
struct Template {
  std::vector<std::string> literals;  // slots.size() + 1
  std::vector<std::string> slots;     // "name", "value", "what"

  static Template parse(std::string_view t) {
    Template out;
    std::string lit;
    for (std::size_t i = 0; i < t.size();) {
      if (t[i] == '{') {
        const auto end = t.find('}', i);
        if (end != std::string_view::npos) {
          const auto slot = t.substr(i + 1, end - i - 1);
          if (slot == "name" || slot == "value" || slot == "what") {
            out.literals.push_back(lit);
            lit.clear();
            out.slots.emplace_back(slot);
            i = end + 1;
            continue;
          }
        }
      }
      lit += t[i++];
    }
    out.literals.push_back(lit);
    return out;
  }

  [[nodiscard]] std::string render(std::string_view name, std::string_view value) const {
    std::string s = literals[0];
    for (std::size_t i = 0; i < slots.size(); ++i) {
      s += slots[i] == "name" ? name : value;
      s += literals[i + 1];
    }
    return s;
  }

  // Fills `out` (slot -> text); each placeholder ends at the first occurrence of the literal
  // after it, the last one at the suffix.
  bool match(std::string_view line, std::map<std::string, std::string>& out) const {
    if (!line.starts_with(literals[0])) return false;
    const std::string& suffix = literals.back();
    if (slots.empty()) return line == literals[0];
    if (line.size() < literals[0].size() + suffix.size() || !line.ends_with(suffix)) return false;
    std::string_view rest = line.substr(literals[0].size(), line.size() - literals[0].size() - suffix.size());
    for (std::size_t i = 0; i < slots.size(); ++i) {
      if (i + 1 == slots.size()) {
        out[slots[i]] = std::string(rest);
        break;
      }
      const std::string& sep = literals[i + 1];
      const auto at = sep.empty() ? std::string_view::npos : rest.find(sep);
      if (at == std::string_view::npos) return false;
      out[slots[i]] = std::string(rest.substr(0, at));
      rest.remove_prefix(at + sep.size());
    }
    return true;
  }
};

std::optional<double> parse_number(std::string_view s) {
  double v = 0.0;
  const auto* end = s.data() + s.size();
  const auto [p, ec] = std::from_chars(s.data(), end, v);
  if (ec != std::errc{} || p != end || !std::isfinite(v)) return std::nullopt;
  return v;
}

bool all_printable(std::string_view s) {
  return std::all_of(s.begin(), s.end(), [](char c) { return printable(static_cast<std::uint8_t>(c)); });
}

}  // namespace

CommandCodec::CommandCodec(std::shared_ptr<const devices::FrameFormat> format)
    : fmt_(std::move(format)), cmd_(fmt_->commands ? &*fmt_->commands : nullptr) {
  if (!cmd_) throw std::invalid_argument("frame format '" + fmt_->name + "' describes no commands");
}

std::string CommandCodec::number(double v) {
  char buf[32];
  const auto [p, ec] = std::to_chars(buf, buf + sizeof buf, v);
  return ec == std::errc{} ? std::string(buf, p) : std::string("nan");
}

std::string CommandCodec::set(std::string_view name, std::string_view value) const {
  return Template::parse(cmd_->set).render(name, value) + cmd_->terminator;
}

std::string CommandCodec::query(std::string_view name) const {
  return Template::parse(cmd_->query).render(name, {}) + cmd_->terminator;
}

std::vector<std::pair<std::string, std::string>> CommandCodec::configure_sets(
    const FrameConfig& cfg) const {
  std::vector<std::pair<std::string, std::string>> out;
  if (cmd_->enter) out.push_back(*cmd_->enter);
  if (!fmt_->rate.command.empty()) out.emplace_back(fmt_->rate.command, number(cfg.rate_hz));
  for (std::size_t i = 0; i < fmt_->settings.size(); ++i) {
    const auto& st = fmt_->settings[i];
    if (st.command.empty()) continue;
    const std::size_t v = i < cfg.settings.size() ? cfg.settings[i] : st.default_index;
    out.emplace_back(st.command, st.values[v < st.values.size() ? v : st.default_index]);
  }
  if (cmd_->leave) out.push_back(*cmd_->leave);
  return out;
}

ParsedCommand CommandCodec::parse_line(std::string_view line) const {
  if (line.size() > cmd_->max_line) return CommandError{"line_too_long"};
  const Template set_t = Template::parse(cmd_->set);
  const Template query_t = Template::parse(cmd_->query);
  const bool maybe_set = line.starts_with(set_t.literals[0]) && line.size() > set_t.literals[0].size();
  const bool maybe_query =
      line.starts_with(query_t.literals[0]) && line.size() > query_t.literals[0].size();
  if (!maybe_set && !maybe_query) return CommandError{"syntax"};
  if (!all_printable(line)) return CommandError{"syntax"};
  TextCommand c;
  std::map<std::string, std::string> got;
  if (maybe_set && set_t.match(line, got) && !got["name"].empty()) {
    c.set = true;
    c.name = got["name"];
    c.value = got["value"];
  } else if (maybe_query && !maybe_set) {
    got.clear();
    if (!query_t.match(line, got)) return CommandError{"syntax"};
    c.name = got["name"];
    // A query carries no value: the set's separator in it is a malformed line.
    const std::string& sep = set_t.literals.size() > 2 ? set_t.literals[1] : std::string{};
    if (c.name.empty() || (!sep.empty() && c.name.find(sep) != std::string::npos))
      return CommandError{"syntax"};
  } else {
    return CommandError{"syntax"};
  }
  const std::string& n = c.name;
  const bool is_rate = !fmt_->rate.command.empty() && n == fmt_->rate.command;
  const bool is_mode = (cmd_->enter && n == cmd_->enter->first) || (cmd_->leave && n == cmd_->leave->first);
  const devices::Setting* setting = nullptr;
  for (const auto& st : fmt_->settings)
    if (!st.command.empty() && st.command == n) setting = &st;
  const bool is_binary = std::any_of(cmd_->binary.begin(), cmd_->binary.end(),
                                     [&](const devices::BinaryReply& b) { return b.name == n; });
  if (!is_rate && !is_mode && !setting && !is_binary) return CommandError{"unknown_command:" + n};
  if (!c.set) return c;
  if (is_binary) return CommandError{"read_only:" + n};
  bool ok = false;
  if (is_mode)
    ok = (cmd_->enter && n == cmd_->enter->first && c.value == cmd_->enter->second) ||
         (cmd_->leave && n == cmd_->leave->first && c.value == cmd_->leave->second);
  if (is_rate) {
    const auto hz = parse_number(c.value);
    ok = hz && *hz >= fmt_->rate.min_hz && *hz <= fmt_->rate.max_hz;
  }
  if (setting) ok = setting->find(c.value) >= 0;
  if (!ok) return CommandError{"bad_value:" + n};
  return c;
}

std::string CommandCodec::echo(std::string_view name, std::string_view value) const {
  return Template::parse(cmd_->reply).render(name, value) + cmd_->terminator;
}

std::string CommandCodec::error(std::string_view what) const {
  return Template::parse(cmd_->error).render({}, what) + cmd_->terminator;
}

std::size_t CommandCodec::binary_payload_size(std::string_view name) const noexcept {
  for (const auto& b : cmd_->binary)
    if (b.name == name)
      return b.length - b.sync.size() - (b.checksum ? devices::checksum_size(b.checksum->kind) : 0);
  return 0;
}

std::vector<std::uint8_t> CommandCodec::binary_reply(std::string_view name,
                                                     std::span<const std::uint8_t> payload) const {
  for (const auto& b : cmd_->binary) {
    if (b.name != name) continue;
    if (payload.size() != binary_payload_size(name)) return {};
    std::vector<std::uint8_t> out(b.length, 0);
    std::copy(b.sync.begin(), b.sync.end(), out.begin());
    // The payload fills every byte that is neither sync nor checksum, in order.
    std::size_t p = 0;
    for (std::size_t i = b.sync.size(); i < b.length; ++i) {
      const bool in_checksum =
          b.checksum && i >= b.checksum->at && i < b.checksum->at + devices::checksum_size(b.checksum->kind);
      if (!in_checksum) out[i] = payload[p++];
    }
    if (b.checksum) put_checksum(*b.checksum, out);
    return out;
  }
  return {};
}

// ---- device side: lines ---------------------------------------------------------------------

std::optional<ParsedCommand> CommandLineParser::push(std::uint8_t b) {
  const std::string& term = codec_->commands().terminator;
  if (b == static_cast<std::uint8_t>(term.back())) {
    std::string line;
    line.swap(line_);
    // The rest of the terminator ("\r" of "\r\n") is stripped when present.
    const std::string_view head(term.data(), term.size() - 1);
    if (!head.empty() && std::string_view(line).ends_with(head)) line.resize(line.size() - head.size());
    const bool overflow = overflow_;
    overflow_ = false;
    if (overflow) return ParsedCommand{CommandError{"line_too_long"}};
    if (line.empty()) return std::nullopt;  // blank lines are ignored, as a terminal would send
    return codec_->parse_line(line);
  }
  if (line_.size() > codec_->commands().max_line) {
    overflow_ = true;  // keep swallowing until the line ends, then report once
    return std::nullopt;
  }
  line_.push_back(static_cast<char>(b));
  return std::nullopt;
}

// ---- host side: replies ---------------------------------------------------------------------

ReplyParser::ReplyParser(std::shared_ptr<const devices::FrameFormat> format)
    : fmt_(std::move(format)), cmd_(fmt_->commands ? &*fmt_->commands : nullptr) {
  if (!cmd_) throw std::invalid_argument("frame format '" + fmt_->name + "' describes no commands");
}

bool ReplyParser::next(std::size_t& pos, Reply& out) {
  const std::uint8_t* data = buf_.data();
  const std::size_t size = buf_.size();
  const auto& f = *fmt_;
  const std::string& term = cmd_->terminator;
  const auto end_byte = static_cast<std::uint8_t>(term.back());
  auto starts_record = [&](std::uint8_t b) {
    if (b == f.sync[0]) return true;
    return std::any_of(cmd_->binary.begin(), cmd_->binary.end(),
                       [&](const devices::BinaryReply& r) { return r.sync[0] == b; });
  };
  auto prefix = [&](const std::vector<std::uint8_t>& sync, std::size_t i) {
    const std::size_t have = std::min(size - i, sync.size());
    return std::equal(sync.begin(), sync.begin() + static_cast<std::ptrdiff_t>(have), data + i);
  };
  std::size_t line_start = pos;
  std::size_t i = pos;
  while (i < size) {
    const std::uint8_t b = data[i];
    if (starts_record(b)) {
      // A binary record starts here: a binary reply or a stray data frame.
      if (i > line_start) garbage_bytes_ += i - line_start;  // an unterminated text fragment
      const std::size_t have = size - i;
      for (const auto& r : cmd_->binary)
        if (prefix(r.sync, i) && have < r.sync.size()) {
          pos = i;
          return false;
        }
      if (prefix(f.sync, i) && have < f.sync.size()) {
        pos = i;
        return false;
      }
      const devices::BinaryReply* reply = nullptr;
      for (const auto& r : cmd_->binary)
        if (prefix(r.sync, i)) {
          reply = &r;
          break;
        }
      if (reply) {
        if (have < reply->length) {
          pos = i;
          return false;
        }
        BinaryRecord rec;
        rec.name = reply->name;
        rec.bytes.assign(data + i, data + i + reply->length);
        rec.checksum_ok = !reply->checksum || checksum_ok(*reply->checksum, rec.bytes);
        pos = i + reply->length;
        out = std::move(rec);
        return true;
      }
      if (prefix(f.sync, i)) {
        if (have < f.length) {
          pos = i;
          return false;
        }
        if (checksum_ok(f.checksum, std::span<const std::uint8_t>(data + i, f.length))) {
          ++frames_skipped_;
          i += f.length;
        } else {
          ++garbage_bytes_;
          ++i;
        }
        line_start = i;
        continue;
      }
      ++garbage_bytes_;
      line_start = ++i;
      continue;
    }
    if (b == end_byte) {
      std::string_view line(reinterpret_cast<const char*>(data) + line_start, i - line_start);
      const std::string_view head(term.data(), term.size() - 1);
      if (!head.empty() && line.ends_with(head)) line.remove_suffix(head.size());
      i += 1;
      line_start = i;
      pos = i;
      if (line.empty()) continue;
      std::map<std::string, std::string> got;
      if (Template::parse(cmd_->error).match(line, got)) {
        out = ErrorReply{got["what"]};
        return true;
      }
      got.clear();
      if (Template::parse(cmd_->reply).match(line, got)) {
        out = Echo{got["name"], got["value"]};
        return true;
      }
      garbage_bytes_ += line.size();
      continue;
    }
    if (!printable(b) && term.find(static_cast<char>(b)) == std::string::npos) {
      garbage_bytes_ += i - line_start + 1;
      line_start = ++i;
      continue;
    }
    if (i - line_start >= cmd_->max_line + 2) {  // runaway text without a line end
      garbage_bytes_ += i - line_start;
      line_start = i;
    }
    ++i;
  }
  pos = line_start;  // keep the partial line for the next chunk
  return false;
}

}  // namespace fogrig::protocols::desc
