// The plan against its table's description (docs/plans.md "Devices", docs/devices.md): the
// axes the steps use exist, the table can be commanded in the steps' modes, and the rates,
// accelerations and positions are within the limits the description gives.
#include <cmath>
#include <filesystem>
#include <numbers>
#include <string>
#include <system_error>

#include "checks.hpp"
#include "fogrig/devices/description.hpp"

namespace fogrig::rig::plan::detail {

std::shared_ptr<const devices::TableMap> load_table_description(const std::string& spec,
                                                                const std::string& base_dir,
                                                                const SourceRef& where,
                                                                Reporter& rep,
                                                                const std::string& what) {
  const std::string head = what + " = \"" + spec + "\": ";
  try {
    auto loaded = devices::load_description(spec, base_dir);
    if (!loaded.ok()) {
      for (const auto& d : loaded.diagnostics)
        if (d.severity == devices::Severity::error)
          rep.error(where, head + (d.where.line == 0 ? d.message
                                                         : devices::format_diagnostic(d, spec)));
      if (loaded.error_count() == 0) rep.error(where, head + "not a valid description");
      return nullptr;
    }
    if (!loaded.description->table) {
      rep.error(where, head + "is a " + std::string(devices::to_string(loaded.description->kind)) +
                           " description, not a table map");
      return nullptr;
    }
    return loaded.description->table;
  } catch (const std::system_error& e) {
    rep.error(where, head + "cannot be read: " + e.what());
    return nullptr;
  }
}

void check_table_device(const Plan& plan, Reporter& rep) {
  const auto ctx = [&](const Step& st) {
    const auto i = static_cast<std::size_t>(&st - plan.steps.data());
    return "step " + std::to_string(i + 1) + " of the expanded plan (" + st.origin + ")";
  };
  const auto& map = plan.devices.table.map;
  if (!map) return;  // fogrig-v1: the plan's own limits are the check (kinematics.cpp)
  const std::string name = "the table '" + map->name + "'";
  std::array<bool, 3> used{};
  for (const auto& s : plan.steps) {
    if (s.axis < 1) continue;
    if (s.axis > map->axes) {
      rep.error(s.where, ctx(s) + ": axis " + std::to_string(s.axis) + ": " + name +
                             " has " + std::to_string(map->axes) + " axis" +
                             (map->axes == 1 ? "" : "es"));
      continue;
    }
    used[static_cast<std::size_t>(s.axis - 1)] = true;
    const auto& caps = map->capabilities[static_cast<std::size_t>(s.axis - 1)];
    const auto need = [&](devices::Mode m) {
      if (!caps.has(m))
        rep.error(s.where, ctx(s) + ": " + name + " cannot be commanded in mode " +
                               std::string(devices::to_string(m)) + " on axis " +
                               std::to_string(s.axis));
    };
    double peak_rate = 0.0;
    switch (s.kind) {
      case StepKind::rate:
        need(devices::Mode::rate);
        peak_rate = std::abs(s.rate.value);
        break;
      case StepKind::position:
        need(s.relative ? devices::Mode::relative_position : devices::Mode::position);
        peak_rate = std::abs(s.rate.value);
        if (!s.relative && caps.position_deg &&
            (s.position.value < caps.position_deg->first ||
             s.position.value > caps.position_deg->second))
          rep.error(s.where, ctx(s) + ": position " + num(s.position.value) +
                                 " deg is outside the travel of " + name + " [" +
                                 num(caps.position_deg->first) + ", " +
                                 num(caps.position_deg->second) + "]");
        break;
      case StepKind::sine:
        need(devices::Mode::sine);
        peak_rate = 2.0 * std::numbers::pi * s.sine.frequency_hz * std::abs(s.sine.amplitude_deg);
        break;
      default:
        break;
    }
    if (caps.rate_max_dps && peak_rate > *caps.rate_max_dps)
      rep.error(s.where, ctx(s) + ": rate " + num(peak_rate) + " deg/s is over " +
                             name + "'s limit of " + num(*caps.rate_max_dps) + " deg/s on axis " +
                             std::to_string(s.axis));
    if (caps.accel_max_dps2 && std::abs(s.accel.value) > *caps.accel_max_dps2)
      rep.error(s.where, ctx(s) + ": acceleration " + num(std::abs(s.accel.value)) +
                             " deg/s^2 is over " + name + "'s limit of " +
                             num(*caps.accel_max_dps2) + " deg/s^2 on axis " +
                             std::to_string(s.axis));
  }
  if (plan.devices.table.watchdog.count() > 0 &&
      map->command(devices::CommandKind::watchdog) == nullptr)
    rep.warning(plan.devices.table.description_where,
                "devices.table: " + name + " has no watchdog: 'watchdog_ms' is ignored (the table "
                "does not stop by itself if fogrig stops)");
  // The limits of the axes the table has: a profile's limit above the table's own is lowered to
  // it when the run writes them (runner_devices.cpp). Limits of axes the table lacks are ignored.
  for (int a = 1; a <= map->axes; ++a) {
    const auto& L = plan.axis_limits(a);
    const auto& caps = map->capabilities[static_cast<std::size_t>(a - 1)];
    if (!L.configured || !used[static_cast<std::size_t>(a - 1)]) continue;
    if (caps.rate_max_dps && L.max_rate_dps > *caps.rate_max_dps)
      rep.warning(plan.devices.table.description_where,
                  "limits.axis" + std::to_string(a) + ": max_rate_dps = " + num(L.max_rate_dps) +
                      " is above " + name + "'s limit; the run uses " +
                      num(*caps.rate_max_dps) + " deg/s");
    if (caps.accel_max_dps2 && L.max_accel_dps2 > *caps.accel_max_dps2)
      rep.warning(plan.devices.table.description_where,
                  "limits.axis" + std::to_string(a) + ": max_accel_dps2 = " +
                      num(L.max_accel_dps2) + " is above " + name + "'s limit; the run uses " +
                      num(*caps.accel_max_dps2) + " deg/s^2");
  }
}

}  // namespace fogrig::rig::plan::detail

