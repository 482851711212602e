#include "fogrig/devices/readings.hpp"

namespace fogrig::devices {

std::string format_summary(const FrameCounters& c) {
  return "frames=" + std::to_string(c.frames) + " crc_errors=" + std::to_string(c.crc_errors) +
         " resync_bytes=" + std::to_string(c.resync_bytes) +
         " seq_gaps=" + std::to_string(c.seq_gaps) + " missed=" + std::to_string(c.missed) +
         " invalid=" + std::to_string(c.invalid);
}

std::string unknown_code_name(std::int64_t code) { return "UNKNOWN(" + std::to_string(code) + ")"; }

TableReading::TableReading(std::shared_ptr<const TableMap> map) : map_(std::move(map)) {
  if (!map_) return;
  const auto rows = static_cast<std::size_t>(map_->axes + 1);
  values_.assign(rows * map_->registers.size(), Slot{});
  flags_.assign(rows * map_->flags.size(), -1);
}

std::size_t TableReading::slot(int reg, int axis) const noexcept {
  if (!map_ || reg < 0 || static_cast<std::size_t>(reg) >= map_->registers.size() || axis < 0 ||
      axis > map_->axes)
    return values_.size();
  const bool per_axis = map_->registers[static_cast<std::size_t>(reg)].per_axis;
  if (per_axis != (axis != 0)) return values_.size();
  return static_cast<std::size_t>(axis) * map_->registers.size() + static_cast<std::size_t>(reg);
}

std::size_t TableReading::flag_slot(int flag, int axis) const noexcept {
  if (!map_ || flag < 0 || static_cast<std::size_t>(flag) >= map_->flags.size() || axis < 0 ||
      axis > map_->axes)
    return flags_.size();
  if (map_->flags[static_cast<std::size_t>(flag)].per_axis != (axis != 0)) return flags_.size();
  return static_cast<std::size_t>(axis) * map_->flags.size() + static_cast<std::size_t>(flag);
}

std::optional<double> TableReading::value(int reg, int axis) const noexcept {
  const auto i = slot(reg, axis);
  if (i >= values_.size() || !values_[i].have) return std::nullopt;
  return values_[i].value;
}

std::optional<std::uint64_t> TableReading::raw(int reg, int axis) const noexcept {
  const auto i = slot(reg, axis);
  if (i >= values_.size() || !values_[i].have) return std::nullopt;
  return values_[i].raw;
}

std::optional<double> TableReading::value(Role r, int axis) const noexcept {
  if (!map_) return std::nullopt;
  return value(map_->role_register(r), axis);
}

std::optional<std::uint64_t> TableReading::raw(Role r, int axis) const noexcept {
  if (!map_) return std::nullopt;
  return raw(map_->role_register(r), axis);
}

std::optional<bool> TableReading::flag(int flag, int axis) const noexcept {
  const auto i = flag_slot(flag, axis);
  if (i >= flags_.size() || flags_[i] < 0) return std::nullopt;
  return flags_[i] != 0;
}

std::optional<bool> TableReading::flag(FlagRole r, int axis) const noexcept {
  if (!map_) return std::nullopt;
  return flag(map_->role_flag(r, axis != 0), axis);
}

namespace {

std::optional<CodeReading> read_code(const TableReading& t, const CodeTable& table, int axis,
                                     int none_role) {
  if (table.reg < 0) return std::nullopt;
  const auto raw = t.raw(table.reg, axis);
  if (!raw) return std::nullopt;
  CodeReading c;
  if (table.bits) {
    // A fault word: the lowest set bit that the table names (or the lowest set bit at all).
    c.vendor_code = static_cast<std::int64_t>(*raw);
    if (*raw == 0) {
      const Code* none = table.by_role(none_role);
      c.name = none ? none->name : "NONE";
      c.role = none_role;
      return c;
    }
    c.active = true;
    for (int b = 0; b < 64; ++b) {
      if ((*raw >> b & 1u) == 0) continue;
      if (const Code* k = table.find(b)) {
        c.name = k->name;
        c.role = k->role;
        return c;
      }
      if (c.name.empty()) c.name = "BIT" + std::to_string(b);
    }
    return c;
  }
  const auto& reg = t.map()->registers[static_cast<std::size_t>(table.reg)];
  c.vendor_code = is_signed(reg.type) ? static_cast<std::int64_t>(*t.value(table.reg, axis))
                                      : static_cast<std::int64_t>(*raw);
  if (const Code* k = table.find(c.vendor_code)) {
    c.name = k->name;
    c.role = k->role;
    c.active = k->role != none_role;
  } else {
    c.name = unknown_code_name(c.vendor_code);
    c.active = true;
  }
  return c;
}

}  // namespace

std::optional<CodeReading> TableReading::fault(int axis) const {
  if (!map_) return std::nullopt;
  return read_code(*this, map_->faults, axis, static_cast<int>(FaultRole::none));
}

std::optional<CodeReading> TableReading::refusal(int axis) const {
  if (!map_) return std::nullopt;
  return read_code(*this, map_->refusals, axis, static_cast<int>(RefusalRole::ok));
}

std::optional<Mode> TableReading::mode_actual(int axis) const noexcept {
  if (!map_) return std::nullopt;
  const auto raw = this->raw(Role::mode_actual, axis);
  if (!raw) return std::nullopt;
  const Code* c = map_->mode_by_value(static_cast<std::int64_t>(*raw));
  if (c == nullptr || c->role < 0) return std::nullopt;
  return static_cast<Mode>(c->role);
}

std::vector<NamedValue> TableReading::named_values(int axis) const {
  std::vector<NamedValue> out;
  if (!map_) return out;
  for (std::size_t r = 0; r < map_->registers.size(); ++r) {
    const auto i = slot(static_cast<int>(r), axis);
    if (i >= values_.size() || !values_[i].have) continue;
    const auto& reg = map_->registers[r];
    out.push_back({reg.name, canonical_unit(reg.unit->dimension), values_[i].value, values_[i].raw});
  }
  return out;
}

std::vector<std::string_view> TableReading::flags_on(int axis) const {
  std::vector<std::string_view> out;
  if (!map_) return out;
  for (std::size_t f = 0; f < map_->flags.size(); ++f)
    if (flag(static_cast<int>(f), axis).value_or(false)) out.push_back(map_->flags[f].name);
  return out;
}

void TableReading::set(int reg, int axis, std::uint64_t raw, double value) {
  const auto i = slot(reg, axis);
  if (i < values_.size()) values_[i] = Slot{true, raw, value};
}

void TableReading::set_flag(int flag, int axis, bool on) {
  const auto i = flag_slot(flag, axis);
  if (i < flags_.size()) flags_[i] = on ? 1 : 0;
}

void TableReading::clear() noexcept {
  for (auto& s : values_) s = Slot{};
  for (auto& f : flags_) f = -1;
}

}  // namespace fogrig::devices
