#include "fogrig/protocols/described_table.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "wire_value.hpp"

namespace fogrig::protocols::desc {
namespace {

using devices::Area;
using devices::Block;
using devices::CommandKind;
using devices::FlagRole;
using devices::Register;
using devices::Role;
using devices::TableMap;
namespace mb = modbus;

void put16(mb::Bytes& b, std::uint16_t v) {
  b.push_back(static_cast<std::uint8_t>(v >> 8));
  b.push_back(static_cast<std::uint8_t>(v & 0xFF));
}
std::uint16_t get16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>((std::uint16_t{p[0]} << 8) | p[1]);
}
void put_bits(mb::Bytes& b, std::span<const std::uint16_t> bits) {
  // Packed LSB first, the first bit in bit 0 of the first byte (V1.1b §6.1).
  const std::size_t n = (bits.size() + 7) / 8;
  b.push_back(static_cast<std::uint8_t>(n));
  for (std::size_t i = 0; i < n; ++i) {
    std::uint8_t v = 0;
    for (std::size_t j = 0; j < 8 && 8 * i + j < bits.size(); ++j)
      if (bits[8 * i + j] != 0) v = static_cast<std::uint8_t>(v | (1u << j));
    b.push_back(v);
  }
}

bool scope_matches(const Register& r, int axis) { return r.per_axis == (axis != 0); }

// Absolute address of a register for `axis` (0 = a global register).
std::uint16_t address_of(const TableMap& m, const Register& r, int axis) {
  return m.address(r, axis == 0 ? 1 : axis);
}

}  // namespace

std::uint8_t function_code(const Read& r) noexcept {
  switch (r.area) {
    case Area::coil: return 0x01;
    case Area::discrete: return 0x02;
    case Area::holding: return 0x03;
    case Area::input: return 0x04;
  }
  return 0;
}

std::uint8_t function_code(const Write& w) noexcept {
  if (w.area == Area::coil) return w.single ? 0x05 : 0x0F;
  return w.single ? 0x06 : 0x10;
}

mb::Bytes pdu(const Read& r) {
  mb::Bytes b{function_code(r)};
  put16(b, r.address);
  put16(b, r.count);
  return b;
}

mb::Bytes pdu(const Write& w) {
  switch (function_code(w)) {
    case 0x05: {
      mb::Bytes b{0x05};
      put16(b, w.address);
      put16(b, w.values.at(0) != 0 ? 0xFF00 : 0x0000);
      return b;
    }
    case 0x0F: {
      mb::Bytes b{0x0F};
      put16(b, w.address);
      put16(b, static_cast<std::uint16_t>(w.values.size()));
      put_bits(b, w.values);
      return b;
    }
    case 0x06: return mb::write_single_pdu(w.address, w.values.at(0));
    default: return mb::write_multiple_pdu(w.address, w.values);
  }
}

std::string_view to_string(EncodeError e) noexcept {
  switch (e) {
    case EncodeError::none: return "ok";
    case EncodeError::no_such_command: return "the description gives no such command";
    case EncodeError::bad_axis: return "no such axis";
    case EncodeError::not_finite: return "not a finite number";
    case EncodeError::out_of_range: return "out of the register's range";
  }
  return "?";
}

// ---- TableCodec ------------------------------------------------------------------------------

TableCodec::TableCodec(std::shared_ptr<const TableMap> map) : map_(std::move(map)) {
  if (!map_) throw std::invalid_argument("TableCodec needs a table map");
}

std::vector<BlockRead> TableCodec::axis_reads(int axis, Block::When when) const {
  std::vector<BlockRead> out;
  for (std::size_t i = 0; i < map_->blocks.size(); ++i) {
    const Block& b = map_->blocks[i];
    if (b.when != when || b.per_axis != (axis != 0)) continue;
    out.push_back({Read{b.area, map_->address(b, axis == 0 ? 1 : axis), b.count}, static_cast<int>(i), axis});
  }
  return out;
}

std::vector<BlockRead> TableCodec::connect_reads() const {
  std::vector<BlockRead> out;
  for (const auto when : {Block::When::connect, Block::When::poll})
    for (int axis = 0; axis <= map_->axes; ++axis) {
      auto r = axis_reads(axis, when);
      out.insert(out.end(), r.begin(), r.end());
    }
  return out;
}

