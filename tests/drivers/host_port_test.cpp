// The one endpoint grammar (fogrig/drivers/host_port.hpp; docs/plans.md, "Endpoints"): every
// spelling the three parsers before it accepted where they accepted it, IPv6 in brackets, and
// errors that name what is wrong.
#include "fogrig/drivers/host_port.hpp"

#include <gtest/gtest.h>

#include <string>

#include "fogrig/drivers/endpoints.hpp"

namespace {

namespace drv = fogrig::drivers;
using drv::HostPort;
using drv::PortRule;

HostPort hp(std::string host, std::optional<std::uint16_t> port) {
  return HostPort{std::move(host), port};
}

/// The message parse_host_port throws for `text` ("" when it does not throw).
std::string error_of(const std::string& text, PortRule rule = PortRule::required) {
  try {
    (void)drv::parse_host_port(text, rule);
  } catch (const drv::HostPortError& e) {
    return e.what();
  }
  return "";
}

TEST(HostPort, NamesAndIpv4WithAPort) {
  EXPECT_EQ(drv::parse_host_port("127.0.0.1:1502"), hp("127.0.0.1", 1502));
  EXPECT_EQ(drv::parse_host_port("10.0.0.5:502"), hp("10.0.0.5", 502));
  EXPECT_EQ(drv::parse_host_port("localhost:8080"), hp("localhost", 8080));
  EXPECT_EQ(drv::parse_host_port("rig-pc.lab:65535"), hp("rig-pc.lab", 65535));
  EXPECT_EQ(drv::parse_host_port("host:00502"), hp("host", 502));
}

TEST(HostPort, Ipv6InBrackets) {
  EXPECT_EQ(drv::parse_host_port("[::1]:1502"), hp("::1", 1502));
  EXPECT_EQ(drv::parse_host_port("[fe80::1]:502"), hp("fe80::1", 502));
  EXPECT_EQ(drv::parse_host_port("[fe80::1%eth0]:502"), hp("fe80::1%eth0", 502));
  // Brackets around any host were taken before (plans, fogrig table --tcp): still are.
  EXPECT_EQ(drv::parse_host_port("[127.0.0.1]:80"), hp("127.0.0.1", 80));
}

TEST(HostPort, Ipv6WithoutBracketsIsReadAsTheOldParsersReadIt) {
  // Ambiguous (fe80::1:502 is an address too): where a port is required, the last group is the
  // port when what is before it is an IPv6 address, as fogrig table --tcp, --listen and
  // fogrig-mock --tcp read it.
  EXPECT_EQ(drv::parse_host_port("fe80::1:502"), hp("fe80::1", 502));
  EXPECT_EQ(drv::parse_host_port("::1:8080", PortRule::zero_ok), hp("::1", 8080));
  EXPECT_EQ(drv::parse_host_port("::1:0", PortRule::zero_ok), hp("::1", 0));
  // An address alone has no port.
  EXPECT_NE(error_of("::1").find("'::1' is an IPv6 address without a port (want [::1]:PORT)"),
            std::string::npos)
      << error_of("::1");
  EXPECT_NE(error_of("2001:db8::1").find("without a port"), std::string::npos);
  EXPECT_NE(error_of("fe80::1:abcd").find("without a port"), std::string::npos);
  // Where the port is optional (a Host header) it cannot be told apart: refused.
  EXPECT_NE(error_of("fe80::1:502", PortRule::optional).find("ambiguous"), std::string::npos);
  // Colons in something that is no IPv6 address.
  EXPECT_NE(error_of("a:b:c").find("the host 'a:b' in 'a:b:c' is not an IPv6 address"),
            std::string::npos)
      << error_of("a:b:c");
}

TEST(HostPort, PortRules) {
  EXPECT_EQ(drv::parse_host_port("127.0.0.1:0", PortRule::zero_ok), hp("127.0.0.1", 0));
  EXPECT_NE(error_of("host:0").find("the port 0 in 'host:0' is outside 1..65535"),
            std::string::npos)
      << error_of("host:0");
  EXPECT_NE(error_of("host:70000", PortRule::zero_ok).find("outside 0..65535"),
            std::string::npos);
  EXPECT_NE(error_of("host:99999999999999999999").find("outside 1..65535"), std::string::npos);
  EXPECT_EQ(drv::parse_host_port("localhost", PortRule::optional), hp("localhost", std::nullopt));
  EXPECT_EQ(drv::parse_host_port("[::1]", PortRule::optional), hp("::1", std::nullopt));
  EXPECT_EQ(drv::parse_host_port("[::1]:80", PortRule::optional), hp("::1", 80));
  EXPECT_EQ(drv::parse_host_port("rig.lab:8080", PortRule::optional), hp("rig.lab", 8080));
}

TEST(HostPort, ErrorsNameWhatIsWrong) {
  EXPECT_EQ(error_of(""), "no address given (want HOST:PORT)");
  EXPECT_EQ(error_of("localhost"), "'localhost' has no port (want HOST:PORT, e.g. 127.0.0.1:502)");
  EXPECT_EQ(error_of(":502"), "':502' has no host (want HOST:PORT)");
  EXPECT_EQ(error_of("host:"), "'host:' has an empty port (want HOST:PORT)");
  EXPECT_EQ(error_of("host:12a"), "the port '12a' in 'host:12a' is not a number");
  EXPECT_EQ(error_of("host:+80"), "the port '+80' in 'host:+80' is not a number");
  EXPECT_EQ(error_of("[::1"), "'[::1' has no ']' closing the address after '['");
  EXPECT_EQ(error_of("[::1]80"), "'[::1]80' has '80' after ']' (want [::1]:PORT)");
  EXPECT_EQ(error_of("[::1]"), "'[::1]' has no port (want [::1]:PORT)");
  EXPECT_EQ(error_of("[]:80"), "'[]:80' has nothing between '[' and ']'");
  EXPECT_EQ(error_of("my host:80"),
            "the host 'my host' in 'my host:80' has a blank, a control character or a bracket");
  EXPECT_EQ(error_of("a]b:80"),
            "the host 'a]b' in 'a]b:80' has a blank, a control character or a bracket");
  EXPECT_FALSE(drv::try_parse_host_port("nonsense"));
  EXPECT_TRUE(drv::try_parse_host_port("nonsense:1"));
}

TEST(HostPort, FormatReadsBack) {
  for (const auto& [host, port] : std::vector<std::pair<std::string, std::uint16_t>>{
           {"127.0.0.1", 502}, {"::1", 1502}, {"fe80::1%eth0", 80}, {"rig.lab", 65535}}) {
    const auto text = drv::format_host_port(host, port);
    EXPECT_EQ(drv::parse_host_port(text), hp(host, port)) << text;
  }
  EXPECT_EQ(drv::format_host_port("::1", 502), "[::1]:502");
  // The driver's description of an IPv6 table names it in brackets.
  EXPECT_EQ(drv::TurntableEndpoint::tcp("::1", 1502).describe(), "tcp://[::1]:1502");
}

TEST(HostPort, TurntableEndpointParsesByTheSameGrammar) {
  EXPECT_EQ(drv::TurntableEndpoint::parse_tcp("fe80::1:502")->host, "fe80::1");
  EXPECT_EQ(drv::TurntableEndpoint::parse_tcp("[fe80::1]:502")->port, 502);
  EXPECT_FALSE(drv::TurntableEndpoint::parse_tcp("::1"));
  EXPECT_FALSE(drv::TurntableEndpoint::parse_tcp("host:0"));
}

}  // namespace
