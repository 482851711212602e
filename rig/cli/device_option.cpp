// The `--table-device` / `--gyro-device` options of the tools: one loader for both, so a bad
// description reads the same whichever device it was meant for (docs/devices.md).
#include <cstdio>
#include <string>
#include <system_error>

#include "cli.hpp"
#include "fogrig/devices/description.hpp"

namespace fogrig::cli {

devices::Description load_device_option(std::string_view option, const std::string& spec,
                                        devices::DescriptionKind want) {
  const std::string head = std::string(option) + " " + spec + ": ";
  devices::LoadResult r;
  try {
    r = devices::load_description(spec);
  } catch (const std::system_error& e) {
    throw Failure(kExitUsage, head + e.what());
  }
  for (const auto& d : r.diagnostics)
    std::fprintf(stderr, "%s\n", devices::format_diagnostic(d, spec).c_str());
  if (!r.ok()) throw Failure(kExitUsage, head + "not a valid description");
  if (r.description->kind != want)
    throw Failure(kExitUsage, head + "a " + std::string(devices::to_string(r.description->kind)) +
                                  " description, not a " + std::string(devices::to_string(want)) +
                                  " description");
  return *r.description;
}

}  // namespace fogrig::cli