std::vector<BlockRead> TableCodec::poll_reads() const {
  std::vector<BlockRead> out;
  for (int axis = 0; axis <= map_->axes; ++axis) {
    auto r = axis_reads(axis, Block::When::poll);
    out.insert(out.end(), r.begin(), r.end());
  }
  return out;
}

double TableCodec::decode_value(const Register& r, std::span<const std::uint16_t> words,
                                std::uint64_t* raw) const {
  // Word orders apply to multi-register values; a single register is as Modbus sends it.
  std::uint64_t bits = 0;
  if (r.type == devices::ValueType::bit)
    bits = words[0] != 0 ? 1 : 0;
  else if (r.words() == 1)
    bits = words[0];
  else
    bits = detail::read_words(words.first(r.words()), r.word_order);
  if (raw) *raw = bits;
  const double v = detail::value_of(r.type, bits, detail::width_of(r.type, 0));
  return r.unit->to(r.scale.apply(v));
}

std::optional<std::vector<std::uint16_t>> TableCodec::encode_value(const Register& r,
                                                                   double canonical) const {
  const double raw = r.scale.invert(r.unit->from(canonical));
  const auto bits = detail::bits_checked(r.type, raw, detail::width_of(r.type, 0));
  if (!bits) return std::nullopt;
  std::vector<std::uint16_t> w(r.words());
  if (r.words() == 1)
    w[0] = static_cast<std::uint16_t>(*bits);
  else
    detail::write_words(w, r.word_order, *bits);
  return w;
}

void TableCodec::decode(const BlockRead& b, std::span<const std::uint16_t> words,
                        devices::TableReading& into) const {
  const std::uint32_t lo = b.read.address;
  const std::uint32_t hi = lo + std::min<std::size_t>(words.size(), b.read.count);
  std::vector<char> decoded(map_->registers.size(), 0);
  for (std::size_t i = 0; i < map_->registers.size(); ++i) {
    const Register& r = map_->registers[i];
    if (r.area != b.read.area || !scope_matches(r, b.axis)) continue;
    const std::uint32_t a = address_of(*map_, r, b.axis);
    if (a < lo || a + r.words() > hi) continue;
    std::uint64_t raw = 0;
    const double v = decode_value(r, words.subspan(a - lo, r.words()), &raw);
    into.set(static_cast<int>(i), b.axis, raw, v);
    decoded[i] = 1;
  }
  for (std::size_t f = 0; f < map_->flags.size(); ++f) {
    const auto& flag = map_->flags[f];
    if (flag.per_axis != (b.axis != 0) || !decoded[static_cast<std::size_t>(flag.at.reg)]) continue;
    const std::uint64_t raw = *into.raw(flag.at.reg, b.axis);
    const bool bit = flag.at.bit < 0 ? raw != 0 : ((raw >> flag.at.bit) & 1u) != 0;
    into.set_flag(static_cast<int>(f), b.axis, bit != flag.at.invert);
  }
}

