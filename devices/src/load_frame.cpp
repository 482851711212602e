// Loader of gyro frame formats (docs/devices.md, "Gyro frames"): fills a FrameFormat from the
// TOML tree and checks it as a whole (fields inside the frame and apart, the checksum's
// coverage, settings, commands, the link budget).
#include <algorithm>
#include <bit>
#include <cmath>
#include <functional>

#include "load_common.hpp"
#include "loaders.hpp"

namespace fogrig::devices::detail {
namespace {

class FrameLoader {
 public:
  FrameLoader(Reporter& rep, const std::string& file, const toml::table& root)
      : rep_(rep), file_(file), root_(root) {}
  std::shared_ptr<FrameFormat> run();

 private:
  void settings(const toml::table* t);
  void frame(const toml::table* t);
  std::optional<Checksum> checksum(const toml::table* t, const std::string& ctx,
                                   std::size_t length, Endian dflt);
  bool field(Section& s, Field& f, const std::string& name, bool allow_float);
  std::optional<Converted> conversion(Section& s, const std::string& ctx,
                                      std::function<bool(const Unit&)> unit_ok,
                                      const std::string& unit_need, const Unit* default_unit);
  void channels(const toml::array* a, const SourceRef& at);
  void status(const toml::table* t);
  void sequence(const toml::table* t);
  void temperature(const toml::table* t);
  void device_time(const toml::table* t);
  void rate(const toml::table* t);
  void link(const toml::table* t);
  void commands(const toml::table* t);
  void check_layout();