namespace fogrig::rig::plan {

std::vector<Diagnostic> use_table_description(Plan& plan, const std::string& spec) {
  detail::Reporter rep;
  const SourceRef where{"--table-device", 0, 0};
  auto map = detail::load_table_description(spec, {}, where, rep, "--table-device");
  if (!map) return std::move(rep.diagnostics());
  Plan copy = plan;
  auto& t = copy.devices.table;
  t.description = devices::is_shipped_name(spec) ? spec : std::filesystem::absolute(spec).string();
  t.description_where = where;
  t.map = map;
  // One rule with the plan's `device` key (docs/devices.md "Choosing a description").
  t.unit_id = map->modbus.unit_id;
  if (t.unit_id_where && !plan.devices.table.map)
    rep.warning(*t.unit_id_where, "devices.table: 'unit_id' is ignored: the description '" + spec +
                                      "' fixes the unit id (" + std::to_string(t.unit_id) + ")");
  if (!t.baud_given) t.baud = map->modbus.rtu_baud;
  if (!t.parity_given) t.parity = map->modbus.rtu_parity;
  if (!t.stop_bits_given) t.stop_bits = map->modbus.rtu_stop_bits;
  detail::check_table_device(copy, rep);
  if (devices::error_count(rep.diagnostics()) == 0) plan = std::move(copy);
  return std::move(rep.diagnostics());
}

std::string table_description_argument(const Plan& plan) {
  const auto& t = plan.devices.table;
  if (!t.map) return {};
  if (devices::is_shipped_name(t.description)) return t.description;
  return t.map->file.empty() ? t.description : t.map->file;
}

}  // namespace fogrig::rig::plan
