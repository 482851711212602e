// `fogrig plan check PLAN`: every problem of a plan with its file:line:column, then what the
// plan would do, step by step, and how long it would take.
#include <cmath>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <system_error>

#include "cli.hpp"
#include "fogrig/rig/plan_loader.hpp"
#include "fogrig/rig/plan_timeline.hpp"

namespace fogrig::cli {
namespace {

namespace plan = rig::plan;

struct PlanCheckOptions {
  std::string file;
  bool quiet = false;
  bool json = false;
};

std::string clock_text(Seconds s) {
  const auto t = static_cast<long long>(std::floor(s.count()));
  char buf[32];
  std::snprintf(buf, sizeof buf, "%lld:%02lld:%02lld", t / 3600, (t % 3600) / 60, t % 60);
  return buf;
}

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

void print_summary(const plan::Plan& p, const plan::Timeline& tl) {
  std::printf("plan '%s' (campaign '%s'): %zu steps\n", p.name.c_str(), p.campaign.c_str(),
              p.steps.size());
  const auto& t = p.devices.table;
  if (t.transport == plan::TableTransport::tcp)
    std::printf("table: Modbus TCP %s:%u, unit %d, word order %s\n", t.host.c_str(), t.port,
                t.unit_id, std::string(protocols::turntable::to_string(t.word_order)).c_str());
  else
    std::printf("table: Modbus RTU %s %u 8%c%d, unit %d, word order %s\n", t.device.c_str(), t.baud,
                t.parity, t.stop_bits, t.unit_id,
                std::string(protocols::turntable::to_string(t.word_order)).c_str());
  const auto& g = p.devices.gyro;
  std::printf("gyro: %s at %u baud, %s Hz, rotfmt %s, temperature %s%s\n", g.port.c_str(), g.baud,
              number(g.link.rate_hz).c_str(),
              std::string(protocols::kvh::to_string(g.link.rotfmt)).c_str(),
              std::string(protocols::kvh::to_string(g.link.temp_units)).c_str(),
              g.configure ? ", configured at connect" : "");
  if (!p.devices.profile_path.empty())
    std::printf("device profile: %s\n", p.devices.profile_path.c_str());
  const auto& m = p.mounting;
  std::printf(
      "mounting: input axis on table axis %d (polarity %+d), pointing %s, latitude %s deg: "
      "Earth's rate along it %s deg/s\n",
      m.input_axis, m.polarity, plan::to_string(m.orientation), number(m.latitude_deg).c_str(),
      number(plan::earth_rate_along_input_dps(m)).c_str());
  for (int axis = 1; axis <= protocols::turntable::kAxisCount; ++axis) {
    const auto& L = p.axis_limits(axis);
    if (!L.configured) continue;
    std::printf("limits axis %d: %s deg/s, %s deg/s^2, ", axis, number(L.max_rate_dps).c_str(),
                number(L.max_accel_dps2).c_str());
    const auto& r = tl.positions[static_cast<std::size_t>(axis - 1)];
    if (L.cable_wrap_deg)
      std::printf("cable wrap [%s, %s] deg (plan reaches [%s, %s])\n",
                  number(L.cable_wrap_deg->first).c_str(), number(L.cable_wrap_deg->second).c_str(),
                  number(r.min_deg).c_str(), number(r.max_deg).c_str());
    else
      std::printf("continuous rotation\n");
  }
  const auto& il = p.interlocks;
  std::printf(
      "interlocks: table fault %s, link loss %s, gyro stall %s, gyro unplug %s, temperature %s",
      plan::to_string(il.table_fault), plan::to_string(il.link_loss),
      plan::to_string(il.gyro_stall), plan::to_string(il.gyro_unplug),
      plan::to_string(il.temperature));
  if (il.temperature_range_c)
    std::printf(" (outside [%s, %s] degC)", number(il.temperature_range_c->first).c_str(),
                number(il.temperature_range_c->second).c_str());
  else
    std::printf(" (no range set: off)");
  std::printf("\n");
  static constexpr const char* kGapMeaning[] = {
      "the dwell keeps its planned length, the gap is recorded",
      "the dwell is lengthened by the gap", "the step is repeated"};
  std::printf(
      "gaps: frames lost for less than %lld ms of device time -> on_gap %s (%s); a longer stall "
      "-> gyro stall %s; a stall without lost frames is only an event\n",
      static_cast<long long>(il.gap_max.count()), plan::to_string(il.on_gap),
      kGapMeaning[static_cast<int>(il.on_gap)], plan::to_string(il.gyro_stall));
  if (p.filters.empty()) std::printf("filters: none\n");
  for (const auto& f : p.filters) {
    std::string params;
    for (const auto& [k, v] : f.params) params.append(params.empty() ? "" : ", ").append(k).append("=").append(v);
    std::printf("filter %s: %s%s%s%s\n", f.label.c_str(), f.type.c_str(),
                params.empty() ? "" : " (", params.c_str(), params.empty() ? "" : ")");
  }
  std::printf("\n%4s  %-8s  %-15s  %-15s  %s\n", "#", "start", "duration", "at most", "step");
  for (std::size_t i = 0; i < p.steps.size(); ++i) {
    const auto& s = p.steps[i];
    const auto& st = tl.steps[i];
    const std::string most = st.max_duration.count() > st.duration.count() + 1e-9
                                 ? plan::format_duration(st.max_duration)
                                 : std::string{};
    std::printf("%4zu  %-8s  %-15s  %-15s  %s  <- %s\n", i + 1, clock_text(st.start).c_str(),
                plan::format_duration(st.duration).c_str(), most.c_str(), plan::describe(s).c_str(),
                s.origin.c_str());
  }
  std::printf("%4s  %-8s  %-15s  %-15s  %s\n", "end", clock_text(tl.total - tl.final_stop).c_str(),
              plan::format_duration(tl.final_stop).c_str(), "", "stop every axis");
  std::printf("\nexpected duration: %s", plan::format_duration(tl.total).c_str());
  if (tl.max_total.count() > tl.total.count() + 1e-9)
    std::printf(" (at most %s if every settle and wait runs to its timeout)",
                plan::format_duration(tl.max_total).c_str());
  std::printf("\n");
}

// The machine-readable form for scripts (scripts/faults, scripts/soak): validity, the expected
// durations and the expanded steps. Diagnostics stay on stderr as in the text form.
void print_json(const plan::LoadResult& r) {
  nlohmann::ordered_json j;
  j["ok"] = r.ok();
  j["errors"] = r.error_count();
  j["warnings"] = r.warning_count();
  if (r.plan) {
    const auto& p = *r.plan;
    const auto tl = plan::compute_timeline(p);
    j["name"] = p.name;
    j["campaign"] = p.campaign;
    j["gyro_rate_hz"] = p.devices.gyro.link.rate_hz;
    j["expected_duration_s"] = tl.total.count();
    j["max_duration_s"] = tl.max_total.count();
    const auto& il = p.interlocks;
    j["interlocks"] = {{"table_fault", plan::to_string(il.table_fault)},
                       {"link_loss", plan::to_string(il.link_loss)},
                       {"gyro_stall", plan::to_string(il.gyro_stall)},
                       {"gyro_unplug", plan::to_string(il.gyro_unplug)},
                       {"temperature", plan::to_string(il.temperature)},
                       {"pause_timeout_s", il.pause_timeout.count()},
                       {"gap_max_ms", il.gap_max.count()},
                       {"on_gap", plan::to_string(il.on_gap)}};
    j["steps"] = nlohmann::ordered_json::array();
    for (std::size_t i = 0; i < p.steps.size(); ++i)
      j["steps"].push_back({{"step", i + 1},
                            {"start_s", tl.steps[i].start.count()},
                            {"duration_s", tl.steps[i].duration.count()},
                            {"max_duration_s", tl.steps[i].max_duration.count()},
                            {"describe", plan::describe(p.steps[i])},
                            {"origin", p.steps[i].origin}});
  }
  std::printf("%s\n", j.dump(2).c_str());
}

void run_plan_check(const PlanCheckOptions& o) {
  plan::LoadResult r;
  try {
    r = plan::load_plan_file(o.file);
  } catch (const std::system_error& e) {
    throw Failure(kExitUsage, e.what());
  }
  for (const auto& d : r.diagnostics) std::fprintf(stderr, "%s\n", plan::format(d).c_str());
  if (o.json)
    print_json(r);
  else if (r.plan && !o.quiet)
    print_summary(*r.plan, plan::compute_timeline(*r.plan));
  std::fflush(stdout);
  const std::size_t errors = r.error_count(), warnings = r.warning_count();
  if (!r.ok()) {
    throw Failure(kExitFailure, o.file + " is not a valid plan: " + std::to_string(errors) +
                                    " error" + (errors == 1 ? "" : "s") + ", " +
                                    std::to_string(warnings) + " warning" +
                                    (warnings == 1 ? "" : "s"));
  }
  std::fprintf(stderr, "%s: plan OK (%zu warning%s)\n", o.file.c_str(), warnings,
               warnings == 1 ? "" : "s");
}

}  // namespace

void add_plan_command(CLI::App& app, Context&) {
  auto* plan_cmd =
      app.add_subcommand("plan", "Experiment plans (TOML): check them before they run");
  plan_cmd->require_subcommand(1);
  auto o = std::make_shared<PlanCheckOptions>();
  auto* check = plan_cmd->add_subcommand(
      "check", "Validate a plan and print its expanded steps and expected duration");
  check->add_option("PLAN", o->file, "Plan file (TOML), e.g. experiments/demo.toml")->required();
  check->add_flag("-q,--quiet", o->quiet, "Print only the problems, not the step list");
  check->add_flag("--json", o->json,
                  "Print JSON (ok, expected_duration_s, max_duration_s, steps) instead");
  check->footer(
      "Problems go to stderr, one a line: FILE:LINE:COLUMN: error|warning: message.\n"
      "The plan, its expanded steps and the expected duration go to stdout.\n"
      "Exit status: 0 valid (warnings allowed), 1 invalid, 2 unreadable file or bad arguments.");
  check->callback([o] { run_plan_check(*o); });
}

}  // namespace fogrig::cli