Encoded TableCodec::command(CommandKind k, int axis, const Arguments& args) const {
  Encoded out;
  const devices::Command* cmd = map_->command(k);
  if (!cmd) {
    out.error = EncodeError::no_such_command;
    out.detail = std::string(devices::to_string(k));
    return out;
  }
  const bool per_axis = devices::is_axis_command(k);
  if (per_axis && !map_->valid_axis(axis)) {
    out.error = EncodeError::bad_axis;
    out.detail = "axis " + std::to_string(axis);
    return out;
  }
  const int row = per_axis ? axis : 0;
  struct Value {
    int reg;
    std::uint32_t address;
    std::vector<std::uint16_t> words;
  };
  std::vector<Value> values;
  auto add = [&](int reg) -> bool {
    const Register& r = map_->registers[static_cast<std::size_t>(reg)];
    std::optional<double> v;
    if (r.role == Role::mode) {
      const auto mode = devices::mode_of(k);
      const devices::Code* code = mode ? map_->mode_code(*mode) : nullptr;
      v = code ? static_cast<double>(code->value) : 0.0;
    } else if (r.role) {
      v = args.get(*r.role);
    }
    std::vector<std::uint16_t> w;
    if (!v && cmd->position_limits >= 0 &&
        map_->controls[static_cast<std::size_t>(cmd->position_limits)].at.reg == reg) {
      // The settings word that holds the position-limits bit.
      const auto base = static_cast<std::uint16_t>(r.value.value_or(0.0));
      w = {control_write(cmd->position_limits, row, base, args.position_limits_active).values[0]};
    } else {
      const double value = v ? *v : (r.value ? r.unit->to(*r.value) : 0.0);
      const auto enc = encode_value(r, value);
      if (!enc) {
        out.error = std::isfinite(value) || devices::is_float(r.type) ? EncodeError::out_of_range
                                                                      : EncodeError::not_finite;
        out.detail = r.name;
        return false;
      }
      w = *enc;
    }
    values.push_back({reg, address_of(*map_, r, row), std::move(w)});
    return true;
  };
  for (const int reg : cmd->writes)
    if (!add(reg)) return out;
  for (const int reg : cmd->optional) {
    const auto& r = map_->registers[static_cast<std::size_t>(reg)];
    if (r.role && args.get(*r.role) && !add(reg)) return out;
  }
  std::sort(values.begin(), values.end(), [&](const Value& a, const Value& b) {
    const auto& ra = map_->registers[static_cast<std::size_t>(a.reg)];
    const auto& rb = map_->registers[static_cast<std::size_t>(b.reg)];
    return std::pair(ra.area, a.address) < std::pair(rb.area, b.address);
  });
  // Contiguous registers of one area go in one request (a multi-register value is never split).
  for (std::size_t i = 0; i < values.size(); ++i) {
    const Area area = map_->registers[static_cast<std::size_t>(values[i].reg)].area;
    auto& writes = out.plan.writes;
    if (!writes.empty() && writes.back().area == area &&
        writes.back().address + writes.back().values.size() == values[i].address) {
      writes.back().values.insert(writes.back().values.end(), values[i].words.begin(), values[i].words.end());
    } else {
      writes.push_back(Write{area, static_cast<std::uint16_t>(values[i].address), values[i].words, false});
    }
  }
  for (auto& w : out.plan.writes) w.single = w.values.size() == 1 && map_->modbus.single_write;
  out.plan.go = cmd->go;
  out.plan.go_edge = cmd->go >= 0 && map_->controls[static_cast<std::size_t>(cmd->go)].edge;
  out.plan.release = cmd->release;
  return out;
}

std::uint16_t TableCodec::control_mask(int control) const noexcept {
  const auto& c = map_->controls[static_cast<std::size_t>(control)];
  return c.at.bit < 0 ? 0 : static_cast<std::uint16_t>(1u << c.at.bit);
}

bool TableCodec::control_on(int control, std::uint16_t word) const noexcept {
  const auto& c = map_->controls[static_cast<std::size_t>(control)];
  const bool bit = c.at.bit < 0 ? word != 0 : (word & control_mask(control)) != 0;
  return bit != c.at.invert;
}

Write TableCodec::control_write(int control, int axis, std::uint16_t word, bool on) const {
  const auto& c = map_->controls[static_cast<std::size_t>(control)];
  const Register& r = map_->registers[static_cast<std::size_t>(c.at.reg)];
  const bool level = on != c.at.invert;
  Write w;
  w.area = r.area;
  w.address = address_of(*map_, r, c.per_axis ? axis : 0);
  w.single = map_->modbus.single_write;
  if (c.at.bit < 0) {
    w.values = {static_cast<std::uint16_t>(level ? 1 : 0)};
  } else {
    const auto mask = control_mask(control);
    w.values = {static_cast<std::uint16_t>(level ? (word | mask) : (word & ~mask))};
  }
  return w;
}

Read TableCodec::control_read(int control, int axis) const {
  const auto& c = map_->controls[static_cast<std::size_t>(control)];
  const Register& r = map_->registers[static_cast<std::size_t>(c.at.reg)];
  return Read{r.area, address_of(*map_, r, c.per_axis ? axis : 0), r.words()};
}

std::optional<double> TableCodec::total_angle_deg(const devices::TableReading& r, int axis) const noexcept {
  const auto pos = r.value(Role::position, axis);
  if (!pos) return std::nullopt;
  const auto rev = r.value(Role::revolutions, axis);
  return rev ? *rev + *pos : *pos;
}

