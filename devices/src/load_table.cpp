// Loader of Modbus table maps (docs/devices.md, "Table maps"): fills a TableMap from the TOML
// tree and checks it as a whole (overlaps, blocks, Modbus limits, commands, roles).
#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>
#include <set>
#include <tuple>

#include "load_common.hpp"
#include "loaders.hpp"

namespace fogrig::devices::detail {
namespace {

struct Scope {
  bool per_axis;
  const char* what;  // "axis" or "table"
};

class TableLoader {
 public:
  TableLoader(Reporter& rep, const std::string& file, const toml::table& root)
      : rep_(rep), file_(file), root_(root) {}

  std::shared_ptr<TableMap> run();

 private:
  void device(Section& dev);
  void modbus();
  void bases(const toml::table* axis);
  void registers(const toml::table* t, bool per_axis);
  void one_register(const std::string& name, const toml::node& n, bool per_axis);
  void flags(const toml::table* t, bool per_axis);
  void controls(const toml::table* t, bool per_axis);
  std::optional<BitRef> bit_ref(Section& s, bool per_axis, bool writable);
  void blocks(const toml::array* a, bool per_axis, const SourceRef& at);
  void modes(const toml::table* t);
  void codes(const toml::table* t, CodeTable& out, const char* what, int (*role_of)(std::string_view),
             const std::vector<std::string>& role_names, bool bits);
  void commands(const toml::table* t, bool per_axis);
  void confirm();
  void limits();
  void check_overlaps();
  void check_blocks();
  void check_roles();
  void check_commands();
  void capabilities();
  int register_ref(Section& s, std::string_view key, const Val<std::string>& name, bool per_axis);
  int control_ref(Section& s, std::string_view key, const Val<std::string>& name, bool per_axis);
  [[nodiscard]] std::vector<std::string> register_names(bool per_axis) const;
  [[nodiscard]] std::vector<std::string> control_names(bool per_axis) const;
  [[nodiscard]] std::string span_text(const Register& r, int axis) const;

