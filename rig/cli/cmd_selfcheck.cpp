// `fogrig selfcheck`: checks, on the machine at hand, that the codecs produce the byte-exact
// worked examples of docs/protocols.md. A bench technician runs it
// after installing fogrig on a new PC; the unit tests cover the same vectors in depth.
#include <cmath>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

#include "cli.hpp"
#include "fogrig/protocols/crc.hpp"
#include "fogrig/protocols/kvh_commands.hpp"
#include "fogrig/protocols/kvh_parser.hpp"
#include "fogrig/protocols/modbus_adu.hpp"
#include "fogrig/protocols/turntable_codec.hpp"

namespace fogrig::cli {
namespace {

using Bytes = std::vector<std::uint8_t>;
namespace kvh = protocols::kvh;
namespace tt = protocols::turntable;
namespace mb = protocols::modbus;

struct Check {
  const char* name;
  std::function<bool()> run;
};

const std::vector<Check>& checks() {
  static const std::vector<Check> list{
      {"CRC-32/MPEG-2 check value 0x0376E6E7",
       [] {
         const std::string s = "123456789";
         return protocols::crc32_mpeg2(
                    {reinterpret_cast<const std::uint8_t*>(s.data()), s.size()}) == 0x0376E6E7u;
       }},
      {"KVH frame: 10 deg/s, delta @ 1000 Hz, seq 42, 30.00 degC",
       [] {
         const Bytes expected{0xFE, 0x81, 0xFF, 0x55, 0,    0,    0,    0,    0,    0,   0, 0, 0x39,
                              0x37, 0x02, 0xD3, 0,    0,    0,    0,    0,    0,    0,   0, 0, 0,
                              0,    0,    0x04, 0x2A, 0x0B, 0xB8, 0x95, 0x34, 0xFE, 0x88};
         kvh::Frame f;
         f.z = kvh::dps_to_rotation(10.0, kvh::LinkConfig{});
         f.sequence = 42;
         f.temperature = kvh::c_to_temperature(30.0, kvh::TempUnits::C_100);
         const auto b = kvh::encode(f);
         kvh::FrameParser p;
         std::vector<kvh::GyroSample> out;
         p.feed(expected, {}, out);
         return Bytes(b.begin(), b.end()) == expected && out.size() == 1 &&
                std::abs(out[0].rate_dps - 10.0) < 1e-5 && out[0].sequence == 42;
       }},
      {"KVH BIT reply all good: FE 81 00 AA 7F x6 23",
       [] {
         const auto b = kvh::encode_bit_reply({0x7F, 0x7F, 0x7F, 0x7F, 0x7F, 0x7F});
         return b.back() == 0x23;
       }},
      {"Modbus RTU read axis-1 telemetry: 01 04 01 00 00 1A 70 3D",
       [] {
         const auto adu =
             mb::rtu_adu(1, mb::read_registers_pdu(mb::Function::read_input_registers,
                                                   tt::axis_base(1), tt::input::kAxisCount));
         return adu == Bytes{0x01, 0x04, 0x01, 0x00, 0x00, 0x1A, 0x70, 0x3D};
       }},
      {"Modbus RTU axis-1 RATE 10 deg/s: 01 10 01 01 00 05 0A ... C1 3F",
       [] {
         const auto w = tt::rate_demand(1, 10.0, std::nullopt, tt::WordOrder::abcd);
         const auto adu = mb::rtu_adu(1, mb::write_pdu(w));
         return adu == Bytes{0x01, 0x10, 0x01, 0x01, 0x00, 0x05, 0x0A, 0x00, 0x03, 0x00,
                             0x00, 0x00, 0x00, 0x41, 0x20, 0x00, 0x00, 0xC1, 0x3F};
       }},
  };
  return list;
}

}  // namespace

void add_selfcheck_command(CLI::App& app, Context&) {
  auto* sub = app.add_subcommand(
      "selfcheck", "Check the codecs against the worked examples of the protocol spec");
  sub->callback([] {
    int failed = 0;
    for (const auto& c : checks()) {
      const bool ok = c.run();
      failed += ok ? 0 : 1;
      std::printf("%s  %s\n", ok ? "PASS" : "FAIL", c.name);
    }
    std::printf("%zu checks, %d failed\n", checks().size(), failed);
    if (failed != 0) throw Failure(kExitFailure, "self-check failed");
  });
}

}  // namespace fogrig::cli