bool TableCodec::confirms(const Ticket& t, const devices::TableReading& now) const noexcept {
  using Goal = Ticket::Goal;
  const int counter = map_->confirm.counter;
  if (counter >= 0) {
    const auto c = now.raw(counter, t.axis);
    if (!c) return false;
    // Counters wrap: "after" is a positive difference in two's complement of their width.
    const unsigned width = 16u * map_->registers[static_cast<std::size_t>(counter)].words();
    const std::uint64_t d = (*c - t.counter) & (width >= 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << width) - 1);
    if (d == 0 || (d >> (width - 1)) != 0) return false;
  }
  if (now.has(FlagRole::fault, t.axis)) return false;
  const auto near = [](double a, double b, double tol) {
    return std::abs(a - b) <= 2.0 * tol + 1e-6 * std::max(1.0, std::abs(b));
  };
  const double window = map_->confirm.window / 2.0;  // near() takes 2 x tol
  const bool have_mode = map_->role_register(Role::mode_actual) >= 0;
  const bool have_moving = map_->role_flag(FlagRole::moving, true) >= 0;
  const auto rate = now.value(Role::rate, t.axis);
  switch (t.goal) {
    case Goal::at_rate: {
      if (map_->role_flag(FlagRole::at_rate, true) >= 0 && !now.has(FlagRole::at_rate, t.axis)) return false;
      if (have_mode && now.mode_actual(t.axis) != devices::Mode::rate) return false;
      return rate && near(*rate, t.rate_dps, window * t.at_rate_tol_dps);
    }
    case Goal::in_position: {
      if (map_->role_flag(FlagRole::in_position, true) >= 0 && !now.has(FlagRole::in_position, t.axis))
        return false;
      const auto angle = total_angle_deg(now, t.axis);
      if (!angle) return false;
      double d = *angle - t.target_deg;
      if (t.target_on_circle) {
        d = std::fmod(d, 360.0);
        if (d > 180.0) d -= 360.0;
        if (d < -180.0) d += 360.0;
      }
      return near(d, 0.0, window * t.in_position_tol_deg);
    }
    case Goal::running:
      if (have_mode && now.mode_actual(t.axis) != t.mode) return false;
      return have_moving ? now.has(FlagRole::moving, t.axis) : (rate && *rate != 0.0);
    case Goal::at_rest:
      return have_moving ? !now.has(FlagRole::moving, t.axis)
                         : (rate && std::abs(*rate) <= map_->confirm.rate_tolerance_dps);
  }
  return false;
}

std::vector<BlockRead> PollSchedule::due(std::chrono::steady_clock::time_point now) {
  std::vector<BlockRead> out;
  for (const auto& b : codec_->poll_reads()) {
    const auto period = codec_->map().blocks[static_cast<std::size_t>(b.block)].poll_period;
    if (period.count() == 0) {
      out.push_back(b);
      continue;
    }
    const int key = b.block * (devices::kMaxAxes + 1) + b.axis;
    auto it = std::find_if(last_.begin(), last_.end(), [&](const auto& p) { return p.first == key; });
    if (it == last_.end()) {
      last_.emplace_back(key, now);
      out.push_back(b);
    } else if (now - it->second >= period) {
      it->second = now;
      out.push_back(b);
    }
  }
  return out;
}

// ---- server side -----------------------------------------------------------------------------

std::variant<ServerRequest, mb::Exception> parse_server_request(std::span<const std::uint8_t> pdu) {
  if (pdu.empty()) return mb::Exception::illegal_function;
  ServerRequest r;
  r.function = pdu[0];
  switch (pdu[0]) {
    case 0x01:
    case 0x02:
      if (pdu.size() != 5) return mb::Exception::illegal_data_value;
      r.address = get16(&pdu[1]);
      r.count = get16(&pdu[3]);
      if (r.count < 1 || r.count > devices::kMaxReadBits) return mb::Exception::illegal_data_value;
      return r;
    case 0x05: {
      if (pdu.size() != 5) return mb::Exception::illegal_data_value;
      r.address = get16(&pdu[1]);
      const std::uint16_t v = get16(&pdu[3]);
      if (v != 0xFF00 && v != 0x0000) return mb::Exception::illegal_data_value;
      r.count = 1;
      r.values = {static_cast<std::uint16_t>(v == 0xFF00 ? 1 : 0)};
      return r;
    }
    case 0x0F: {
      if (pdu.size() < 6) return mb::Exception::illegal_data_value;
      r.address = get16(&pdu[1]);
      r.count = get16(&pdu[3]);
      const std::size_t bytes = pdu[5];
      if (r.count < 1 || r.count > devices::kMaxWriteBits || bytes != (r.count + 7u) / 8u ||
          pdu.size() != 6 + bytes)
        return mb::Exception::illegal_data_value;
      for (std::size_t i = 0; i < r.count; ++i)
        r.values.push_back(static_cast<std::uint16_t>((pdu[6 + i / 8] >> (i % 8)) & 1u));
      return r;
    }
    default: {
      const auto parsed = mb::parse_request(pdu);
      if (const auto* e = std::get_if<mb::Exception>(&parsed)) return *e;
      const auto& q = std::get<mb::Request>(parsed);
      r.address = q.address;
      r.count = q.count;
      r.values = q.values;
      return r;
    }
  }
}

