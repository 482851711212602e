// libFuzzer target, differential: the generic frame parser driven by kvh-format-a.toml and the
// hand-written KVH parser on the same arbitrary bytes, in arbitrary chunks, must give the same
// samples and counters (the first byte chooses the chunking, as fuzz_kvh_frame_parser does).
#include <bit>
#include <cstdint>
#include <cstdlib>
#include <span>
#include <vector>

#include "fogrig/devices/description.hpp"
#include "fogrig/protocols/described_frame.hpp"
#include "fogrig/protocols/kvh_parser.hpp"

namespace kvh = fogrig::protocols::kvh;
namespace desc = fogrig::protocols::desc;
namespace dev = fogrig::devices;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  static const auto fmt = dev::shipped_gyro("kvh-format-a");
  const std::uint8_t seed = data[0];
  const std::span<const std::uint8_t> bytes(data + 1, size - 1);
  kvh::LinkConfig cfg{seed & 1 ? kvh::RotFmt::rate : kvh::RotFmt::delta, seed & 2 ? 100.0 : 1000.0,
                      seed & 4 ? kvh::TempUnits::C : kvh::TempUnits::C_100};
  auto gcfg = desc::FrameConfig::defaults(*fmt);
  gcfg.rate_hz = cfg.rate_hz;
  gcfg.set(*fmt, "rotfmt", kvh::to_string(cfg.rotfmt));
  gcfg.set(*fmt, "tempunits", kvh::to_string(cfg.temp_units));
  kvh::FrameParser a(cfg);
  desc::FrameParser b(fmt, gcfg);
  std::vector<kvh::GyroSample> sa;
  std::vector<dev::FrameSample> sb;
  std::size_t pos = 0, step = 1 + seed % 41;
  while (pos < bytes.size()) {
    const std::size_t n = std::min(step, bytes.size() - pos);
    a.feed(bytes.subspan(pos, n), {}, sa);
    b.feed(bytes.subspan(pos, n), {}, sb);
    pos += n;
    step = 1 + (step * 7 + 3) % 53;
  }
  const auto& ca = a.counters();
  const auto& cb = b.counters();
  if (ca.bytes != cb.bytes || ca.frames != cb.frames || ca.crc_errors != cb.crc_errors ||
      ca.resync_bytes != cb.resync_bytes || ca.seq_gaps != cb.seq_gaps || ca.missed != cb.missed ||
      ca.invalid != cb.invalid || a.pending() != b.pending() || sa.size() != sb.size())
    std::abort();
  for (std::size_t i = 0; i < sa.size(); ++i) {
    const auto& x = sa[i];
    const auto& y = sb[i];
    if (x.sequence != y.sequence || x.status != y.status || x.valid != y.valid ||
        x.device_index != y.device_index || x.missed_before != y.missed_before ||
        std::bit_cast<std::uint32_t>(x.raw_z) != y.raw_bits[0] ||
        std::bit_cast<std::uint64_t>(x.temperature_c) != std::bit_cast<std::uint64_t>(*y.temperature_c) ||
        (x.rate_dps == x.rate_dps
             ? std::bit_cast<std::uint64_t>(x.rate_dps) != std::bit_cast<std::uint64_t>(y.rate_dps[0])
             : y.rate_dps[0] == y.rate_dps[0]))
      std::abort();
  }
  return 0;
}
