#include "fogrig/mocks/control.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <sstream>

namespace fogrig::mocks {
namespace {

enum class Arg : std::uint8_t { axis, ms, count, probability, code };

struct Spec {
  std::string_view name;
  std::vector<Arg> fault_args;  // required
  std::vector<Arg> fault_optional;
  bool clearable;
  std::vector<Arg> clear_args;
};

const std::vector<Spec>& specs() {
  static const std::vector<Spec> s{
      {"drive", {Arg::axis}, {}, true, {Arg::axis}},
      {"overspeed", {Arg::axis}, {}, true, {Arg::axis}},
      {"estop", {}, {}, true, {}},
      {"guard", {}, {}, true, {}},
      {"local", {}, {}, true, {}},
      {"reply_delay", {Arg::ms}, {}, true, {}},
      {"drop_replies", {Arg::count}, {}, true, {}},
      {"drop_every", {Arg::count}, {}, true, {}},
      {"exception", {Arg::code}, {Arg::count}, true, {}},
      {"disconnect", {}, {}, false, {}},
      {"rtu_disconnect", {Arg::ms}, {}, false, {}},
      {"fog_ber", {Arg::probability}, {}, true, {}},
      {"fog_drop_bytes", {Arg::count}, {}, true, {}},
      {"fog_drop_byte_rate", {Arg::probability}, {}, true, {}},
      {"fog_invalid", {Arg::count}, {}, true, {}},
      {"fog_invalid_rate", {Arg::probability}, {}, true, {}},
      {"fog_seq_jump", {Arg::count}, {}, true, {}},
      {"fog_seq_jump_rate", {Arg::probability}, {}, true, {}},
      {"fog_stall", {Arg::ms}, {}, true, {}},
      {"fog_disconnect", {Arg::ms}, {}, false, {}},
      {"fog_bit_fail", {}, {}, true, {}},
  };
  return s;
}

std::vector<std::string> split(std::string_view line) {
  std::vector<std::string> out;
  std::istringstream in{std::string(line)};
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

// Returns an error message, or empty on success.
std::string convert(const std::string& word, Arg kind, double& out) {
  double v = 0.0;
  const auto [p, ec] = std::from_chars(word.data(), word.data() + word.size(), v);
  if (ec != std::errc{} || p != word.data() + word.size() || !std::isfinite(v))
    return "not a number: " + word;
  const bool integral = std::floor(v) == v;
  switch (kind) {
    case Arg::axis:
      if (!integral || v < 1 || v > 3) return "axis must be 1, 2 or 3: " + word;
      break;
    case Arg::ms:
      if (!integral || v < 1 || v > 3600000)
        return "milliseconds must be an integer in [1, 3600000]: " + word;
      break;
    case Arg::count:
      if (!integral || v < 0 || v > 1e15) return "count must be a non-negative integer: " + word;
      break;
    case Arg::probability:
      if (v < 0 || v > 1) return "rate must be in [0, 1]: " + word;
      break;
    case Arg::code:
      if (!integral || v < 1 || v > 11) return "exception code must be in [1, 11]: " + word;
      break;
  }
  out = v;
  return {};
}

}  // namespace

std::string control_names() {
  std::string s;
  for (const Spec& sp : specs()) s.append(s.empty() ? "" : " ").append(sp.name);
  return s + " all";
}

std::variant<ControlCommand, std::string> parse_control(std::string_view line) {
  const auto words = split(line);
  if (words.empty()) return std::string("empty command");
  ControlCommand c;
  const std::string& verb = words[0];
  if (verb == "stats" || verb == "help") {
    if (words.size() != 1) return verb + " takes no arguments";
    c.verb = verb == "stats" ? ControlVerb::stats : ControlVerb::help;
    c.text = verb;
    return c;
  }
  if (verb != "fault" && verb != "clear")
    return "unknown command: " + verb + " (fault, clear, stats, help)";
  c.verb = verb == "fault" ? ControlVerb::fault : ControlVerb::clear;
  if (words.size() < 2) return verb + " needs a fault name";
  c.name = words[1];
  if (c.name == "all") {
    if (c.verb != ControlVerb::clear || words.size() != 2) return std::string("use: clear all");
    c.text = "clear all";
    return c;
  }
  const Spec* spec = nullptr;
  for (const Spec& s : specs())
    if (s.name == c.name) spec = &s;
  if (!spec) return "unknown fault: " + c.name;
  if (c.verb == ControlVerb::clear && !spec->clearable)
    return c.name + " is one-shot, nothing to clear";
  const auto& required = c.verb == ControlVerb::fault ? spec->fault_args : spec->clear_args;
  const std::vector<Arg> none;
  const auto& optional = c.verb == ControlVerb::fault ? spec->fault_optional : none;
  const std::size_t given = words.size() - 2;
  if (given < required.size() || given > required.size() + optional.size())
    return verb + " " + c.name + ": expected " + std::to_string(required.size()) +
           (optional.empty() ? "" : "-" + std::to_string(required.size() + optional.size())) +
           " argument(s)";
  c.text = verb + " " + c.name;
  for (std::size_t i = 0; i < given; ++i) {
    const Arg kind = i < required.size() ? required[i] : optional[i - required.size()];
    double v = 0.0;
    if (auto err = convert(words[2 + i], kind, v); !err.empty()) return c.name + ": " + err;
    c.args.push_back(v);
    c.text += " " + words[2 + i];
  }
  return c;
}

}  // namespace fogrig::mocks
