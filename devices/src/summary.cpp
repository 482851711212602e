// `fogrig devices check`: what a description describes, in a few lines a technician can hold
// against the vendor's manual.
#include <cctype>
#include <cstdio>
#include <string>

#include "fogrig/devices/description.hpp"
#include "load_common.hpp"

namespace fogrig::devices {
namespace {

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

std::string lower(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string join(const std::vector<std::string>& v, const char* sep = ", ") {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : sep) + x;
  return s;
}

std::string conv_text(const Converted& c, const FrameFormat& f) {
  auto one = [](const Conversion& k) {
    std::string s = std::string(k.unit->name.empty() ? "count" : k.unit->name);
    // append, not "x" + std::string: GCC 12's -O3 -Wrestrict false positive (PR105329)
    if (k.scale.written != 1.0) s = std::string("x").append(num(k.scale.written)).append(" ").append(s);
    if (k.scale.offset != 0.0) s.append(" + ").append(num(k.scale.offset));
    return s;
  };
  if (c.setting < 0) return one(c.by_value.front());
  const auto& st = f.settings[static_cast<std::size_t>(c.setting)];
  std::vector<std::string> parts;
  for (std::size_t i = 0; i < c.by_value.size(); ++i)
    parts.push_back(one(c.by_value[i]) + " (" + st.name + "=" + st.values[i] + ")");
  return join(parts, " | ");
}

std::string field_text(const Field& f) {
  std::string s = std::string(to_string(f.type)) + " at " + std::to_string(f.offset);
  if (byte_size(f.type) > 1) s.append(" ").append(to_string(f.endian)).append("-endian");
  if (f.mask) s.append(" mask ").append(detail::hex(f.mask, 2));
  return s;
}

std::string table_text(const TableMap& m) {
  std::string s;
  std::size_t per_area[kAreaCount] = {};
  for (const auto& r : m.registers) ++per_area[static_cast<std::size_t>(r.area)];
  s += "table map '" + m.name + "': " + m.summary + "\n";
  s += "axes: " + std::to_string(m.axes) + "; Modbus unit " + std::to_string(m.modbus.unit_id) +
       ", word order " + std::string(to_string(m.modbus.word_order)) + ", single writes as " +
       (m.modbus.single_write ? "FC06/FC05" : "FC16/FC15") + "\n";
  s += "registers: " + std::to_string(m.registers.size()) + " (holding " +
       std::to_string(per_area[0]) + ", input " + std::to_string(per_area[1]) + ", coil " +
       std::to_string(per_area[2]) + ", discrete " + std::to_string(per_area[3]) + "); flags " +
       std::to_string(m.flags.size()) + ", controls " + std::to_string(m.controls.size()) + "\n";
  for (const auto& b : m.blocks) {
    s += std::string("block ") + b.name + ": " + std::string(to_string(b.area)) + " ";
    if (b.per_axis) {
      std::vector<std::string> at;
      for (int a = 1; a <= m.axes; ++a) at.push_back(detail::hex(m.address(b, a)));
      s += join(at, "/");
    } else {
      s += detail::hex(b.address);
    }
    s += " x" + std::to_string(b.count) +
         (b.when == Block::When::connect ? ", at connect"
                                         : (b.poll_period.count() > 0
                                                ? ", every " + std::to_string(b.poll_period.count()) + " ms"
                                                : ", every poll")) +
         "\n";
  }
  std::vector<std::string> modes;
  for (const auto& c : m.modes)
    modes.push_back(c.name + "=" + std::to_string(c.value) +
                    (c.role >= 0 && std::string(to_string(static_cast<Mode>(c.role))) != lower(c.name)
                         ? " (" + std::string(to_string(static_cast<Mode>(c.role))) + ")"
                         : std::string{}));
  if (!modes.empty()) s += "modes: " + join(modes) + "\n";
  std::vector<std::string> cmds;
  for (const auto& c : m.commands)
    cmds.push_back(c.kind == CommandKind::system_fault_reset ? "fault_reset (table)"
                                                             : std::string(to_string(c.kind)));
  s += "commands: " + join(cmds) + "\n";
  s += "faults: " + std::to_string(m.faults.codes.size()) + (m.faults.bits ? " bits" : " codes") +
       ", refusals: " + std::to_string(m.refusals.codes.size()) + " codes\n";
  const int wd = m.role_register(Role::watchdog);
  const int hb = m.role_register(Role::heartbeat);
  s += "watchdog: " +
       (wd >= 0 ? m.registers[static_cast<std::size_t>(wd)].name +
                      (hb >= 0 ? ", heartbeat " + m.registers[static_cast<std::size_t>(hb)].name
                               : std::string(", no heartbeat"))
                : std::string("none")) +
       "\n";
  s += "confirmation: " +
       (m.confirm.counter >= 0
            ? "counter " + m.registers[static_cast<std::size_t>(m.confirm.counter)].name + " moved"
            : "the last of " + std::to_string(m.confirm.reads) + " read-backs") +
       ", within " + num(m.confirm.window) + " x tolerance\n";
  for (int a = 1; a <= m.axes; ++a) {
    const auto& c = m.capabilities[static_cast<std::size_t>(a - 1)];
    std::vector<std::string> md;
    for (const auto mode : c.modes) md.emplace_back(to_string(mode));
    s += "axis " + std::to_string(a) + ": modes " + join(md);
    if (c.rate_max_dps) s += "; rate <= " + num(*c.rate_max_dps) + " deg/s";
    if (c.accel_max_dps2) s += "; accel <= " + num(*c.accel_max_dps2) + " deg/s^2";
    if (c.position_deg)
      s += "; travel [" + num(c.position_deg->first) + ", " + num(c.position_deg->second) + "] deg";
    s += "\n";
  }
  return s;
}

std::string frame_text(const FrameFormat& f) {
  std::string s = "gyro frame '" + f.name + "': " + f.summary + "\n";
  s += "frame: " + std::to_string(f.length) + " bytes, sync " + detail::hex_bytes(f.sync) + ", " +
       std::string(to_string(f.checksum.kind)) + " of bytes " + std::to_string(f.checksum.first) +
       ".." + std::to_string(f.checksum.last) + " at " + std::to_string(f.checksum.at) + "\n";
  for (const auto& c : f.channels)
    s += "channel " + c.field.name + ": " + field_text(c.field) + ", " + conv_text(c.conv, f) + "\n";
  if (f.status) {
    std::vector<std::string> bits;
    for (const auto& b : f.status_bits)
      bits.push_back(b.name + "=bit " + std::to_string(b.bit) +
                     (b.rule == StatusBit::Rule::ok_when_set
                          ? " (good when set)"
                          : (b.rule == StatusBit::Rule::ok_when_clear ? " (good when clear)" : "")));
    s += "status: " + field_text(*f.status) + (bits.empty() ? "" : "; " + join(bits)) + "\n";
  }
  if (f.sequence)
    s += "sequence: " + field_text(f.sequence->field) + ", modulo " +
         std::to_string(f.sequence->modulo) + "\n";
  if (f.temperature)
    s += "temperature: " + field_text(f.temperature->field) + ", " +
         conv_text(f.temperature->conv, f) + "\n";
  if (f.time) s += "device time: " + field_text(f.time->field) + ", " + conv_text(f.time->conv, f) + "\n";
  s += "rate: " + num(f.rate.default_hz) + " Hz (" + num(f.rate.min_hz) + ".." + num(f.rate.max_hz) + ")";
  if (!f.rate.device_hz.empty()) {
    std::vector<std::string> r;
    for (const double hz : f.rate.device_hz) r.push_back(num(hz));
    s += ", device rates " + join(r);
  }
  char b[96];
  std::snprintf(b, sizeof b, "; %.0f %% of %u baud at %g Hz\n",
                100.0 * f.bits_per_s(f.rate.default_hz) / f.link.baud, f.link.baud, f.rate.default_hz);
  s += b;
  for (const auto& st : f.settings)
    s += "setting " + st.name + ": " + join(st.values, "|") + " (default " +
         st.values[st.default_index] + (st.command.empty() ? "" : ", command " + st.command) + ")\n";
  if (f.commands) {
    s += "commands: set \"" + f.commands->set + "\", reply \"" + f.commands->reply + "\"";
    if (f.commands->enter) s += ", enter " + f.commands->enter->first + "," + f.commands->enter->second;
    if (f.commands->leave) s += ", leave " + f.commands->leave->first + "," + f.commands->leave->second;
    for (const auto& bin : f.commands->binary) s += ", binary reply " + bin.name;
    s += "\n";
  } else {
    s += "commands: none (the device is not configured by fogrig)\n";
  }
  return s;
}

}  // namespace

std::string summary_text(const Description& d) {
  if (d.table) return table_text(*d.table);
  if (d.gyro) return frame_text(*d.gyro);
  return {};
}

}  // namespace fogrig::devices