mb::Bytes response_pdu(const ServerRequest& r, std::span<const std::uint16_t> data) {
  switch (r.function) {
    case 0x01:
    case 0x02: {
      mb::Bytes b{r.function};
      put_bits(b, data);
      return b;
    }
    case 0x03: return mb::read_response_pdu(mb::Function::read_holding_registers, data);
    case 0x04: return mb::read_response_pdu(mb::Function::read_input_registers, data);
    case 0x05: {
      mb::Bytes b{0x05};
      put16(b, r.address);
      put16(b, r.values.at(0) != 0 ? 0xFF00 : 0x0000);
      return b;
    }
    case 0x06: return mb::write_single_response_pdu(r.address, r.values.at(0));
    case 0x0F: {
      mb::Bytes b{0x0F};
      put16(b, r.address);
      put16(b, r.count);
      return b;
    }
    case 0x10: return mb::write_multiple_response_pdu(r.address, r.count);
    default:
      return mb::exception_pdu(r.function, static_cast<std::uint8_t>(mb::Exception::illegal_function));
  }
}

namespace {

std::optional<Area> area_of_function(std::uint8_t fc, bool& write) {
  write = false;
  switch (fc) {
    case 0x01: return Area::coil;
    case 0x02: return Area::discrete;
    case 0x03: return Area::holding;
    case 0x04: return Area::input;
    case 0x05:
    case 0x0F: write = true; return Area::coil;
    case 0x06:
    case 0x10: write = true; return Area::holding;
    default: return std::nullopt;
  }
}

std::uint32_t key_of(Area a, std::uint32_t address) {
  return (static_cast<std::uint32_t>(a) << 16) | address;
}

}  // namespace

RegisterImage::RegisterImage(std::shared_ptr<const TableMap> map)
    : map_(std::move(map)), codec_(map_) {
  const auto n = map_->registers.size();
  for (std::size_t i = 0; i < n; ++i) {
    const Register& r = map_->registers[i];
    for (int axis = r.per_axis ? 1 : 0; axis <= (r.per_axis ? map_->axes : 0); ++axis) {
      const std::uint32_t a = address_of(*map_, r, axis);
      for (int w = 0; w < r.words(); ++w)
        slots_.push_back({key_of(r.area, a + static_cast<std::uint32_t>(w)), static_cast<int>(i), axis, w});
    }
  }
  std::sort(slots_.begin(), slots_.end(), [](const Slot& a, const Slot& b) { return a.key < b.key; });
  values_.assign(slots_.size(), 0);
  first_.assign(static_cast<std::size_t>(map_->axes + 1) * n, slots_.size());
  for (std::size_t i = 0; i < slots_.size(); ++i)
    if (slots_[i].word == 0)
      first_[static_cast<std::size_t>(slots_[i].axis) * n + static_cast<std::size_t>(slots_[i].reg)] = i;
  for (std::size_t i = 0; i < n; ++i) {
    const Register& r = map_->registers[i];
    if (!r.value) continue;
    for (int axis = r.per_axis ? 1 : 0; axis <= (r.per_axis ? map_->axes : 0); ++axis)
      set(static_cast<int>(i), axis, r.unit->to(*r.value));  // `value` is in the register's unit
  }
}

const RegisterImage::Slot* RegisterImage::find(Area a, std::uint16_t address) const noexcept {
  const std::uint32_t k = key_of(a, address);
  const auto it = std::lower_bound(slots_.begin(), slots_.end(), k,
                                   [](const Slot& s, std::uint32_t key) { return s.key < key; });
  return it != slots_.end() && it->key == k ? &*it : nullptr;
}

std::size_t RegisterImage::index(const Slot& s) const noexcept {
  return static_cast<std::size_t>(&s - slots_.data());
}