  Reporter& rep_;
  const std::string& file_;
  const toml::table& root_;
  std::shared_ptr<FrameFormat> fmt_ = std::make_shared<FrameFormat>();
  bool have_frame_ = false;
};

std::shared_ptr<FrameFormat> FrameLoader::run() {
  Section top(rep_, file_, &root_, "frame format");
  if (const toml::table* d = top.table("device", true)) {
    Section dev(rep_, file_, d, "[device]");
    (void)dev.choice("kind", {"modbus-table", "gyro-frame"}, true);
    if (auto n = dev.string("name", true)) fmt_->name = n->v;
    if (auto s = dev.string("summary", true)) fmt_->summary = s->v;
    fmt_->where = dev.where();
    dev.finish();
  }
  link(top.table("link"));
  settings(top.table("settings"));
  frame(top.table("frame", true));
  channels(top.array("channels", true), top.where());
  status(top.table("status"));
  sequence(top.table("sequence"));
  temperature(top.table("temperature"));
  device_time(top.table("time"));
  rate(top.table("rate"));
  commands(top.table("commands"));
  top.finish();
  if (error_count(rep_.diagnostics()) != 0) return nullptr;
  check_layout();
  return fmt_;
}

void FrameLoader::link(const toml::table* t) {
  if (!t) return;
  Section s(rep_, file_, t, "[link]");
  if (auto b = int_in(s, "baud", 300, 20'000'000)) fmt_->link.baud = static_cast<unsigned>(b->v);
  if (auto b = int_in(s, "bits_per_byte", 7, 12)) fmt_->link.bits_per_byte = static_cast<unsigned>(b->v);
  s.finish();
}

void FrameLoader::settings(const toml::table* t) {
  if (!t) return;
  for (auto&& [k, v] : *t) {
    Setting st;
    st.name = std::string(k.str());
    st.where = ref(k.source(), file_);
    const std::string ctx = "setting '" + st.name + "'";
    const auto* tt = v.as_table();
    if (!tt) {
      rep_.error(ref(v.source(), file_), ctx + " must be a table ({ values = [...], default = ... })");
      continue;
    }
    Section s(rep_, file_, tt, ctx);
    bool ok = true;
    if (auto vals = string_list(s, "values", true)) {
      for (const auto& val : vals->v) {
        if (std::find(st.values.begin(), st.values.end(), val.v) != st.values.end()) {
          rep_.error(val.where, ctx + ": value '" + val.v + "' is listed twice");
          ok = false;
        }
        st.values.push_back(val.v);
      }
      if (st.values.empty()) {
        rep_.error(vals->where, ctx + ": 'values' must list at least one value");
        ok = false;
      }
    } else {
      ok = false;
    }
    if (auto d = s.string("default")) {
      const int i = st.find(d->v);
      if (i < 0 && ok) {
        rep_.error(d->where, ctx + ": default '" + d->v + "' is not one of its values" +
                                 did_you_mean(d->v, st.values));
        ok = false;
      }
      st.default_index = i < 0 ? 0 : static_cast<std::size_t>(i);
    }
    if (auto c = s.string("command")) st.command = c->v;
    s.finish();
    if (ok) fmt_->settings.push_back(std::move(st));
  }
}

std::optional<Checksum> FrameLoader::checksum(const toml::table* t, const std::string& ctx,
                                              std::size_t length, Endian dflt) {
  Section s(rep_, file_, t, ctx);
  Checksum c;
  c.where = s.where();
  c.endian = dflt;
  bool ok = true;
  std::vector<std::string> kinds;
  for (std::size_t i = 0; i < 5; ++i) kinds.emplace_back(to_string(static_cast<ChecksumKind>(i)));
  if (auto k = s.choice("type", kinds, true))
    c.kind = *parse_checksum_kind(k->v);
  else
    ok = false;
  const auto size = checksum_size(c.kind);
  if (auto at = int_in(s, "at", 0, static_cast<std::int64_t>(kMaxFrameLength), true)) {
    c.at = static_cast<std::size_t>(at->v);
    if (ok && length > 0 && c.at + size > length) {
      rep_.error(at->where, ctx + ": a " + std::to_string(size) + "-byte checksum at " +
                                std::to_string(c.at) + " runs past the " + std::to_string(length) +
                                "-byte frame");
      ok = false;
    }
  } else {
    ok = false;
  }
  if (const toml::array* cov = s.array("covers", true)) {
    const auto lo = cov->size() == 2 ? cov->get(0)->as_integer() : nullptr;
    const auto hi = cov->size() == 2 ? cov->get(1)->as_integer() : nullptr;
    if (!lo || !hi || lo->get() < 0 || hi->get() < lo->get() ||
        (length > 0 && static_cast<std::size_t>(hi->get()) >= length)) {
      rep_.error(s.where_of(*cov), ctx + ": 'covers' must be [first, last], byte offsets in the " +
                                       std::to_string(length) + "-byte frame, first <= last");
      ok = false;
    } else {
      c.first = static_cast<std::size_t>(lo->get());
      c.last = static_cast<std::size_t>(hi->get());
      if (ok && c.at <= c.last && c.at + size - 1 >= c.first) {
        rep_.error(s.where_of(*cov), ctx + ": the checksum (bytes " + std::to_string(c.at) + ".." +
                                         std::to_string(c.at + size - 1) +
                                         ") cannot cover itself");
        ok = false;
      }
    }
  } else {
    ok = false;
  }
  if (auto e = s.choice("byte_order", {"big", "little"})) c.endian = *parse_endian(e->v);
  s.finish();
  if (!ok) return std::nullopt;
  return c;
}

void FrameLoader::frame(const toml::table* t) {
  if (!t) return;
  Section s(rep_, file_, t, "[frame]");
  bool ok = true;
  if (auto sync = byte_list(s, "sync", 16, true))
    fmt_->sync = sync->v;
  else
    ok = false;
  if (auto len = int_in(s, "length", 2, static_cast<std::int64_t>(kMaxFrameLength), true)) {
    fmt_->length = static_cast<std::size_t>(len->v);
    if (!fmt_->sync.empty() && fmt_->length <= fmt_->sync.size()) {
      rep_.error(len->where, "[frame]: 'length' " + std::to_string(fmt_->length) +
                                 " leaves no room after the " + std::to_string(fmt_->sync.size()) +
                                 " sync bytes");
      ok = false;
    }
  } else {
    ok = false;
  }
  if (auto e = s.choice("byte_order", {"big", "little"})) fmt_->byte_order = *parse_endian(e->v);
  if (auto n = int_in(s, "suspect_after_config", 0, 1000))
    fmt_->suspect_after_config = static_cast<unsigned>(n->v);
  if (const toml::table* c = s.table("checksum", true)) {
    if (auto cs = checksum(c, "[frame.checksum]", fmt_->length, fmt_->byte_order))
      fmt_->checksum = *cs;
    else
      ok = false;
  } else {
    ok = false;
  }
  s.finish();
  have_frame_ = ok;
}

bool FrameLoader::field(Section& s, Field& f, const std::string& name, bool allow_float) {
  f.name = name;
  f.where = s.where();
  f.endian = fmt_->byte_order;
  bool ok = true;
  if (auto o = int_in(s, "offset", 0, static_cast<std::int64_t>(kMaxFrameLength), true))
    f.offset = static_cast<std::size_t>(o->v);
  else
    ok = false;
  const std::vector<std::string> types =
      allow_float ? std::vector<std::string>{"u8", "i8", "u16", "i16", "u32", "i32", "u64", "i64",
                                             "f32", "f64"}
                  : std::vector<std::string>{"u8", "i8", "u16", "i16", "u32", "i32", "u64", "i64"};
  if (auto ty = s.choice("type", types, true))
    f.type = *parse_value_type(ty->v);
  else
    ok = false;
  if (auto e = s.choice("byte_order", {"big", "little"})) f.endian = *parse_endian(e->v);
  if (auto m = s.integer("mask")) {
    const std::size_t bits = 8 * byte_size(f.type);
    const auto mask = static_cast<std::uint64_t>(m->v);
    if (is_float(f.type)) {
      rep_.error(m->where, s.context() + ": 'mask' applies to integer fields only");
      ok = false;
    } else if (m->v <= 0 || (bits < 64 && (mask >> bits) != 0)) {
      rep_.error(m->where, s.context() + ": 'mask' " + hex(mask) + " must be a non-zero mask of the " +
                               std::to_string(bits) + "-bit field");
      ok = false;
    } else {
      f.mask = mask;
    }
  }
  if (ok && fmt_->length > 0 && f.offset + byte_size(f.type) > fmt_->length) {
    rep_.error(s.where(), s.context() + ": " + std::string(to_string(f.type)) + " at offset " +
                              std::to_string(f.offset) + " runs past the " +
                              std::to_string(fmt_->length) + "-byte frame");
    ok = false;
  }
  return ok;
}

std::optional<Converted> FrameLoader::conversion(Section& s, const std::string& ctx,
                                                 std::function<bool(const Unit&)> unit_ok,
                                                 const std::string& unit_need,
                                                 const Unit* default_unit) {
  // Each of scale, add and unit is a value, or { setting = "NAME", VALUE = ..., ... } with one
  // entry per value of that setting.
  int setting = -1;
  bool ok = true;
  struct Part {
    const toml::node* fixed = nullptr;
    std::vector<const toml::node*> by_value;
  };
  auto part = [&](std::string_view key) -> Part {
    Part p;
    const toml::node* n = s.node(key);
    if (!n) return p;
    const auto* t = n->as_table();
    if (!t) {
      p.fixed = n;
      return p;
    }
    const std::string what = ctx + ": '" + std::string(key) + "'";
    Section d(rep_, file_, t, what);
    auto name = d.string("setting", true);
    if (!name) {
      ok = false;
      return p;
    }
    const int i = fmt_->find_setting(name->v);
    if (i < 0) {
      std::vector<std::string> names;
      for (const auto& st : fmt_->settings) names.push_back(st.name);
      rep_.error(name->where, what + ": no setting '" + name->v + "'" + did_you_mean(name->v, names) +
                                  " ([settings])");
      ok = false;
      return p;
    }
    if (setting >= 0 && setting != i) {
      rep_.error(name->where, what + ": scale, add and unit of one field may depend on one "
                                     "setting only");
      ok = false;
      return p;
    }
    setting = i;
    for (const auto& v : fmt_->settings[static_cast<std::size_t>(i)].values) {
      const toml::node* e = d.node(v);
      if (!e) {
        rep_.error(d.where(), what + ": missing the value for " + name->v + " = \"" + v + "\"");
        ok = false;
      }
      p.by_value.push_back(e);
    }
    d.finish();
    return p;
  };
  const Part scale = part("scale");
  const Part add = part("add");
  const Part unit = part("unit");
  if (!ok) return std::nullopt;
  const std::size_t n =
      setting < 0 ? 1 : fmt_->settings[static_cast<std::size_t>(setting)].values.size();
  Converted out;
  out.setting = setting;
  for (std::size_t i = 0; i < n; ++i) {
    auto pick = [&](const Part& p) { return p.by_value.empty() ? p.fixed : p.by_value[i]; };
    double sc = 1.0, ad = 0.0;
    const Unit* u = default_unit;
    if (const toml::node* x = pick(scale)) {
      const auto v = toml_reader::as_number(rep_, file_, *x, ctx + ": 'scale'");
      if (!v || *v == 0.0) {
        if (v) rep_.error(ref(x->source(), file_), ctx + ": 'scale' must not be 0");
        ok = false;
      } else {
        sc = *v;
      }
    }
    if (const toml::node* x = pick(add)) {
      const auto v = toml_reader::as_number(rep_, file_, *x, ctx + ": 'add'");
      if (!v) ok = false;
      else ad = *v;
    }
    if (const toml::node* x = pick(unit)) {
      if (const auto* str = x->as_string()) {
        u = unit_named(rep_, ref(x->source(), file_), ctx, str->get());
        if (!u) ok = false;
      } else {
        rep_.error(ref(x->source(), file_), ctx + ": 'unit' must be a string");
        ok = false;
      }
    }
    if (ok && (u == nullptr || !unit_ok(*u))) {
      rep_.error(pick(unit) ? ref(pick(unit)->source(), file_) : s.where(),
                 ctx + ": needs " + unit_need +
                     (u == nullptr ? std::string(" (no unit given)")
                                   : ", not '" + std::string(u->name) + "'"));
      ok = false;
    }
    if (ok) out.by_value.push_back(Conversion{Scale::from(sc, ad), u});
  }
  if (!ok) return std::nullopt;
  return out;
}

void FrameLoader::channels(const toml::array* a, const SourceRef& at) {
  if (!a) return;
  if (a->empty() || a->size() > kMaxChannels) {
    rep_.error(ref(a->source(), file_), "[[channels]]: a frame has 1 to 3 rate channels, not " +
                                            std::to_string(a->size()));
    (void)at;
    return;
  }
  for (const toml::node& el : *a) {
    const auto* t = el.as_table();
    if (!t) {
      rep_.error(ref(el.source(), file_), "[[channels]]: every channel must be a table");
      continue;
    }
    Section s(rep_, file_, t, "[[channels]]");
    auto name = s.string("name", true);
    if (!name) continue;
    Section c(rep_, file_, t, "channel '" + name->v + "'");
    c.allow("name");
    if (fmt_->find_channel(name->v) >= 0) {
      rep_.error(name->where, "channel '" + name->v + "' is described twice");
      continue;
    }
    Channel ch;
    bool ok = field(c, ch.field, name->v, true);
    const auto conv = conversion(
        c, "channel '" + name->v + "'",
        [](const Unit& u) { return u.dimension == Dimension::rate || u.dimension == Dimension::angle; },
        "a rate unit (" + units_of(Dimension::rate) + ") or, for an angle increment per sample, "
        "an angle unit (" + units_of(Dimension::angle) + ")",
        nullptr);
    if (!conv) ok = false;
    else ch.conv = *conv;
    c.finish();
    if (ok) fmt_->channels.push_back(std::move(ch));
  }
}

void FrameLoader::status(const toml::table* t) {
  if (!t) return;
  Section s(rep_, file_, t, "[status]");
  Field f;
  bool ok = field(s, f, "status", false);
  if (ok) fmt_->status = f;
  const std::size_t width = f.mask ? static_cast<std::size_t>(std::popcount(f.mask))
                                   : 8 * byte_size(f.type);
  if (const toml::table* bits = s.table("bits")) {
    for (auto&& [k, v] : *bits) {
      StatusBit b;
      b.name = std::string(k.str());
      b.where = ref(k.source(), file_);
      const std::string ctx = "status bit '" + b.name + "'";
      const auto* bt = v.as_table();
      if (!bt) {
        rep_.error(ref(v.source(), file_), ctx + " must be a table ({ bit = N, good = \"set\" })");
        continue;
      }
      Section bs(rep_, file_, bt, ctx);
      bool bok = true;
      if (auto bit = int_in(bs, "bit", 0, 63, true)) {
        if (ok && static_cast<std::size_t>(bit->v) >= width) {
          rep_.error(bit->where, ctx + ": bit " + std::to_string(bit->v) + " is outside the " +
                                     std::to_string(width) + "-bit status field");
          bok = false;
        }
        b.bit = static_cast<unsigned>(bit->v);
      } else {
        bok = false;
      }
      if (auto g = bs.choice("good", {"set", "clear"}))
        b.rule = g->v == "set" ? StatusBit::Rule::ok_when_set : StatusBit::Rule::ok_when_clear;
      if (auto ch = bs.string("channel")) {
        b.channel = fmt_->find_channel(ch->v);
        if (b.channel < 0) {
          std::vector<std::string> names;
          for (const auto& c : fmt_->channels) names.push_back(c.field.name);
          rep_.error(ch->where, ctx + ": no channel '" + ch->v + "'" + did_you_mean(ch->v, names));
          bok = false;
        }
      }
      bs.finish();
      if (bok) fmt_->status_bits.push_back(std::move(b));
    }
    std::stable_sort(fmt_->status_bits.begin(), fmt_->status_bits.end(),
                     [](const StatusBit& a, const StatusBit& b) { return a.bit < b.bit; });
  }
  s.finish();
}

void FrameLoader::sequence(const toml::table* t) {
  if (!t) return;
  Section s(rep_, file_, t, "[sequence]");
  Sequence q;
  bool ok = field(s, q.field, "sequence", false);
  const unsigned bits = q.field.mask ? static_cast<unsigned>(std::popcount(q.field.mask))
                                     : static_cast<unsigned>(8 * byte_size(q.field.type));
  const double full = std::ldexp(1.0, static_cast<int>(bits));
  q.modulo = bits >= 64 ? 0 : (std::uint64_t{1} << bits);
  if (auto m = s.integer("modulo")) {
    if (m->v < 2 || static_cast<double>(m->v) > full) {
      rep_.error(m->where, "[sequence]: 'modulo' " + std::to_string(m->v) +
                               " must be 2 .. 2^" + std::to_string(bits) + " (the field's range)");
      ok = false;
    } else {
      q.modulo = static_cast<std::uint64_t>(m->v);
    }
  }
  if (ok && q.modulo == 0) {
    rep_.error(s.where(), "[sequence]: a 64-bit counter needs an explicit 'modulo'");
    ok = false;
  }
  s.finish();
  if (ok) fmt_->sequence = q;
}

void FrameLoader::temperature(const toml::table* t) {
  if (!t) return;
  Section s(rep_, file_, t, "[temperature]");
  Channel c;
  bool ok = field(s, c.field, "temperature", true);
  const auto conv = conversion(
      s, "[temperature]", [](const Unit& u) { return u.dimension == Dimension::temperature; },
      "a temperature unit (degC)", find_unit("degC"));
  if (!conv) ok = false;
  else c.conv = *conv;
  s.finish();
  if (ok) fmt_->temperature = c;
}

void FrameLoader::device_time(const toml::table* t) {
  if (!t) return;
  Section s(rep_, file_, t, "[time]");
  DeviceClock c;
  bool ok = field(s, c.field, "time", false);
  const auto conv = conversion(
      s, "[time]", [](const Unit& u) { return u.dimension == Dimension::time; },
      "a time unit (" + units_of(Dimension::time) + ")", nullptr);
  if (!conv) ok = false;
  else c.conv = *conv;
  const unsigned bits = c.field.mask ? static_cast<unsigned>(std::popcount(c.field.mask))
                                     : static_cast<unsigned>(8 * byte_size(c.field.type));
  c.modulo = bits >= 64 ? 0 : (std::uint64_t{1} << bits);
  if (auto m = s.integer("modulo")) {
    if (m->v < 2 || (bits < 63 && m->v > (std::int64_t{1} << bits))) {
      rep_.error(m->where, "[time]: 'modulo' must be 2 .. 2^" + std::to_string(bits));
      ok = false;
    } else {
      c.modulo = static_cast<std::uint64_t>(m->v);
    }
  }
  s.finish();
  if (ok) fmt_->time = c;
}

void FrameLoader::rate(const toml::table* t) {
  if (!t) {
    rep_.error(fmt_->where, "frame format: missing required table [rate] (default_hz, min_hz, max_hz)");
    return;
  }
  Section s(rep_, file_, t, "[rate]");
  auto& r = fmt_->rate;
  r.where = s.where();
  bool ok = true;
  if (auto v = number_in(s, "min_hz", 0.0, 1e6, false, true)) r.min_hz = v->v;
  if (auto v = number_in(s, "max_hz", 0.0, 1e6, false, true)) r.max_hz = v->v;
  if (r.min_hz > r.max_hz) {
    rep_.error(s.where(), "[rate]: min_hz must not be above max_hz");
    ok = false;
  }
  if (auto v = number_in(s, "default_hz", r.min_hz, r.max_hz, true)) r.default_hz = v->v;
  else ok = false;
  if (const toml::array* dev = s.array("device_hz")) {
    for (const toml::node& el : *dev) {
      const auto hz = toml_reader::as_number(rep_, file_, el, "[rate] 'device_hz'");
      if (!hz) continue;
      if (*hz < r.min_hz || *hz > r.max_hz)
        rep_.error(ref(el.source(), file_), "[rate] 'device_hz': " + std::to_string(*hz) +
                                                " Hz is outside min_hz..max_hz");
      r.device_hz.push_back(*hz);
    }
  }
  if (auto c = s.string("command")) r.command = c->v;
  s.finish();
  if (ok && fmt_->length > 0 && fmt_->bits_per_s(r.default_hz) > fmt_->link.baud)
    rep_.warning(r.where, "[rate]: " + std::to_string(fmt_->length) + "-byte frames at " +
                              std::to_string(static_cast<long long>(r.default_hz)) +
                              " Hz need more than the " + std::to_string(fmt_->link.baud) +
                              " baud of [link]");
}

void FrameLoader::commands(const toml::table* t) {
  auto& fmt = *fmt_;
  if (!t) {
    for (const auto& st : fmt.settings)
      if (!st.command.empty())
        rep_.error(st.where, "setting '" + st.name + "' has a command, but there is no [commands]");
    if (!fmt.rate.command.empty())
      rep_.error(fmt.rate.where, "[rate] has a command, but there is no [commands]");
    return;
  }
  Section s(rep_, file_, t, "[commands]");
  TextCommands c;
  c.where = s.where();
  auto templ = [&](std::string_view key, std::string& out, std::vector<std::string_view> need) {
    if (auto v = s.string(key)) {
      for (const auto p : need)
        if (v->v.find(p) == std::string::npos)
          rep_.error(v->where, "[commands] '" + std::string(key) + "' = \"" + v->v +
                                   "\" must contain " + std::string(p));
      out = v->v;
    }
  };
  if (auto term = s.string("terminator")) {
    if (term->v.empty()) rep_.error(term->where, "[commands] 'terminator' must not be empty");
    c.terminator = term->v;
  }
  templ("set", c.set, {"{name}", "{value}"});
  templ("query", c.query, {"{name}"});
  templ("reply", c.reply, {"{name}", "{value}"});
  templ("error", c.error, {"{what}"});
  auto pair = [&](std::string_view key) -> std::optional<std::pair<std::string, std::string>> {
    auto l = string_list(s, key);
    if (!l) return std::nullopt;
    if (l->v.size() != 2) {
      rep_.error(l->where, "[commands] '" + std::string(key) + "' must be [NAME, VALUE] (sent as a set)");
      return std::nullopt;
    }
    return std::make_pair(l->v[0].v, l->v[1].v);
  };
  c.enter = pair("enter");
  c.leave = pair("leave");
  if (auto m = int_in(s, "max_line", 8, 4096)) c.max_line = static_cast<std::size_t>(m->v);
  if (auto ms = int_in(s, "timeout_ms", 1, 60000)) c.timeout = std::chrono::milliseconds(ms->v);
  if (const toml::table* bin = s.table("binary")) {
    for (auto&& [k, v] : *bin) {
      BinaryReply b;
      b.name = std::string(k.str());
      b.where = ref(k.source(), file_);
      const std::string ctx = "[commands.binary." + b.name + "]";
      const auto* bt = v.as_table();
      if (!bt) {
        rep_.error(ref(v.source(), file_), ctx + " must be a table ({ sync = [...], length = N })");
        continue;
      }
      Section bs(rep_, file_, bt, ctx);
      bool ok = true;
      if (auto sy = byte_list(bs, "sync", 16, true)) b.sync = sy->v;
      else ok = false;
      if (auto len = int_in(bs, "length", 1, static_cast<std::int64_t>(kMaxFrameLength), true)) {
        b.length = static_cast<std::size_t>(len->v);
        if (b.length <= b.sync.size()) {
          rep_.error(len->where, ctx + ": 'length' leaves no room after the sync bytes");
          ok = false;
        }
      } else {
        ok = false;
      }
      if (const toml::table* ck = bs.table("checksum")) {
        if (ok) {
          if (auto cs = checksum(ck, ctx + " checksum", b.length, Endian::big)) b.checksum = cs;
          else ok = false;
        }
      }
      bs.finish();
      if (ok) c.binary.push_back(std::move(b));
    }
  }
  s.finish();
  // Command names must tell the settings apart.
  std::vector<std::pair<std::string, SourceRef>> names;
  auto add = [&](const std::string& n, const SourceRef& at) {
    if (n.empty()) return;
    for (const auto& [m, w] : names)
      if (m == n) {
        rep_.error(at, "command name '" + n + "' is used twice (also at line " +
                           std::to_string(w.line) + ")");
        return;
      }
    names.emplace_back(n, at);
  };
  add(fmt.rate.command, fmt.rate.where);
  for (const auto& st : fmt.settings) add(st.command, st.where);
  if (c.enter) add(c.enter->first, c.where);
  if (c.leave && (!c.enter || c.leave->first != c.enter->first)) add(c.leave->first, c.where);
  for (const auto& b : c.binary) add(b.name, b.where);
  fmt.commands = std::move(c);
}

void FrameLoader::check_layout() {
  auto& f = *fmt_;
  struct Span {
    std::string what;
    std::size_t first, last;
    SourceRef where;
  };
  std::vector<Span> spans;
  spans.push_back({"the sync bytes", 0, f.sync.size() - 1, f.where});
  spans.push_back({"the checksum", f.checksum.at, f.checksum.at + checksum_size(f.checksum.kind) - 1,
                   f.checksum.where});
  auto add = [&](const Field& fl, const std::string& what) {
    spans.push_back({what, fl.offset, fl.offset + byte_size(fl.type) - 1, fl.where});
  };
  for (const auto& c : f.channels) add(c.field, "channel '" + c.field.name + "'");
  if (f.status) add(*f.status, "[status]");
  if (f.sequence) add(f.sequence->field, "[sequence]");
  if (f.temperature) add(f.temperature->field, "[temperature]");
  if (f.time) add(f.time->field, "[time]");
  for (std::size_t i = 0; i < spans.size(); ++i) {
    for (std::size_t j = 0; j < i; ++j) {
      const auto& a = spans[i];
      const auto& b = spans[j];
      if (a.first > b.last || b.first > a.last) continue;
      // Masked fields may share bytes (a sequence in the status byte's low bits).
      const Field* fa = nullptr;
      const Field* fb = nullptr;
      auto field_of = [&](const std::string& what) -> const Field* {
        if (what == "[status]" && f.status) return &*f.status;
        if (what == "[sequence]" && f.sequence) return &f.sequence->field;
        if (what == "[time]" && f.time) return &f.time->field;
        return nullptr;
      };
      fa = field_of(a.what);
      fb = field_of(b.what);
      if (fa && fb && fa->mask && fb->mask && fa->offset == fb->offset && fa->type == fb->type &&
          (fa->mask & fb->mask) == 0)
        continue;
      rep_.error(a.where, a.what + " (bytes " + std::to_string(a.first) + ".." +
                              std::to_string(a.last) + ") overlaps " + b.what + " (bytes " +
                              std::to_string(b.first) + ".." + std::to_string(b.last) + ")");
    }
  }
  if (f.checksum.first > f.sync.size())
    rep_.warning(f.checksum.where, "[frame.checksum] leaves bytes between the sync and "
                                   "the covered range unchecked");
  for (const auto& b : f.status_bits)
    if (b.rule != StatusBit::Rule::info && !f.status)
      rep_.error(b.where, "status bit '" + b.name + "' needs a [status] field");
}

}  // namespace

std::shared_ptr<FrameFormat> load_frame_format(Reporter& rep, const std::string& file,
                                               const toml::table& root) {
  return FrameLoader(rep, file, root).run();
}

}  // namespace fogrig::devices::detail
