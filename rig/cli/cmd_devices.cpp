// `fogrig devices list` and `fogrig devices check FILE`: the device descriptions shipped with
// fogrig, and the check of a lab's own description file (docs/devices.md), with every problem as
// FILE:LINE:COLUMN as `fogrig plan check` reports plans.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <system_error>

#include "cli.hpp"
#include "fogrig/devices/description.hpp"

namespace fogrig::cli {
namespace {

struct DevicesCheckOptions {
  std::string file;
  bool quiet = false;
};

void run_devices_list(bool json) {
  if (json) {
    nlohmann::ordered_json arr = nlohmann::ordered_json::array();
    for (const auto& s : devices::shipped_descriptions()) {
      const auto r = devices::load_description(s.name);
      nlohmann::ordered_json j;
      j["name"] = s.name;
      j["kind"] = r.description ? std::string(devices::to_string(r.description->kind)) : "invalid";
      j["summary"] = r.description ? r.description->summary : "";
      j["path"] = s.path;
      arr.push_back(std::move(j));
    }
    std::printf("%s\n", arr.dump(2).c_str());
    return;
  }
  std::printf("%-16s %-13s %s\n", "NAME", "KIND", "SUMMARY");
  for (const auto& s : devices::shipped_descriptions()) {
    const auto r = devices::load_description(s.name);
    if (!r.description) {
      std::printf("%-16s %-13s %s\n", std::string(s.name).c_str(), "invalid", "(fails its check)");
      continue;
    }
    std::printf("%-16s %-13s %s\n", std::string(s.name).c_str(),
                std::string(devices::to_string(r.description->kind)).c_str(),
                r.description->summary.c_str());
  }
}

void run_devices_check(const DevicesCheckOptions& o) {
  // A file that exists is a file, whatever its name; otherwise a name without '/' or ".toml"
  // is one of the shipped descriptions.
  std::error_code ec;
  const bool exists = std::filesystem::exists(o.file, ec);
  if (!exists && devices::is_shipped_name(o.file) && !devices::find_shipped(o.file)) {
    const auto r = devices::load_description(o.file);
    throw Failure(kExitUsage, r.diagnostics.empty() ? "no description '" + o.file + "'"
                                                    : r.diagnostics.front().message);
  }
  devices::LoadResult r;
  try {
    r = exists ? devices::load_description_file(o.file) : devices::load_description(o.file);
  } catch (const std::system_error& e) {
    throw Failure(kExitUsage, e.what());
  }
  for (const auto& d : r.diagnostics)
    std::fprintf(stderr, "%s\n", devices::format_diagnostic(d, o.file).c_str());
  if (r.description && !o.quiet) std::printf("%s", devices::summary_text(*r.description).c_str());
  std::fflush(stdout);
  const std::size_t errors = r.error_count(), warnings = r.warning_count();
  if (!r.ok())
    throw Failure(kExitFailure, o.file + " is not a valid description: " + std::to_string(errors) +
                                    " error" + (errors == 1 ? "" : "s") + ", " +
                                    std::to_string(warnings) + " warning" +
                                    (warnings == 1 ? "" : "s"));
  std::fprintf(stderr, "%s: %s description OK (%zu warning%s)\n", o.file.c_str(),
               std::string(devices::to_string(r.description->kind)).c_str(), warnings,
               warnings == 1 ? "" : "s");
}

}  // namespace

void add_devices_command(CLI::App& app, Context&) {
  auto* cmd = app.add_subcommand(
      "devices", "Device descriptions (TOML): the shipped ones, and checking a lab's own");
  cmd->require_subcommand(1);
  auto json = std::make_shared<bool>(false);
  auto* list = cmd->add_subcommand("list", "List the shipped descriptions: name, kind, summary");
  list->add_flag("--json", *json, "Print a JSON array (name, kind, summary, path)");
  list->callback([json] { run_devices_list(*json); });
  auto o = std::make_shared<DevicesCheckOptions>();
  auto* check = cmd->add_subcommand(
      "check", "Validate a table map or gyro frame description and print what it describes");
  check->add_option("FILE", o->file,
                    "Description file (TOML), or a shipped name (fogrig devices list)")
      ->required();
  check->add_flag("-q,--quiet", o->quiet, "Print only the problems, not the summary");
  check->footer(
      "Problems go to stderr, one a line: FILE:LINE:COLUMN: error|warning: message.\n"
      "What the description describes goes to stdout (docs/devices.md has the format).\n"
      "Exit status: 0 valid (warnings allowed), 1 invalid, 2 unreadable file or bad arguments.");
  check->callback([o] { run_devices_check(*o); });
}

}  // namespace fogrig::cli
