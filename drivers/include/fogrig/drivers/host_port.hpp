#pragma once
/// The one parser of network endpoints ("HOST:PORT") that everything taking one uses: a plan's
/// `devices.table.tcp`, `fogrig run --table`, `fogrig table --tcp`, `fogrig serve --listen`,
/// `fogrig run --monitor`, `fogrig-mock --tcp`, and the Host header the monitor checks. Part of
/// driver_api because fogrig and fogrig-mock both take endpoints (as input_checks.hpp).
///
/// Grammar (docs/plans.md, "Endpoints"):
///
///   endpoint = host ":" port | "[" host "]" ":" port
///            | ipv6 ":" port          ; without brackets: read as the parsers before it did
///   host     = a name, an IPv4 address or an IPv6 address (in brackets; a zone id, %eth0, may
///              follow it); no blanks, control characters or brackets inside
///   port     = decimal digits, 1..65535 (0 too where a listener takes it: a free port)
///
/// `fe80::1:502` (an IPv6 address and a port without brackets) is ambiguous: it is also the
/// address fe80::1:502. Where a port is required it is read, as fogrig always read it where it
/// took it (fogrig table --tcp, --listen, --monitor, fogrig-mock --tcp), as the address before
/// the last ':' and that port, and only when what is before is an IPv6 address; `[fe80::1]:502`
/// says it without doubt. Where the port is optional (a Host header) it is refused. An IPv6
/// address alone (`::1`) has no port: refused where one is required.
///
/// Errors name the text and what is wrong with it (no port, a port that is no number or out of
/// range, an empty host, a missing ']', a host with ':' that is no IPv6 address).
#include <arpa/inet.h>
#include <netinet/in.h>

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

namespace fogrig::drivers {

/// What the port may be.
enum class PortRule : std::uint8_t {
  required,   ///< HOST:PORT, PORT in 1..65535 (a peer to connect to)
  zero_ok,    ///< HOST:PORT, PORT in 0..65535 (a socket to listen on: 0 picks a free port)
  optional,   ///< HOST or HOST:PORT, PORT in 1..65535 (an HTTP Host header)
};

struct HostPort {
  std::string host;  ///< a name or an address, without brackets
  std::optional<std::uint16_t> port;  ///< set unless PortRule::optional and none was given
  friend bool operator==(const HostPort&, const HostPort&) = default;
};

/// A malformed endpoint: what() names the text and what is wrong with it.
class HostPortError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// An IPv6 address literal (without brackets; a non-empty zone id after '%' allowed).
[[nodiscard]] inline bool is_ipv6_address(std::string_view text) {
  const auto pct = text.find('%');
  if (pct != std::string_view::npos && pct + 1 == text.size()) return false;
  const std::string addr(text.substr(0, pct));
  in6_addr out{};
  return ::inet_pton(AF_INET6, addr.c_str(), &out) == 1;
}

/// Parses `text` by the grammar above; throws HostPortError.
[[nodiscard]] inline HostPort parse_host_port(std::string_view text,
                                              PortRule rule = PortRule::required) {
  const std::string t(text);
  const std::string want = rule == PortRule::optional ? "HOST or HOST:PORT" : "HOST:PORT";
  const unsigned low = rule == PortRule::zero_ok ? 0 : 1;
  const auto fail = [](const std::string& why) -> HostPortError { return HostPortError(why); };
  if (text.empty()) throw fail("no address given (want " + want + ")");

  const auto check_host = [&](std::string_view host) {
    if (host.empty()) throw fail("'" + t + "' has no host (want " + want + ")");
    for (const char c : host)
      if (static_cast<unsigned char>(c) <= ' ' || c == 0x7f || c == '[' || c == ']')
        throw fail("the host '" + std::string(host) + "' in '" + t +
                   "' has a blank, a control character or a bracket");
  };
  const auto read_port = [&](std::string_view digits) -> std::uint16_t {
    if (digits.empty()) throw fail("'" + t + "' has an empty port (want " + want + ")");
    if (digits.find_first_not_of("0123456789") != std::string_view::npos)
      throw fail("the port '" + std::string(digits) + "' in '" + t + "' is not a number");
    unsigned long v = 0;
    for (const char c : digits) {
      v = v * 10 + static_cast<unsigned long>(c - '0');
      if (v > 65535) break;  // out of range whatever follows
    }
    if (v < low || v > 65535)
      throw fail("the port " + std::string(digits) + " in '" + t + "' is outside " +
                 std::to_string(low) + "..65535");
    return static_cast<std::uint16_t>(v);
  };

  HostPort r;
  if (text.front() == '[') {
    const auto close = text.find(']');
    if (close == std::string_view::npos)
      throw fail("'" + t + "' has no ']' closing the address after '['");
    const auto host = text.substr(1, close - 1);
    if (host.empty()) throw fail("'" + t + "' has nothing between '[' and ']'");
    check_host(host);
    r.host = std::string(host);
    const auto rest = text.substr(close + 1);
    if (rest.empty()) {
      if (rule != PortRule::optional)
        throw fail("'" + t + "' has no port (want [" + r.host + "]:PORT)");
      return r;
    }
    if (rest.front() != ':')
      throw fail("'" + t + "' has '" + std::string(rest) + "' after ']' (want [" + r.host +
                 "]:PORT)");
    r.port = read_port(rest.substr(1));
    return r;
  }

  const auto colon = text.find(':');
  if (colon == std::string_view::npos) {
    check_host(text);
    if (rule != PortRule::optional)
      throw fail("'" + t + "' has no port (want " + want + ", e.g. 127.0.0.1:502)");
    r.host = t;
    return r;
  }
  if (text.find(':', colon + 1) == std::string_view::npos) {  // HOST:PORT
    check_host(text.substr(0, colon));
    r.host = std::string(text.substr(0, colon));
    r.port = read_port(text.substr(colon + 1));
    return r;
  }
  // Two colons or more without brackets: an IPv6 address, with a port or without.
  if (rule == PortRule::optional)
    throw fail("'" + t + "' is ambiguous: an IPv6 address goes in brackets ([ADDR] or " +
               "[ADDR]:PORT)");
  const auto last = text.rfind(':');
  const auto host = text.substr(0, last);
  const auto tail = text.substr(last + 1);
  const bool digits =
      !tail.empty() && tail.find_first_not_of("0123456789") == std::string_view::npos;
  const bool host_v6 = is_ipv6_address(host);
  if (host_v6 && digits) {
    r.host = std::string(host);
    r.port = read_port(tail);
    return r;
  }
  if (is_ipv6_address(text))
    throw fail("'" + t + "' is an IPv6 address without a port (want [" + t + "]:PORT)");
  if (host_v6) (void)read_port(tail);  // names what is wrong with the port
  throw fail("the host '" + std::string(host) + "' in '" + t +
             "' is not an IPv6 address (a name or an IPv4 address has no ':'; an IPv6 address "
             "goes in brackets, e.g. [::1]:502)");
}

/// The same, nullopt instead of an error.
[[nodiscard]] inline std::optional<HostPort> try_parse_host_port(
    std::string_view text, PortRule rule = PortRule::required) {
  try {
    return parse_host_port(text, rule);
  } catch (const HostPortError&) {
    return std::nullopt;
  }
}

/// "HOST:PORT", with an IPv6 host in brackets ("[::1]:502"): what parse_host_port reads back.
[[nodiscard]] inline std::string format_host_port(const std::string& host, std::uint16_t port) {
  const bool v6 = host.find(':') != std::string::npos;
  return (v6 ? "[" + host + "]" : host) + ":" + std::to_string(port);
}

}  // namespace fogrig::drivers
