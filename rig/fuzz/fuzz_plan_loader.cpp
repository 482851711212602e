// libFuzzer target: the experiment plan loader (TOML parse, schema checks, generator expansion,
// timeline, limit and cable-wrap checks, filter-parameter checks) on arbitrary text. Beyond "no
// crash / no UB / no hang": a plan reported ok must have a timeline, and diagnostics must carry a
// message.
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "fogrig/rig/plan_loader.hpp"
#include "fogrig/rig/plan_timeline.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  fogrig::rig::plan::LoadOptions opt;
  opt.max_steps = 2000;  // keep each input fast; the limit itself is what is being exercised
  const auto r = fogrig::rig::plan::parse_plan(text, "/nonexistent/fuzz.toml", opt);
  for (const auto& d : r.diagnostics)
    if (d.message.empty()) std::abort();
  if (r.ok()) {
    const auto tl = fogrig::rig::plan::compute_timeline(*r.plan);
    (void)tl;
  }
  return 0;
}
