// libFuzzer target: the description loader on arbitrary text. Beyond "no crash / no UB": a
// description that loads is usable: its summary prints, and the codecs built on it encode,
// decode and serve without fault (every command of a table map; a frame round trip).
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "fogrig/devices/description.hpp"
#include "fogrig/protocols/described_commands.hpp"
#include "fogrig/protocols/described_frame.hpp"
#include "fogrig/protocols/described_table.hpp"

namespace dev = fogrig::devices;
namespace desc = fogrig::protocols::desc;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const auto r = dev::parse_description(text, "fuzz.toml");
  if (r.ok() != (r.error_count() == 0 && r.description.has_value())) std::abort();
  if (!r.ok()) return 0;
  (void)dev::summary_text(*r.description);
  if (const auto& m = r.description->table) {
    const desc::TableCodec codec(m);
    auto reading = codec.reading();
    for (const auto& b : codec.connect_reads()) {
      const std::vector<std::uint16_t> words(b.read.count, 0x5A5A);
      codec.decode(b, words, reading);
    }
    desc::Arguments args;
    for (const auto& ri : dev::roles()) args.set(ri.role, 1.0);
    for (const auto& c : m->commands) {
      const auto e = codec.command(c.kind, 1, args);
      for (const auto& w : e.plan.writes)
        if (w.values.empty() || w.values.size() > dev::kMaxWriteBits) std::abort();
    }
    desc::RegisterImage img(m);
    (void)img.reading();
  }
  if (const auto& f = r.description->gyro) {
    desc::FrameEncoder enc(f);
    desc::FrameParser parser(f);
    std::vector<dev::FrameSample> out;
    const auto bytes = enc.encode(desc::FrameValues{});
    parser.feed(bytes, {}, out);
    parser.feed(bytes, {}, out);
    if (out.size() != 2) std::abort();  // what the encoder writes, the parser reads
    if (f->commands) {
      const desc::CommandCodec cc(f);
      for (const auto& [name, value] : cc.configure_sets(desc::FrameConfig::defaults(*f))) {
        std::string line = cc.set(name, value);
        line.resize(line.size() - f->commands->terminator.size());
        (void)cc.parse_line(line);
      }
    }
  }
  return 0;
}