  Reporter& rep_;
  const std::string& file_;
  const toml::table& root_;
  std::shared_ptr<TableMap> map_ = std::make_shared<TableMap>();
  bool have_bases_ = false;
  // Registers and controls that were described but had errors: references to them are not
  // reported again (one mistake, one message).
  std::set<std::string> broken_registers_;
  std::set<std::string> broken_controls_;
};

int fault_role_of(std::string_view s) {
  const auto r = parse_fault_role(s);
  return r ? static_cast<int>(*r) : -1;
}
int refusal_role_of(std::string_view s) {
  const auto r = parse_refusal_role(s);
  return r ? static_cast<int>(*r) : -1;
}
std::string lower(std::string_view s) {
  std::string o(s);
  for (auto& c : o) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return o;
}
template <class E, class F>
std::vector<std::string> names_of(std::size_t n, F&& to) {
  std::vector<std::string> v;
  for (std::size_t i = 0; i < n; ++i) v.emplace_back(to(static_cast<E>(i)));
  return v;
}

std::shared_ptr<TableMap> TableLoader::run() {
  Section top(rep_, file_, &root_, "table map");
  if (const toml::table* d = top.table("device", true)) {
    Section dev(rep_, file_, d, "[device]");
    device(dev);
    dev.finish();
  }
  top.allow("modbus");
  modbus();
  const toml::table* axis = top.table("axis");
  bases(axis);
  registers(top.table("registers"), false);
  Section ax(rep_, file_, axis, "[axis]");
  if (axis) {
    ax.allow("base");
    registers(ax.table("registers"), true);
  }
  // Map order (the table's, then an axis's; by area and address), whatever the file's order:
  // how summaries and status lines list them.
  std::stable_sort(map_->registers.begin(), map_->registers.end(),
                   [](const Register& a, const Register& b) {
                     return std::tuple(a.per_axis, a.area, a.address) <
                            std::tuple(b.per_axis, b.area, b.address);
                   });
  flags(top.table("flags"), false);
  controls(top.table("controls"), false);
  blocks(top.array("blocks"), false, top.where());
  if (axis) {
    flags(ax.table("flags"), true);
    controls(ax.table("controls"), true);
    blocks(ax.array("blocks"), true, ax.where());
    modes(ax.table("modes"));
    const auto faults = names_of<FaultRole>(14, [](FaultRole r) { return std::string(to_string(r)); });
    const auto refusals =
        names_of<RefusalRole>(11, [](RefusalRole r) { return std::string(to_string(r)); });
    const toml::table* fc = ax.table("faults");
    const toml::table* fb = ax.table("fault_bits");
    if (fc && fb)
      rep_.error(ref(fb->source(), file_),
                 "[axis.fault_bits]: a table has fault codes ([axis.faults]) or a fault word "
                 "([axis.fault_bits]), not both");
    codes(fb ? fb : fc, map_->faults, fb ? "[axis.fault_bits]" : "[axis.faults]", &fault_role_of,
          faults, fb != nullptr);
    codes(ax.table("refusals"), map_->refusals, "[axis.refusals]", &refusal_role_of, refusals,
          false);
    commands(ax.table("commands"), true);
    ax.finish();
  }
  commands(top.table("commands"), false);
  // Flags in register and bit order ("ENABLED|MOVING|AT_RATE" lists read like the manual).
  std::stable_sort(map_->flags.begin(), map_->flags.end(), [](const Flag& a, const Flag& b) {
    return std::tuple(a.per_axis, a.at.reg, a.at.bit) < std::tuple(b.per_axis, b.at.reg, b.at.bit);
  });
  top.allow("confirm");
  confirm();
  top.allow("limits");
  limits();
  top.finish();
  if (error_count(rep_.diagnostics()) != 0) return nullptr;
  check_overlaps();
  check_blocks();
  check_roles();
  check_commands();
  capabilities();
  return map_;
}

void TableLoader::device(Section& dev) {
  (void)dev.choice("kind", {"modbus-table", "gyro-frame"}, true);
  if (auto n = dev.string("name", true)) map_->name = n->v;
  if (auto s = dev.string("summary", true)) map_->summary = s->v;
  if (auto a = int_in(dev, "axes", 1, kMaxAxes, true)) map_->axes = static_cast<int>(a->v);
  map_->where = dev.where();
}

void TableLoader::modbus() {
  const toml::node* n = root_.get("modbus");
  Section m(rep_, file_, n ? n->as_table() : nullptr, "[modbus]");
  if (n && !n->is_table()) {
    rep_.error(ref(n->source(), file_), "'modbus' must be a table");
    return;
  }
  auto& mb = map_->modbus;
  if (auto u = int_in(m, "unit_id", 0, 247)) mb.unit_id = static_cast<int>(u->v);
  if (auto w = m.choice("word_order", {"abcd", "cdab", "badc", "dcba"}))
    mb.word_order = *parse_word_order(w->v);
  if (auto s = m.boolean("single_write")) mb.single_write = s->v;
  if (auto p = int_in(m, "tcp_port", 1, 65535)) mb.tcp_port = static_cast<std::uint16_t>(p->v);
  if (const toml::table* rtu = m.table("rtu")) {
    Section r(rep_, file_, rtu, "[modbus.rtu]");
    if (auto b = int_in(r, "baud", 300, 4000000)) mb.rtu_baud = static_cast<unsigned>(b->v);
    if (auto p = r.choice("parity", {"none", "even", "odd"}))
      mb.rtu_parity = p->v == "none" ? 'N' : (p->v == "even" ? 'E' : 'O');
    if (auto sb = int_in(r, "stop_bits", 1, 2)) mb.rtu_stop_bits = static_cast<int>(sb->v);
    r.finish();
  }
  m.finish();
}

void TableLoader::bases(const toml::table* axis) {
  if (!axis) return;
  const toml::node* b = axis->get("base");
  if (!b) {
    rep_.error(ref(axis->source(), file_),
               "[axis]: missing required key 'base' (where each axis's registers start)");
    return;
  }
  const auto axes = static_cast<std::size_t>(map_->axes);
  auto read_list = [&](const toml::node& n, std::array<std::uint16_t, kMaxAxes>& out,
                       const std::string& what) {
    const auto* a = n.as_array();
    if (!a) {
      rep_.error(ref(n.source(), file_), what + " must be an array of addresses, one per axis");
      return false;
    }
    if (a->size() != axes) {
      rep_.error(ref(n.source(), file_), what + " lists " + std::to_string(a->size()) +
                                             " addresses for " + std::to_string(axes) +
                                             " axes ([device] axes)");
      return false;
    }
    for (std::size_t i = 0; i < axes; ++i) {
      const auto* v = a->get(i)->as_integer();
      if (!v || v->get() < 0 || v->get() > 0xFFFF) {
        rep_.error(ref(a->get(i)->source(), file_), what + ": an address is 0..65535");
        return false;
      }
      out[i] = static_cast<std::uint16_t>(v->get());
    }
    return true;
  };
  if (b->is_array()) {
    std::array<std::uint16_t, kMaxAxes> one{};
    if (!read_list(*b, one, "[axis] 'base'")) return;
    for (auto& area : map_->axis_base) area = one;
    have_bases_ = true;
    return;
  }
  const auto* t = b->as_table();
  if (!t) {
    rep_.error(ref(b->source(), file_),
               "[axis] 'base' must be an array (one address per axis) or a table by area");
    return;
  }
  Section s(rep_, file_, t, "[axis.base]");
  for (const auto area : {Area::holding, Area::input, Area::coil, Area::discrete}) {
    if (const toml::node* n = s.node(to_string(area)))
      read_list(*n, map_->axis_base[static_cast<std::size_t>(area)],
                "[axis.base] '" + std::string(to_string(area)) + "'");
  }
  s.finish();
  have_bases_ = true;
}

void TableLoader::registers(const toml::table* t, bool per_axis) {
  if (!t) return;
  for (auto&& [k, v] : *t) one_register(std::string(k.str()), v, per_axis);
}

void TableLoader::one_register(const std::string& name, const toml::node& n, bool per_axis) {
  const std::string ctx = std::string(per_axis ? "axis register '" : "register '") + name + "'";
  const auto* t = n.as_table();
  if (!t) {
    rep_.error(ref(n.source(), file_),
               ctx + " must be a table ({ area = ..., " + (per_axis ? "offset" : "address") +
                   " = ..., type = ... })");
    return;
  }
  if (map_->find_register(name) >= 0) {
    rep_.error(ref(n.source(), file_),
               ctx + ": a register of this name is already described at line " +
                   std::to_string(map_->registers[static_cast<std::size_t>(map_->find_register(name))]
                                      .where.line));
    return;
  }
  Section s(rep_, file_, t, ctx);
  Register r;
  r.name = name;
  r.per_axis = per_axis;
  r.where = s.where();
  bool ok = true;
  if (auto a = s.choice("area", {"holding", "input", "coil", "discrete"}, true))
    r.area = *parse_area(a->v);
  else
    ok = false;
  if (auto a = int_in(s, per_axis ? "offset" : "address", 0, 0xFFFF, true))
    r.address = static_cast<std::uint16_t>(a->v);
  else
    ok = false;
  const bool bits = is_bit_area(r.area);
  r.type = bits ? ValueType::bit : ValueType::u16;
  if (auto ty = s.string("type")) {
    const auto parsed = parse_value_type(ty->v);
    const std::vector<std::string> allowed =
        bits ? std::vector<std::string>{"bit"}
             : std::vector<std::string>{"u16", "i16", "u32", "i32", "f32", "f64"};
    if (!parsed || std::find(allowed.begin(), allowed.end(), ty->v) == allowed.end()) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      rep_.error(ty->where, ctx + ": type \"" + ty->v + "\" is not one of " + list +
                                (bits ? " (a " + std::string(to_string(r.area)) + " is one bit)"
                                      : std::string{}) +
                                did_you_mean(ty->v, allowed));
      ok = false;
    } else {
      r.type = *parsed;
    }
  }
  r.word_order = map_->modbus.word_order;
  if (auto w = s.choice("word_order", {"abcd", "cdab", "badc", "dcba"})) r.word_order = *parse_word_order(w->v);
  double scale = 1.0, add = 0.0;
  if (auto sc = s.number("scale")) {
    if (sc->v == 0.0) {
      rep_.error(sc->where, ctx + ": 'scale' must not be 0");
      ok = false;
    }
    scale = sc->v;
  }
  if (auto ad = s.number("add")) add = ad->v;
  r.scale = Scale::from(scale, add);
  if (auto u = s.string("unit")) {
    if (const Unit* unit = unit_named(rep_, u->where, ctx, u->v))
      r.unit = unit;
    else
      ok = false;
  }
  r.access = is_writable_area(r.area) ? Access::read_write : Access::read;
  if (auto acc = s.choice("access", {"read", "read_write"})) {
    if (acc->v == "read_write" && !is_writable_area(r.area)) {
      rep_.error(acc->where, ctx + ": " + std::string(to_string(r.area)) +
                                 (r.area == Area::input ? " registers" : "s") +
                                 " cannot be written (Modbus has no write function for them)");
      ok = false;
    }
    r.access = acc->v == "read" ? Access::read : Access::read_write;
  }
  if (auto role = s.string("role")) {
    if (const auto parsed = parse_role(role->v)) {
      r.role = parsed;
    } else {
      std::vector<std::string> names;
      for (const auto& ri : roles()) names.emplace_back(ri.name);
      rep_.error(role->where, ctx + ": unknown role '" + role->v + "'" +
                                  did_you_mean(role->v, names) +
                                  " (docs/devices.md, \"Register roles\")");
      ok = false;
    }
  }
  if (auto v = s.number("value")) r.value = v->v;
  s.finish();
  if (ok && r.role) {
    const auto& ri = info(*r.role);
    if (ri.per_axis != per_axis) {
      rep_.error(r.where, ctx + ": role '" + std::string(ri.name) + "' is " +
                              (ri.per_axis ? "an axis role: describe it in [axis.registers]"
                                           : "a table role: describe it in [registers]"));
      ok = false;
    } else if (r.unit->dimension != ri.dimension) {
      rep_.error(r.where, ctx + ": role '" + std::string(ri.name) + "' needs " +
                              (ri.dimension == Dimension::none
                                   ? std::string("no unit (it is a count or a code)")
                                   : "a unit of " + std::string(to_string(ri.dimension)) + " (" +
                                         units_of(ri.dimension) + ")") +
                              (r.unit->name.empty() ? std::string(", and none is given")
                                                    : ", not '" + std::string(r.unit->name) + "'"));
      ok = false;
    } else if (ri.integer && (!is_integer(r.type) || r.type == ValueType::bit ||
                              !r.scale.identity())) {
      rep_.error(r.where, ctx + ": role '" + std::string(ri.name) +
                              "' needs an integer type without scale (it is a count or a code)");
      ok = false;
    } else if (!is_writable_area(r.area) &&
               (*r.role == Role::mode || *r.role == Role::watchdog || *r.role == Role::heartbeat ||
                ri.name.starts_with("demand") || ri.name.starts_with("limit_") ||
                ri.name.starts_with("sine_") || *r.role == Role::at_rate_tolerance ||
                *r.role == Role::in_position_tolerance || *r.role == Role::settle_time)) {
      rep_.error(r.where, ctx + ": role '" + std::string(ri.name) +
                              "' is written by fogrig: it must be a holding register or a coil");
      ok = false;
    }
  }
  if (ok && r.type == ValueType::bit && r.role)
    rep_.error(r.where, ctx + ": a one-bit " + std::string(to_string(r.area)) +
                            " cannot carry a value role; describe it as a flag or a control");
  if (ok)
    map_->registers.push_back(std::move(r));
  else
    broken_registers_.insert(name);
}

std::vector<std::string> TableLoader::register_names(bool per_axis) const {
  std::vector<std::string> v;
  for (const auto& r : map_->registers)
    if (r.per_axis == per_axis) v.push_back(r.name);
  return v;
}

std::vector<std::string> TableLoader::control_names(bool per_axis) const {
  std::vector<std::string> v;
  for (const auto& c : map_->controls)
    if (c.per_axis == per_axis) v.push_back(c.name);
  return v;
}

int TableLoader::register_ref(Section& s, std::string_view key, const Val<std::string>& name,
                              bool per_axis) {
  if (broken_registers_.count(name.v)) return -1;
  const int i = map_->find_register(name.v);
  if (i >= 0 && map_->registers[static_cast<std::size_t>(i)].per_axis == per_axis) return i;
  if (i >= 0) {
    rep_.error(name.where, s.context() + ": '" + std::string(key) + "' = \"" + name.v + "\" is " +
                               (per_axis ? "a table register; an axis needs one of its own"
                                         : "an axis register; the table needs a global one"));
    return -1;
  }
  rep_.error(name.where, s.context() + ": '" + std::string(key) + "' = \"" + name.v +
                             "\" names no " + (per_axis ? "axis " : "") + "register" +
                             did_you_mean(name.v, register_names(per_axis)));
  return -1;
}

int TableLoader::control_ref(Section& s, std::string_view key, const Val<std::string>& name,
                             bool per_axis) {
  if (broken_controls_.count(name.v)) return -1;
  const int i = map_->find_control(name.v, per_axis);
  if (i >= 0) return i;
  rep_.error(name.where, s.context() + ": '" + std::string(key) + "' = \"" + name.v +
                             "\" names no " + (per_axis ? "axis " : "table ") + "control" +
                             did_you_mean(name.v, control_names(per_axis)) + " (see [" +
                             (per_axis ? "axis." : "") + "controls])");
  return -1;
}

std::optional<BitRef> TableLoader::bit_ref(Section& s, bool per_axis, bool writable) {
  BitRef b;
  auto reg = s.string("register", true);
  if (!reg) return std::nullopt;
  b.reg = register_ref(s, "register", *reg, per_axis);
  if (b.reg < 0) return std::nullopt;
  const Register& r = map_->registers[static_cast<std::size_t>(b.reg)];
  const auto bit = s.integer("bit");
  if (r.type == ValueType::bit) {
    if (bit) {
      rep_.error(bit->where, s.context() + ": '" + r.name + "' is a " +
                                 std::string(to_string(r.area)) + ", one bit: no 'bit' here");
      return std::nullopt;
    }
  } else {
    if (!bit) {
      rep_.error(s.where(), s.context() + ": missing required key 'bit' (which bit of '" + r.name +
                                "')");
      return std::nullopt;
    }
    const int width = 16 * r.words();
    if (!is_integer(r.type)) {
      rep_.error(reg->where, s.context() + ": '" + r.name + "' is a " +
                                 std::string(to_string(r.type)) + " value; bits live in integer registers");
      return std::nullopt;
    }
    if (bit->v < 0 || bit->v >= width) {
      rep_.error(bit->where, s.context() + ": bit " + std::to_string(bit->v) + " is outside 0.." +
                                 std::to_string(width - 1) + " of " + r.name);
      return std::nullopt;
    }
    b.bit = static_cast<int>(bit->v);
  }
  if (auto inv = s.boolean("invert")) b.invert = inv->v;
  if (writable && r.words() > 1) {
    rep_.error(reg->where, s.context() + ": '" + r.name +
                               "' is a multi-register value; a control is a bit of a 16-bit "
                               "register or a coil");
    return std::nullopt;
  }
  if (writable && (!is_writable_area(r.area) || r.access != Access::read_write)) {
    rep_.error(reg->where, s.context() + ": '" + r.name + "' cannot be written (" +
                               std::string(to_string(r.area)) +
                               (r.access == Access::read ? ", access = \"read\")" : ")") +
                               "; a control needs a holding register or a coil");
    return std::nullopt;
  }
  return b;
}

void TableLoader::flags(const toml::table* t, bool per_axis) {
  if (!t) return;
  for (auto&& [k, v] : *t) {
    const std::string name(k.str());
    const std::string ctx = std::string(per_axis ? "axis flag '" : "flag '") + name + "'";
    const auto* ft = v.as_table();
    if (!ft) {
      rep_.error(ref(v.source(), file_), ctx + " must be a table ({ register = ..., bit = ... })");
      continue;
    }
    Section s(rep_, file_, ft, ctx);
    Flag f;
    f.name = name;
    f.per_axis = per_axis;
    f.where = s.where();
    const auto at = bit_ref(s, per_axis, false);
    bool ok = at.has_value();
    if (at) f.at = *at;
    if (auto role = s.string("role")) {
      const auto parsed = parse_flag_role(role->v);
      const FlagRoleInfo* ri = nullptr;
      if (parsed) ri = &flag_roles()[static_cast<std::size_t>(*parsed)];
      if (!ri || (per_axis ? !ri->axis : !ri->global)) {
        std::vector<std::string> names;
        for (const auto& fr : flag_roles())
          if (per_axis ? fr.axis : fr.global) names.emplace_back(fr.name);
        rep_.error(role->where, ctx + ": '" + role->v + "' is not " +
                                    (per_axis ? "an axis" : "a table") + " flag role" +
                                    did_you_mean(role->v, names) +
                                    " (docs/devices.md, \"Flag roles\")");
        ok = false;
      } else {
        const int dup = map_->role_flag(*parsed, per_axis);
        if (dup >= 0) {
          rep_.error(role->where, ctx + ": flag '" + map_->flags[static_cast<std::size_t>(dup)].name +
                                      "' already has role '" + role->v + "'");
          ok = false;
        }
        f.role = parsed;
      }
    }
    s.finish();
    if (ok && map_->find_flag(name, per_axis) >= 0) {
      rep_.error(f.where, ctx + " is described twice");
      ok = false;
    }
    if (ok) map_->flags.push_back(std::move(f));
  }
}

void TableLoader::controls(const toml::table* t, bool per_axis) {
  if (!t) return;
  for (auto&& [k, v] : *t) {
    const std::string name(k.str());
    const std::string ctx = std::string(per_axis ? "axis control '" : "control '") + name + "'";
    const auto* ct = v.as_table();
    if (!ct) {
      rep_.error(ref(v.source(), file_),
                 ctx + " must be a table ({ register = ..., bit = ..., kind = \"edge\" })");
      continue;
    }
    Section s(rep_, file_, ct, ctx);
    Control c;
    c.name = name;
    c.per_axis = per_axis;
    c.where = s.where();
    const auto at = bit_ref(s, per_axis, true);
    bool ok = at.has_value();
    if (at) c.at = *at;
    if (auto kind = s.choice("kind", {"edge", "level"}, true))
      c.edge = kind->v == "edge";
    else
      ok = false;
    s.finish();
    if (ok)
      map_->controls.push_back(std::move(c));
    else
      broken_controls_.insert(name);
  }
}

void TableLoader::blocks(const toml::array* a, bool per_axis, const SourceRef& at) {
  (void)at;
  if (!a) return;
  for (const toml::node& el : *a) {
    const auto* bt = el.as_table();
    if (!bt) {
      rep_.error(ref(el.source(), file_), std::string(per_axis ? "[[axis.blocks]]" : "[[blocks]]") +
                                              ": every block must be a table");
      continue;
    }
    Section s(rep_, file_, bt, per_axis ? "[[axis.blocks]]" : "[[blocks]]");
    Block b;
    b.per_axis = per_axis;
    b.where = s.where();
    bool ok = true;
    if (auto n = s.string("name", true)) {
      b.name = n->v;
      if (map_->find_block(b.name) >= 0) {
        rep_.error(n->where, s.context() + ": a block named '" + b.name + "' already exists");
        ok = false;
      }
    } else {
      ok = false;
    }
    const std::string ctx = std::string(per_axis ? "axis block '" : "block '") + b.name + "'";
    if (auto ar = s.choice("area", {"holding", "input", "coil", "discrete"}, true))
      b.area = *parse_area(ar->v);
    else
      ok = false;
    if (auto ad = int_in(s, per_axis ? "offset" : "address", 0, 0xFFFF, true))
      b.address = static_cast<std::uint16_t>(ad->v);
    else
      ok = false;
    if (auto c = s.integer("count", true)) {
      const std::int64_t max = is_bit_area(b.area) ? kMaxReadBits : kMaxReadRegisters;
      if (c->v < 1 || c->v > max) {
        rep_.error(c->where, ctx + ": reads " + std::to_string(c->v) + " " +
                                 (is_bit_area(b.area) ? "bits" : "registers") +
                                 "; one Modbus read takes 1 to " + std::to_string(max));
        ok = false;
      } else {
        b.count = static_cast<std::uint16_t>(c->v);
      }
    } else {
      ok = false;
    }
    if (auto w = s.choice("read", {"poll", "connect"})) b.when = w->v == "poll" ? Block::When::poll : Block::When::connect;
    if (auto p = int_in(s, "poll_ms", 0, 3'600'000)) {
      if (b.when != Block::When::poll)
        rep_.warning(p->where, ctx + ": 'poll_ms' has no effect on a block read at connect");
      b.poll_period = std::chrono::milliseconds(p->v);
    }
    s.finish();
    if (ok) map_->blocks.push_back(std::move(b));
  }
}

void TableLoader::modes(const toml::table* t) {
  if (!t) return;
  const auto role_names =
      names_of<Mode>(kModeCount, [](Mode m) { return std::string(to_string(m)); });
  for (auto&& [k, v] : *t) {
    Code c;
    c.name = std::string(k.str());
    c.where = ref(k.source(), file_);
    const std::string ctx = "mode '" + c.name + "'";
    std::optional<std::string> role;
    if (const auto* i = v.as_integer()) {
      c.value = i->get();
      if (parse_mode(lower(c.name))) role = lower(c.name);
    } else if (const auto* mt = v.as_table()) {
      Section s(rep_, file_, mt, ctx);
      if (auto code = s.integer("code", true)) c.value = code->v;
      else continue;
      if (auto r = s.choice("role", role_names)) role = r->v;
      s.finish();
    } else {
      rep_.error(ref(v.source(), file_),
                 ctx + " must be a code (an integer) or { code = N, role = \"rate\" }");
      continue;
    }
    if (role) {
      c.role = static_cast<int>(*parse_mode(*role));
      if (map_->mode_code(static_cast<Mode>(c.role))) {
        rep_.error(c.where, ctx + ": mode " + *role + " already has a code");
        continue;
      }
    }
    if (map_->mode_by_value(c.value)) {
      rep_.error(c.where, ctx + ": code " + std::to_string(c.value) + " is already mode '" +
                              map_->mode_by_value(c.value)->name + "'");
      continue;
    }
    map_->modes.push_back(std::move(c));
  }
}

void TableLoader::codes(const toml::table* t, CodeTable& out, const char* what,
                        int (*role_of)(std::string_view), const std::vector<std::string>& role_names,
                        bool bits) {
  out.bits = bits;
  if (!t) return;
  for (auto&& [k, v] : *t) {
    Code c;
    c.name = std::string(k.str());
    c.where = ref(k.source(), file_);
    const std::string ctx = std::string(what) + " '" + c.name + "'";
    const char* code_key = bits ? "bit" : "code";
    if (const auto* i = v.as_integer()) {
      c.value = i->get();
      c.role = role_of(lower(c.name));
    } else if (const auto* ct = v.as_table()) {
      Section s(rep_, file_, ct, ctx);
      if (auto code = s.integer(code_key, true)) c.value = code->v;
      else continue;
      if (auto r = s.choice("role", role_names)) c.role = role_of(r->v);
      else c.role = role_of(lower(c.name));
      s.finish();
    } else {
      rep_.error(ref(v.source(), file_), ctx + " must be " + (bits ? "a bit number" : "a code") +
                                             " or { " + code_key + " = N, role = \"...\" }");
      continue;
    }
    if (bits && (c.value < 0 || c.value > 63)) {
      rep_.error(c.where, ctx + ": bit " + std::to_string(c.value) + " is outside 0..63");
      continue;
    }
    if (const Code* dup = out.find(c.value)) {
      rep_.error(c.where, ctx + ": " + (bits ? "bit " : "code ") + std::to_string(c.value) +
                              " is already '" + dup->name + "'");
      continue;
    }
    out.codes.push_back(std::move(c));
  }
}

void TableLoader::commands(const toml::table* t, bool per_axis) {
  if (!t) return;
  for (auto&& [k, v] : *t) {
    const std::string key(k.str());
    const auto kind = per_axis ? parse_axis_command(key) : parse_global_command(key);
    const std::string scope = per_axis ? "[axis.commands]" : "[commands]";
    if (!kind) {
      std::vector<std::string> names;
      for (std::size_t i = 0; i < 17; ++i) {
        const auto ck = static_cast<CommandKind>(i);
        if (is_axis_command(ck) == per_axis)
          names.emplace_back(ck == CommandKind::system_fault_reset ? "fault_reset" : to_string(ck));
      }
      rep_.error(ref(k.source(), file_), scope + ": unknown command '" + key + "'" +
                                             did_you_mean(key, names) +
                                             (per_axis && parse_global_command(key)
                                                  ? " ('" + key + "' is a table command: [commands])"
                                                  : std::string{}));
      continue;
    }
    const std::string ctx = scope + " " + key;
    const auto* ct = v.as_table();
    if (!ct) {
      rep_.error(ref(v.source(), file_), ctx + " must be a table ({ writes = [...], go = \"...\" })");
      continue;
    }
    Section s(rep_, file_, ct, ctx);
    Command c;
    c.kind = *kind;
    c.where = s.where();
    bool ok = true;
    auto names = [&](std::string_view list_key, std::vector<int>& out, bool controls) {
      if (auto l = string_list(s, list_key)) {
        for (const auto& n : l->v) {
          const int i = controls ? control_ref(s, list_key, n, per_axis)
                                 : register_ref(s, list_key, n, per_axis);
          if (i < 0) {
            ok = false;
            continue;
          }
          if (!controls) {
            const auto& r = map_->registers[static_cast<std::size_t>(i)];
            if (!is_writable_area(r.area) || r.access != Access::read_write) {
              rep_.error(n.where, ctx + ": '" + r.name + "' cannot be written (" +
                                      std::string(to_string(r.area)) +
                                      (r.access == Access::read ? ", access = \"read\"" : "") + ")");
              ok = false;
              continue;
            }
          }
          if ((!controls && std::find(c.writes.begin(), c.writes.end(), i) != c.writes.end()) ||
              std::find(out.begin(), out.end(), i) != out.end()) {
            rep_.error(n.where, ctx + ": '" + n.v + "' is listed twice");
            ok = false;
            continue;
          }
          out.push_back(i);
        }
      }
    };
    names("writes", c.writes, false);
    names("optional", c.optional, false);
    names("release", c.release, true);
    if (auto go = s.string("go")) {
      c.go = control_ref(s, "go", *go, per_axis);
      if (c.go < 0) ok = false;
    }
    if (c.kind == CommandKind::limits) {
      if (auto pl = s.string("position_limits")) {
        c.position_limits = control_ref(s, "position_limits", *pl, per_axis);
        if (c.position_limits < 0) ok = false;
      }
    }
    s.finish();
    if (map_->command(c.kind)) {
      rep_.error(c.where, ctx + " is described twice");
      ok = false;
    }
    if (ok) map_->commands.push_back(std::move(c));
  }
}

void TableLoader::confirm() {
  const toml::node* n = root_.get("confirm");
  if (!n) return;
  const auto* t = n->as_table();
  if (!t) {
    rep_.error(ref(n->source(), file_), "'confirm' must be a table");
    return;
  }
  Section s(rep_, file_, t, "[confirm]");
  auto& c = map_->confirm;
  c.where = s.where();
  if (auto counter = s.string("counter")) c.counter = register_ref(s, "counter", *counter, true);
  if (auto r = int_in(s, "reads", 1, 100)) c.reads = static_cast<int>(r->v);
  if (auto w = number_in(s, "window", 0.0, 1e6, false, true)) c.window = w->v;
  if (auto v = number_in(s, "rate_tolerance_dps", 0.0, 1e6, false, true)) c.rate_tolerance_dps = v->v;
  if (auto v = number_in(s, "position_tolerance_deg", 0.0, 360.0, false, true))
    c.position_tolerance_deg = v->v;
  s.finish();
}

void TableLoader::limits() {
  const toml::node* n = root_.get("limits");
  if (!n) return;
  const auto* t = n->as_table();
  if (!t) {
    rep_.error(ref(n->source(), file_), "'limits' must be a table");
    return;
  }
  Section s(rep_, file_, t, "[limits]");
  const auto axes = static_cast<std::size_t>(map_->axes);
  // One value for every axis, or an array with one per axis.
  auto per_axis = [&](std::string_view key, auto&& one) {
    const toml::node* v = s.node(key);
    if (!v) return;
    const std::string what = "[limits] '" + std::string(key) + "'";
    if (const auto* a = v->as_array(); a && !(key == "position_deg" && a->size() == 2 &&
                                                a->get(0)->is_number())) {
      if (a->size() != axes) {
        rep_.error(ref(v->source(), file_), what + " lists " + std::to_string(a->size()) +
                                                " values for " + std::to_string(axes) + " axes");
        return;
      }
      for (std::size_t i = 0; i < axes; ++i) one(*a->get(i), i, what);
    } else {
      for (std::size_t i = 0; i < axes; ++i) one(*v, i, what);
    }
  };
  per_axis("rate_dps", [&](const toml::node& v, std::size_t i, const std::string& what) {
    const auto x = toml_reader::as_number(rep_, file_, v, what);
    if (x && *x > 0) map_->capabilities[i].rate_max_dps = *x;
    else if (x) rep_.error(ref(v.source(), file_), what + " must be above 0");
  });
  per_axis("accel_dps2", [&](const toml::node& v, std::size_t i, const std::string& what) {
    const auto x = toml_reader::as_number(rep_, file_, v, what);
    if (x && *x > 0) map_->capabilities[i].accel_max_dps2 = *x;
    else if (x) rep_.error(ref(v.source(), file_), what + " must be above 0");
  });
  per_axis("position_deg", [&](const toml::node& v, std::size_t i, const std::string& what) {
    if (const auto* str = v.as_string()) {
      if (str->get() != "continuous")
        rep_.error(ref(v.source(), file_), what + " must be \"continuous\" or [low, high]");
      return;
    }
    const auto* a = v.as_array();
    if (!a || a->size() != 2) {
      rep_.error(ref(v.source(), file_), what + " must be \"continuous\" or [low, high]");
      return;
    }
    const auto lo = toml_reader::as_number(rep_, file_, *a->get(0), what + " low");
    const auto hi = toml_reader::as_number(rep_, file_, *a->get(1), what + " high");
    if (!lo || !hi) return;
    if (!(*lo < *hi)) {
      rep_.error(ref(v.source(), file_), what + " must have low < high");
      return;
    }
    map_->capabilities[i].position_deg = std::make_pair(*lo, *hi);
  });
  s.finish();
}

std::string TableLoader::span_text(const Register& r, int axis) const {
  const auto a = map_->address(r, axis == 0 ? 1 : axis);
  std::string s = std::string(to_string(r.area)) + " " + hex(a);
  if (r.words() > 1) s += ".." + hex(a + r.words() - 1u);
  if (r.per_axis) s += " on axis " + std::to_string(axis == 0 ? 1 : axis);
  return s;
}

void TableLoader::check_overlaps() {
  if (!have_bases_) {
    for (const auto& r : map_->registers)
      if (r.per_axis) {
        rep_.error(r.where, "axis register '" + r.name +
                                "': [axis] base is needed to place per-axis registers");
        return;
      }
  }
  // Every word of every register on every axis, by area and absolute address.
  struct Owner {
    int reg;
    int axis;
  };
  std::array<std::map<std::uint32_t, Owner>, kAreaCount> used;
  std::set<std::pair<int, int>> reported;
  for (std::size_t i = 0; i < map_->registers.size(); ++i) {
    const auto& r = map_->registers[i];
    for (int axis = r.per_axis ? 1 : 0; axis <= (r.per_axis ? map_->axes : 0); ++axis) {
      const std::uint32_t first = map_->address(r, axis == 0 ? 1 : axis);
      if (first + r.words() - 1 > 0xFFFFu) {
        rep_.error(r.where, "register '" + r.name + "' runs past address 0xFFFF" +
                                (r.per_axis ? " on axis " + std::to_string(axis) : std::string{}));
        break;
      }
      for (std::uint32_t a = first; a < first + r.words(); ++a) {
        auto& slot = used[static_cast<std::size_t>(r.area)];
        const auto [it, fresh] = slot.emplace(a, Owner{static_cast<int>(i), axis});
        if (fresh) continue;
        // By value: std::minmax returns references, one to the temporary int of i.
        const int self = static_cast<int>(i);
        const std::pair<int, int> key{std::min(it->second.reg, self), std::max(it->second.reg, self)};
        if (!reported.insert(key).second) continue;
        const auto& other = map_->registers[static_cast<std::size_t>(it->second.reg)];
        rep_.error(r.where, "register '" + r.name + "' (" + span_text(r, axis) +
                                ") overlaps register '" + other.name + "' (" +
                                span_text(other, it->second.axis) + ", line " +
                                std::to_string(other.where.line) + ")");
      }
    }
  }
}

void TableLoader::check_blocks() {
  for (const auto& b : map_->blocks) {
    const std::string ctx = std::string(b.per_axis ? "axis block '" : "block '") + b.name + "'";
    bool any = false;
    for (int axis = b.per_axis ? 1 : 0; axis <= (b.per_axis ? map_->axes : 0); ++axis) {
      const std::uint32_t lo = map_->address(b, axis == 0 ? 1 : axis);
      const std::uint32_t hi = lo + b.count - 1u;
      if (hi > 0xFFFFu) {
        rep_.error(b.where, ctx + " runs past address 0xFFFF");
        break;
      }
      for (const auto& r : map_->registers) {
        if (r.area != b.area) continue;
        for (int ra = r.per_axis ? 1 : 0; ra <= (r.per_axis ? map_->axes : 0); ++ra) {
          const std::uint32_t rlo = map_->address(r, ra == 0 ? 1 : ra);
          const std::uint32_t rhi = rlo + r.words() - 1u;
          if (rhi < lo || rlo > hi) continue;
          if (rlo < lo || rhi > hi) {
            if (axis <= 1)
              rep_.error(b.where, ctx + " (" + std::string(to_string(b.area)) + " " + hex(lo) +
                                      ".." + hex(hi) + ") cuts register '" + r.name + "' (" +
                                      span_text(r, ra) + "): a value is read whole or not at all");
            continue;
          }
          any = true;
        }
      }
    }
    if (!any) rep_.warning(b.where, ctx + " covers no register of the map");
  }
  // Registers fogrig reads but no block reads.
  auto in_a_block = [&](const Register& r) {
    for (const auto& b : map_->blocks) {
      if (b.area != r.area || b.per_axis != r.per_axis) continue;
      if (r.address >= b.address && r.address + r.words() <= b.address + b.count) return true;
    }
    return false;
  };
  for (const auto& r : map_->registers) {
    // Input registers and discrete inputs exist only to be read.
    if ((r.area == Area::input || r.area == Area::discrete) && !in_a_block(r))
      rep_.warning(r.where, "register '" + r.name + "' is in no block: it is never read");
  }
  for (const auto& f : map_->flags) {
    const auto& r = map_->registers[static_cast<std::size_t>(f.at.reg)];
    if (!in_a_block(r))
      rep_.warning(f.where, "flag '" + f.name + "' (" + r.name + ") is in no block: it is never read");
  }
  if (map_->confirm.counter >= 0) {
    const auto& r = map_->registers[static_cast<std::size_t>(map_->confirm.counter)];
    bool polled = false;
    for (const auto& b : map_->blocks)
      if (b.when == Block::When::poll && b.area == r.area && b.per_axis &&
          r.address >= b.address && r.address + r.words() <= b.address + b.count)
        polled = true;
    if (!polled)
      rep_.error(map_->confirm.where, "[confirm] counter '" + r.name +
                                          "' must be in a block read with every poll");
    if (!is_integer(r.type) || r.type == ValueType::bit)
      rep_.error(map_->confirm.where,
                 "[confirm] counter '" + r.name + "' must be an integer register");
  }
}

void TableLoader::check_roles() {
  std::array<int, kRoleCount> seen;
  seen.fill(-1);
  for (std::size_t i = 0; i < map_->registers.size(); ++i) {
    const auto& r = map_->registers[i];
    if (!r.role) continue;
    auto& s = seen[static_cast<std::size_t>(*r.role)];
    if (s >= 0) {
      rep_.error(r.where, "register '" + r.name + "': role '" + std::string(to_string(*r.role)) +
                              "' is already register '" +
                              map_->registers[static_cast<std::size_t>(s)].name + "'");
      continue;
    }
    s = static_cast<int>(i);
  }
  map_->faults.reg = map_->role_register(Role::fault_code);
  map_->refusals.reg = map_->role_register(Role::refusal_code);
  map_->faults.flag = map_->role_flag(FlagRole::fault, true);
  map_->refusals.flag = map_->role_flag(FlagRole::rejected, true);
  if (!map_->faults.codes.empty() && map_->faults.reg < 0)
    rep_.error(map_->faults.codes.front().where,
               "fault codes need a register with role 'fault_code' in [axis.registers]");
  if (!map_->refusals.codes.empty() && map_->refusals.reg < 0)
    rep_.error(map_->refusals.codes.front().where,
               "refusal codes need a register with role 'refusal_code' in [axis.registers]");
  const int mode = map_->role_register(Role::mode);
  const int actual = map_->role_register(Role::mode_actual);
  if ((mode >= 0 || actual >= 0) && map_->modes.empty())
    rep_.error(map_->registers[static_cast<std::size_t>(mode >= 0 ? mode : actual)].where,
               "a mode register needs its codes in [axis.modes]");
  if (!map_->modes.empty() && mode < 0 && actual < 0)
    rep_.error(map_->modes.front().where,
               "[axis.modes] needs a register with role 'mode' or 'mode_actual'");
  for (const int reg : {mode, actual}) {
    if (reg < 0) continue;
    const auto& r = map_->registers[static_cast<std::size_t>(reg)];
    for (const auto& c : map_->modes)
      if (static_cast<double>(c.value) < min_value(r.type) ||
          static_cast<double>(c.value) > max_value(r.type))
        rep_.error(c.where, "mode '" + c.name + "': code " + std::to_string(c.value) +
                                " does not fit " + r.name + " (" + std::string(to_string(r.type)) + ")");
  }
}

void TableLoader::check_commands() {
  const int mode_reg = map_->role_register(Role::mode);
  for (const auto& c : map_->commands) {
    const std::string ctx = std::string(is_axis_command(c.kind) ? "[axis.commands] " : "[commands] ") +
                            std::string(c.kind == CommandKind::system_fault_reset ? "fault_reset"
                                                                                   : to_string(c.kind));
    auto writes_role = [&](Role r) {
      const int reg = map_->role_register(r);
      return reg >= 0 && (std::find(c.writes.begin(), c.writes.end(), reg) != c.writes.end() ||
                          std::find(c.optional.begin(), c.optional.end(), reg) != c.optional.end());
    };
    auto need = [&](Role r) {
      if (!writes_role(r))
        rep_.error(c.where, ctx + " must write the register with role '" +
                                std::string(to_string(r)) + "'" +
                                (map_->role_register(r) < 0 ? " (the map has none)" : std::string{}));
    };
    auto need_go = [&](bool level) {
      if (c.go < 0) {
        rep_.error(c.where, ctx + ": missing required key 'go' (the control that gives it)");
        return;
      }
      const auto& g = map_->controls[static_cast<std::size_t>(c.go)];
      if (level && g.edge)
        rep_.error(c.where, ctx + ": 'go' = \"" + g.name + "\" must be a level control (it is kept on)");
    };
    // The driver pulses these (raised, read back, lowered) and sends nothing else for them: a
    // level e-stop would be latched and released at once, and writes would never be sent.
    auto need_edge_go = [&](bool writes_allowed) {
      need_go(false);
      if (c.go >= 0 && !map_->controls[static_cast<std::size_t>(c.go)].edge)
        rep_.error(c.where, ctx + ": 'go' = \"" + map_->controls[static_cast<std::size_t>(c.go)].name +
                                "\" must be an edge control (it is pulsed)");
      if (!writes_allowed && (!c.writes.empty() || !c.optional.empty()))
        rep_.error(c.where, ctx + " takes no 'writes' (only its 'go' is sent)");
    };
    switch (c.kind) {
      case CommandKind::rate: need(Role::demand_rate); break;
      case CommandKind::position:
      case CommandKind::relative_position: need(Role::demand_position); break;
      case CommandKind::sine:
        need(Role::sine_amplitude);
        need(Role::sine_frequency);
        break;
      case CommandKind::enable:
      case CommandKind::remote: need_go(true); break;
      case CommandKind::fault_reset:
      case CommandKind::system_fault_reset:
      case CommandKind::estop: need_edge_go(false); break;
      case CommandKind::stop_all: need_edge_go(true); break;
      case CommandKind::stop:
        if (c.go < 0 && c.writes.empty() && c.release.empty())
          rep_.error(c.where, ctx + " does nothing: give 'go', 'writes' or 'release'");
        break;
      case CommandKind::limits:
        if (!writes_role(Role::limit_rate) && !writes_role(Role::limit_accel) &&
            !writes_role(Role::limit_position_high) && c.position_limits < 0)
          rep_.error(c.where, ctx + " writes no limit register (roles limit_rate, limit_accel, "
                                    "limit_position_high, limit_position_low)");
        if (c.position_limits >= 0) {
          const auto& pl = map_->controls[static_cast<std::size_t>(c.position_limits)];
          if (pl.at.bit >= 0 && std::find(c.writes.begin(), c.writes.end(), pl.at.reg) == c.writes.end())
            rep_.error(c.where, ctx + ": 'position_limits' = \"" + pl.name + "\" is a bit of " +
                                    map_->registers[static_cast<std::size_t>(pl.at.reg)].name +
                                    ", which the command must write");
        }
        break;
      case CommandKind::tolerances:
        if (!writes_role(Role::at_rate_tolerance) && !writes_role(Role::in_position_tolerance) &&
            !writes_role(Role::settle_time))
          rep_.error(c.where, ctx + " writes no tolerance register (roles at_rate_tolerance, "
                                    "in_position_tolerance, settle_time)");
        break;
      case CommandKind::watchdog:
        need(Role::watchdog);
        // The driver keeps the watchdog alive with heartbeats: without them it trips.
        if (map_->command(CommandKind::heartbeat) == nullptr)
          rep_.error(c.where, ctx + " needs a [commands] heartbeat (the watchdog is kept alive by it)");
        break;
      case CommandKind::heartbeat: need(Role::heartbeat); break;
      case CommandKind::home:
      case CommandKind::profile: break;
    }
    // The mode register gets the command's mode code.
    const auto mode = mode_of(c.kind);
    if (mode_reg >= 0 && std::find(c.writes.begin(), c.writes.end(), mode_reg) != c.writes.end()) {
      if (!mode)
        rep_.error(c.where, ctx + " writes the mode register but sets no mode");
      else if (!map_->mode_code(*mode))
        rep_.error(c.where, ctx + " writes the mode register, but [axis.modes] has no code for mode " +
                                std::string(to_string(*mode)));
    }
    // Contiguous runs of one area are one request each: within the Modbus write limits.
    std::vector<int> all = c.writes;
    all.insert(all.end(), c.optional.begin(), c.optional.end());
    std::sort(all.begin(), all.end(), [&](int a, int b) {
      const auto& ra = map_->registers[static_cast<std::size_t>(a)];
      const auto& rb = map_->registers[static_cast<std::size_t>(b)];
      return std::pair(ra.area, map_->address(ra, 1)) < std::pair(rb.area, map_->address(rb, 1));
    });
    std::size_t run = 0;
    for (std::size_t i = 0; i < all.size(); ++i) {
      const auto& r = map_->registers[static_cast<std::size_t>(all[i])];
      if (i > 0) {
        const auto& p = map_->registers[static_cast<std::size_t>(all[i - 1])];
        const bool next = p.area == r.area && map_->address(p, 1) + p.words() == map_->address(r, 1);
        run = next ? run + r.words() : r.words();
      } else {
        run = r.words();
      }
      const std::size_t max = is_bit_area(r.area) ? kMaxWriteBits : kMaxWriteRegisters;
      if (run > max) {
        rep_.error(c.where, ctx + " writes " + std::to_string(run) + " contiguous " +
                                (is_bit_area(r.area) ? "coils" : "registers") +
                                " in one request; Modbus takes at most " + std::to_string(max));
        break;
      }
    }
  }
  if (!map_->command(CommandKind::stop))
    rep_.error(map_->where, "a table map must say how to stop an axis: [axis.commands] stop");
  bool motion = false;
  for (const auto k : {CommandKind::rate, CommandKind::position, CommandKind::relative_position,
                       CommandKind::sine, CommandKind::home, CommandKind::profile})
    motion = motion || map_->command(k) != nullptr;
  if (!motion)
    rep_.error(map_->where, "a table map must describe at least one motion command "
                            "([axis.commands] rate, position, ...)");
}

void TableLoader::capabilities() {
  std::vector<Mode> modes;
  for (const auto& c : map_->commands)
    if (const auto m = mode_of(c.kind)) modes.push_back(*m);
  std::sort(modes.begin(), modes.end());
  for (auto& cap : map_->capabilities) cap.modes = modes;
}

}  // namespace

std::shared_ptr<TableMap> load_table_map(Reporter& rep, const std::string& file,
                                         const toml::table& root) {
  return TableLoader(rep, file, root).run();
}

}  // namespace fogrig::devices::detail