std::size_t RegisterImage::first_word(int reg, int axis) const {
  return first_.at(static_cast<std::size_t>(axis) * map_->registers.size() + static_cast<std::size_t>(reg));
}

std::vector<std::uint16_t> RegisterImage::words(int reg, int axis) const {
  const auto i = first_word(reg, axis);
  const auto n = map_->registers[static_cast<std::size_t>(reg)].words();
  if (i >= slots_.size()) return std::vector<std::uint16_t>(n, 0);
  return {values_.begin() + static_cast<std::ptrdiff_t>(i), values_.begin() + static_cast<std::ptrdiff_t>(i + n)};
}

void RegisterImage::put_words(int reg, int axis, std::span<const std::uint16_t> w) {
  const auto i = first_word(reg, axis);
  if (i >= slots_.size()) return;
  std::copy(w.begin(), w.end(), values_.begin() + static_cast<std::ptrdiff_t>(i));
}

std::optional<mb::Exception> RegisterImage::check(const ServerRequest& r) const {
  bool write = false;
  const auto area = area_of_function(r.function, write);
  if (!area) return mb::Exception::illegal_function;
  // A function for an area the table does not have is one it does not implement.
  const bool has_area = std::any_of(map_->registers.begin(), map_->registers.end(),
                                    [&](const Register& reg) { return reg.area == *area; });
  if (!has_area) return mb::Exception::illegal_function;
  if (std::uint32_t{r.address} + r.count > 0x10000u) return mb::Exception::illegal_data_address;
  // A read may span the gaps inside one of the map's blocks (the table answers them, as 0): the
  // description reads them so.
  const auto in_block = [&](std::uint32_t a) {
    for (const auto& b : map_->blocks) {
      if (b.area != *area) continue;
      for (int axis = b.per_axis ? 1 : 0; axis <= (b.per_axis ? map_->axes : 0); ++axis) {
        const std::uint32_t lo = map_->address(b, axis == 0 ? 1 : axis);
        if (a >= lo && a < lo + b.count) return true;
      }
    }
    return false;
  };
  for (std::uint32_t a = r.address; a < std::uint32_t{r.address} + r.count; ++a) {
    const Slot* s = find(*area, static_cast<std::uint16_t>(a));
    if (!s && (write || !in_block(a))) return mb::Exception::illegal_data_address;
    if (!s) continue;
    if (write && map_->registers[static_cast<std::size_t>(s->reg)].access != devices::Access::read_write)
      return mb::Exception::illegal_data_address;
  }
  if (write && r.count > 0) {
    // A multi-register value is written whole, in one request: no half writes.
    const Slot* first = find(*area, r.address);
    const Slot* last = find(*area, static_cast<std::uint16_t>(r.address + r.count - 1));
    if (first->word != 0 ||
        last->word + 1 != map_->registers[static_cast<std::size_t>(last->reg)].words())
      return mb::Exception::illegal_data_value;
  }
  return std::nullopt;
}

std::vector<std::uint16_t> RegisterImage::read(Area a, std::uint16_t address, std::uint16_t count) const {
  std::vector<std::uint16_t> out(count, 0);
  for (std::uint32_t i = 0; i < count && address + i <= 0xFFFFu; ++i)
    if (const Slot* s = find(a, static_cast<std::uint16_t>(address + i))) out[i] = values_[index(*s)];
  return out;
}

std::vector<RegisterImage::Change> RegisterImage::write(Area a, std::uint16_t address,
                                                        std::span<const std::uint16_t> values) {
  std::vector<std::pair<int, int>> touched;
  std::vector<std::uint64_t> before;
  for (std::size_t i = 0; i < values.size() && address + i <= 0xFFFFu; ++i) {
    const Slot* s = find(a, static_cast<std::uint16_t>(address + i));
    if (!s) continue;
    const std::pair<int, int> key{s->reg, s->axis};
    if (std::find(touched.begin(), touched.end(), key) == touched.end()) {
      touched.push_back(key);
      before.push_back(raw(s->reg, s->axis));
    }
    values_[index(*s)] = devices::is_bit_area(a) ? static_cast<std::uint16_t>(values[i] != 0) : values[i];
  }
  std::vector<Change> changes;
  for (std::size_t i = 0; i < touched.size(); ++i) {
    const auto after = raw(touched[i].first, touched[i].second);
    if (after != before[i]) changes.push_back({touched[i].first, touched[i].second, before[i], after});
  }
  return changes;
}

