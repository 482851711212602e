#include "fogrig/rig/plan.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <stdexcept>
#include <system_error>

#include "fogrig/devices/description.hpp"
#include "fogrig/drivers/host_port.hpp"
#include "fogrig/rig/plan_loader.hpp"

namespace fogrig::rig::plan {

filters::analysis::EarthRateSetup earth_rate_setup(const Mounting& m) noexcept {
  using filters::analysis::InputAxis;
  InputAxis a = InputAxis::up;
  switch (m.orientation) {
    case Direction::up:
      a = InputAxis::up;
      break;
    case Direction::down:
      a = InputAxis::down;
      break;
    case Direction::north:
      a = InputAxis::north;
      break;
    case Direction::south:
      a = InputAxis::south;
      break;
    case Direction::east:
      a = InputAxis::east;
      break;
    case Direction::west:
      a = InputAxis::west;
      break;
  }
  return {m.latitude_deg, a};
}

double earth_rate_along_input_dps(const Mounting& m) noexcept {
  return filters::analysis::earth_rate_along_axis_deg_h(earth_rate_setup(m)) / 3600.0;
}

const char* to_string(StepKind k) noexcept {
  switch (k) {
    case StepKind::rate:
      return "rate";
    case StepKind::position:
      return "position";
    case StepKind::sine:
      return "sine";
    case StepKind::rest:
      return "rest";
    case StepKind::dwell:
      return "dwell";
    case StepKind::wait:
      return "wait";
  }
  return "?";
}

const char* to_string(SettleCriterion c) noexcept {
  switch (c) {
    case SettleCriterion::at_rate:
      return "at_rate";
    case SettleCriterion::in_position:
      return "in_position";
    case SettleCriterion::time:
      return "time";
    case SettleCriterion::none:
      return "none";
  }
  return "?";
}

const char* to_string(WaitUntil u) noexcept {
  switch (u) {
    case WaitUntil::at_rate:
      return "at_rate";
    case WaitUntil::time:
      return "time";
    case WaitUntil::temperature:
      return "temperature";
  }
  return "?";
}

const char* to_string(Reaction r) noexcept {
  return r == Reaction::pause ? "pause" : "abort";
}

const char* to_string(GapPolicy g) noexcept {
  switch (g) {
    case GapPolicy::continue_:
      return "continue";
    case GapPolicy::extend:
      return "extend";
    case GapPolicy::repeat:
      return "repeat";
  }
  return "?";
}

const char* to_string(Direction d) noexcept {
  switch (d) {
    case Direction::up:
      return "up";
    case Direction::down:
      return "down";
    case Direction::north:
      return "north";
    case Direction::south:
      return "south";
    case Direction::east:
      return "east";
    case Direction::west:
      return "west";
  }
  return "?";
}

std::optional<std::pair<std::string, std::uint16_t>> parse_host_port(std::string_view text) {
  const auto hp = drivers::try_parse_host_port(text, drivers::PortRule::required);
  if (!hp) return std::nullopt;
  return std::make_pair(hp->host, *hp->port);
}

void apply_overrides(Plan& plan, const EndpointOverrides& o) {
  if (o.table_tcp && o.table_rtu)
    throw std::invalid_argument("give the table either a TCP endpoint or an RTU device, not both");
  auto& t = plan.devices.table;
  if (o.table_tcp) {
    drivers::HostPort hp;
    try {
      hp = drivers::parse_host_port(*o.table_tcp, drivers::PortRule::required);
    } catch (const drivers::HostPortError& e) {
      throw std::invalid_argument("bad table endpoint: " + std::string(e.what()));
    }
    t.transport = TableTransport::tcp;
    t.host = hp.host;
    t.port = *hp.port;
  }
  if (o.table_rtu) {
    if (o.table_rtu->empty()) throw std::invalid_argument("empty RTU device name");
    t.transport = TableTransport::rtu;
    t.device = *o.table_rtu;
  }
  if (o.gyro_port) {
    if (o.gyro_port->empty()) throw std::invalid_argument("empty gyro port name");
    plan.devices.gyro.port = *o.gyro_port;
  }
  if (o.gyro_baud) plan.devices.gyro.baud = *o.gyro_baud;
}

namespace {

std::string at(const SourceRef& w) {
  devices::Diagnostic d;
  d.where = w;
  const std::string s = devices::format_diagnostic(d, "");
  // "FILE:LINE:COLUMN: error: " without the severity: the caller's message follows.
  const auto cut = s.find(" error: ");
  return cut == std::string::npos ? std::string() : s.substr(0, cut + 1);
}

}  // namespace

std::vector<std::string> apply_gyro_device(Plan& plan, const std::string& spec,
                                           const std::string& base_dir, const SourceRef& where) {
  auto& g = plan.devices.gyro;
  devices::LoadResult r;
  try {
    r = devices::load_description(spec, base_dir);
  } catch (const std::system_error& e) {
    throw GyroDeviceError(where, at(where) + "devices.gyro: device = \"" + spec + "\": " + e.what(), "devices.gyro: device = \"" + spec + "\": " + e.what());
  }
  if (!r.ok()) {
    std::string first;
    for (const auto& d : r.diagnostics)
      if (d.severity == devices::Severity::error) {
        first = devices::format_diagnostic(d);
        break;
      }
    throw GyroDeviceError(where, at(where) + "devices.gyro: device = \"" + spec +
                                "\" does not load: " + first, "devices.gyro: device = \"" + spec +
                                "\" does not load: " + first);
  }
  if (!r.description->gyro)
    throw GyroDeviceError(where, at(where) + "devices.gyro: device = \"" + spec + "\" is a " +
                                std::string(devices::to_string(r.description->kind)) +
                                " description, not a gyro frame", "devices.gyro: device = \"" + spec + "\" is a " +
                                std::string(devices::to_string(r.description->kind)) +
                                " description, not a gyro frame");
  g.device = spec;
  g.device_where = where;
  g.device_file = devices::is_shipped_name(spec)
                      ? spec
                      : std::filesystem::absolute(std::filesystem::path(base_dir) / spec)
                            .lexically_normal()
                            .string();
  if (std::filesystem::path(spec).is_absolute()) g.device_file = spec;
  g.format = r.description->gyro;
  const auto& f = *g.format;
  // The description fixes the frame and the line.
  g.baud = f.link.baud;
  g.configure = f.commands.has_value();
  g.link.rotfmt = protocols::kvh::RotFmt::delta;
  g.link.temp_units = protocols::kvh::TempUnits::C_100;
  if (const int i = f.find_setting("rotfmt"); i >= 0)
    if (auto v = protocols::kvh::parse_rotfmt(f.settings[static_cast<std::size_t>(i)].values
                                                  [f.settings[static_cast<std::size_t>(i)].default_index]))
      g.link.rotfmt = *v;
  if (const int i = f.find_setting("tempunits"); i >= 0)
    if (auto v = protocols::kvh::parse_temp_units(f.settings[static_cast<std::size_t>(i)].values
                                                      [f.settings[static_cast<std::size_t>(i)].default_index]))
      g.link.temp_units = *v;
  std::vector<std::string> notes;
  if (!g.link_keys.empty()) {
    std::string keys;
    for (const auto& k : g.link_keys) keys.append(keys.empty() ? "" : ", ").append(k);
    notes.push_back("devices.gyro: " + keys + " ignored: the description " + f.name +
                    " fixes the frame and the line (baud " + std::to_string(f.link.baud) +
                    (f.commands ? ", configured by its commands" : ", no commands") + ")");
  }
  resolve_gyro_channel(plan);
  return notes;
}

void resolve_gyro_channel(Plan& plan) {
  auto& m = plan.mounting;
  const auto& g = plan.devices.gyro;
  const auto f = g.format ? g.format : devices::shipped_gyro(devices::kDefaultGyro);
  if (m.channel.empty()) {
    m.channel_index = 0;
    return;
  }
  const int i = f->find_channel(m.channel);
  if (i < 0) {
    std::string names;
    for (const auto& c : f->channels) names.append(names.empty() ? "" : ", ").append(c.field.name);
    throw GyroDeviceError(m.channel_where, at(m.channel_where) + "mounting: channel = \"" + m.channel +
                                "\" is not a channel of the gyro " + f->name + " (its channels: " +
                                names + ")", "mounting: channel = \"" + m.channel +
                                "\" is not a channel of the gyro " + f->name + " (its channels: " +
                                names + ")");
  }
  m.channel_index = static_cast<std::size_t>(i);
}

std::string params_json(const FilterSpec& f) {
  return nlohmann::json(f.params).dump();
}

std::string devices_json(const Plan& p) {
  using nlohmann::json;
  const auto& t = p.devices.table;
  json table = {{"transport", t.transport == TableTransport::tcp ? "tcp" : "rtu"},
                {"unit_id", t.unit_id},
                {"word_order", std::string(protocols::turntable::to_string(t.word_order))},
                {"response_timeout_ms", t.response_timeout.count()},
                {"poll_hz", t.poll_hz},
                {"watchdog_ms", t.watchdog.count()},
                {"at_rate_tolerance_dps", t.at_rate_tolerance_dps},
                {"in_position_tolerance_deg", t.in_position_tolerance_deg},
                {"settle_time_ms", t.settle_time.count()}};
  if (t.map) {  // `[table] device`: the description's name and where it came from
    table["description"] = t.map->name;
    table["description_source"] = t.description;
  }
  if (t.transport == TableTransport::tcp) {
    table["host"] = t.host;
    table["port"] = t.port;
  } else {
    table["device"] = t.device;
    table["baud"] = t.baud;
    table["framing"] =
        std::to_string(t.data_bits) + std::string(1, t.parity) + std::to_string(t.stop_bits);
  }
  const auto& g = p.devices.gyro;
  json gyro = {{"port", g.port},
               {"baud", g.baud},
               {"rotfmt", std::string(protocols::kvh::to_string(g.link.rotfmt))},
               {"rate_hz", g.link.rate_hz},
               {"temp_units", std::string(protocols::kvh::to_string(g.link.temp_units))},
               {"configure", g.configure},
               {"stall_timeout_ms", g.stall_timeout.count()}};
  if (!g.device.empty()) gyro["device"] = g.device;  // the frame description (docs/devices.md)
  json limits = json::object();
  for (int axis = 1; axis <= protocols::turntable::kAxisCount; ++axis) {
    const auto& L = p.axis_limits(axis);
    if (!L.configured) continue;
    json a = {{"max_rate_dps", L.max_rate_dps},
              {"max_accel_dps2", L.max_accel_dps2},
              {"start_position_deg", L.start_position_deg}};
    if (L.cable_wrap_deg) a["cable_wrap_deg"] = {L.cable_wrap_deg->first, L.cable_wrap_deg->second};
    limits["axis" + std::to_string(axis)] = a;
  }
  const auto& m = p.mounting;
  const auto& il = p.interlocks;
  json interlocks = {
      {"table_fault", to_string(il.table_fault)}, {"link_loss", to_string(il.link_loss)},
      {"gyro_stall", to_string(il.gyro_stall)},   {"gyro_unplug", to_string(il.gyro_unplug)},
      {"temperature", to_string(il.temperature)}, {"pause_timeout_s", il.pause_timeout.count()},
      {"gap_max_ms", il.gap_max.count()},         {"on_gap", to_string(il.on_gap)}};
  if (il.temperature_range_c)
    interlocks["temperature_range_c"] = {il.temperature_range_c->first,
                                         il.temperature_range_c->second};
  json mounting = {{"input_axis", m.input_axis},
                   {"polarity", m.polarity},
                   {"orientation", to_string(m.orientation)},
                   {"latitude_deg", m.latitude_deg}};
  if (!m.channel.empty()) mounting["channel"] = m.channel;
  return json{{"table", table},
              {"gyro", gyro},
              {"mounting", mounting},
              {"limits", limits},
              {"interlocks", interlocks},
              {"profile", p.devices.profile_path}}
      .dump();
}

}  // namespace fogrig::rig::plan