std::vector<std::uint16_t> RegisterImage::execute(const ServerRequest& r, std::vector<Change>* changes) {
  bool write = false;
  const auto area = area_of_function(r.function, write);
  if (!area) return {};
  if (!write) return read(*area, r.address, r.count);
  auto c = this->write(*area, r.address, r.values);
  if (changes) *changes = std::move(c);
  return {};
}

bool RegisterImage::set(int reg, int axis, double canonical) {
  const Register& r = map_->registers[static_cast<std::size_t>(reg)];
  const auto w = codec_.encode_value(r, canonical);
  if (!w) return false;
  put_words(reg, axis, *w);
  return true;
}

bool RegisterImage::set(Role role, int axis, double canonical) {
  const int reg = map_->role_register(role);
  return reg >= 0 && set(reg, axis, canonical);
}

double RegisterImage::get(int reg, int axis) const {
  const auto w = words(reg, axis);
  return codec_.decode_value(map_->registers[static_cast<std::size_t>(reg)], w);
}

std::optional<double> RegisterImage::get(Role role, int axis) const {
  const int reg = map_->role_register(role);
  if (reg < 0) return std::nullopt;
  return get(reg, axis);
}

std::uint64_t RegisterImage::raw(int reg, int axis) const {
  const auto w = words(reg, axis);
  std::uint64_t bits = 0;
  (void)codec_.decode_value(map_->registers[static_cast<std::size_t>(reg)], w, &bits);
  return bits;
}

void RegisterImage::set_raw(int reg, int axis, std::uint64_t bits) {
  const Register& r = map_->registers[static_cast<std::size_t>(reg)];
  std::vector<std::uint16_t> w(r.words());
  if (r.type == devices::ValueType::bit)
    w[0] = bits != 0 ? 1 : 0;
  else if (r.words() == 1)
    w[0] = static_cast<std::uint16_t>(bits);
  else
    detail::write_words(w, r.word_order, bits);
  put_words(reg, axis, w);
}

void RegisterImage::set_flag(int flag, int axis, bool on) {
  const auto& f = map_->flags[static_cast<std::size_t>(flag)];
  const bool bit = on != f.at.invert;
  if (f.at.bit < 0) {
    set_raw(f.at.reg, axis, bit ? 1 : 0);
    return;
  }
  std::uint64_t v = raw(f.at.reg, axis);
  const std::uint64_t mask = std::uint64_t{1} << f.at.bit;
  v = bit ? (v | mask) : (v & ~mask);
  set_raw(f.at.reg, axis, v);
}

bool RegisterImage::set_flag(FlagRole role, int axis, bool on) {
  const int f = map_->role_flag(role, axis != 0);
  if (f < 0) return false;
  set_flag(f, axis, on);
  return true;
}

bool RegisterImage::flag(int flag, int axis) const {
  const auto& f = map_->flags[static_cast<std::size_t>(flag)];
  const std::uint64_t v = raw(f.at.reg, axis);
  const bool bit = f.at.bit < 0 ? v != 0 : ((v >> f.at.bit) & 1u) != 0;
  return bit != f.at.invert;
}

bool RegisterImage::control(int control, int axis) const {
  const auto& c = map_->controls[static_cast<std::size_t>(control)];
  const auto w = raw(c.at.reg, c.per_axis ? axis : 0);
  return codec_.control_on(control, static_cast<std::uint16_t>(w));
}

devices::TableReading RegisterImage::reading() const {
  devices::TableReading out(map_);
  for (std::size_t i = 0; i < map_->registers.size(); ++i) {
    const Register& r = map_->registers[i];
    for (int axis = r.per_axis ? 1 : 0; axis <= (r.per_axis ? map_->axes : 0); ++axis) {
      std::uint64_t bits = 0;
      const double v = codec_.decode_value(r, words(static_cast<int>(i), axis), &bits);
      out.set(static_cast<int>(i), axis, bits, v);
    }
  }
  for (std::size_t f = 0; f < map_->flags.size(); ++f) {
    const auto& fl = map_->flags[f];
    for (int axis = fl.per_axis ? 1 : 0; axis <= (fl.per_axis ? map_->axes : 0); ++axis)
      out.set_flag(static_cast<int>(f), axis, flag(static_cast<int>(f), axis));
  }
  return out;
}

}  // namespace fogrig::protocols::desc
