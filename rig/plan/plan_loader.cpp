// The plan Loader: the walk over a plan document. It reads the top-level keys and the sections
// (devices with their profile, mounting, limits, interlocks, defaults, filters) into the Plan,
// hands the `steps` array to the step parts (steps/), expands them (expand.cpp), runs the checks
// over the whole sequence (checks/) and orders the diagnostics (docs/plans.md).
#include "fogrig/rig/plan_loader.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>

#include "checks/checks.hpp"
#include "expand.hpp"
#include "fogrig/drivers/input_checks.hpp"
#include "steps/step_part.hpp"
#include "toml_reader.hpp"

namespace fogrig::rig::plan {
namespace {

using detail::Defaults;
using detail::num;
using detail::Reporter;
using detail::Section;
using detail::StepEnv;
using detail::Val;

constexpr int kAxes = protocols::turntable::kAxisCount;

// Plans and profiles: regular files of at most 16 MiB (a FIFO would hang `plan check`, and a
// profile of /dev/zero was read until the memory ran out); input::DocumentError otherwise.
std::string read_text(const std::string& path) {
  return input::read_document(path, input::kMaxTomlBytes);
}

const std::vector<std::string> kReactions{"pause", "abort"};

class Loader {
 public:
  Loader(std::string_view text, std::string path, const LoadOptions& opt)
      : text_(text), path_(std::move(path)), opt_(opt) {}

  LoadResult run();

 private:
  void read_devices(Section& top);
  void read_table_link(Section& s);
  void read_gyro(Section& s);
  void read_mounting(Section& top);
  void read_limits(Section& top);
  void read_interlocks(Section& top);
  void read_defaults(Section& top);
  void read_filters(Section& top);

  SourceRef file_start() const { return SourceRef{path_, 1, 1}; }

  std::string_view text_;
  std::string path_;
  const LoadOptions& opt_;
  Reporter rep_;
  Plan plan_;
  Defaults defaults_;
  std::optional<toml::table> profile_;
  std::string profile_file_;
  SourceRef gyro_rate_at_;
  bool have_mounting_ = false;
};

const toml::table* profile_table(const std::optional<toml::table>& p, std::string_view key) {
  if (!p) return nullptr;
  const toml::node* n = p->get(key);
  return n ? n->as_table() : nullptr;
}

LoadResult Loader::run() {
  LoadResult result;
  plan_.path = path_;
  plan_.text = std::string(text_);
  toml::table root;
  try {
    root = toml::parse(text_, path_);
  } catch (const toml::parse_error& e) {
    rep_.error(detail::ref(e.source(), path_), std::string(e.description()));
    result.diagnostics = std::move(rep_.diagnostics());
    return result;
  }
  Section top(rep_, path_, &root, "plan");
  if (auto v = top.string("name"))
    plan_.name = v->v;
  else
    plan_.name = std::filesystem::path(path_).stem().string();
  if (auto v = top.string("campaign"))
    plan_.campaign = v->v;
  else
    plan_.campaign = plan_.name;
  if (auto v = top.string("description")) plan_.description = v->v;

  read_devices(top);
  read_mounting(top);
  read_limits(top);
  read_interlocks(top);
  read_defaults(top);
  read_filters(top);
  if (auto fs = top.choice("filters_start", {"run", "first_dwell"}))
    plan_.filters_start = fs->v == "run" ? FilterStart::run : FilterStart::first_dwell;

  bool expanded = false;
  if (const toml::array* steps = top.array("steps")) {
    if (steps->empty()) rep_.error(top.where_of(*steps), "plan: 'steps' is empty: nothing to do");
    const auto nodes =
        detail::read_steps(StepEnv{rep_, path_, plan_, defaults_}, *steps, "step ", 0);
    const std::size_t n = detail::expanded_size(nodes, opt_.max_steps);
    if (n > opt_.max_steps) {
      rep_.error(top.where_of(*steps), "plan: the steps expand to " + std::to_string(n) +
                                           " steps, more than the " +
                                           std::to_string(opt_.max_steps) + " allowed");
    } else {
      detail::expand(nodes, "", plan_.steps);
      expanded = true;
    }
  } else {
    rep_.error(file_start(), "plan: missing required key 'steps' (an array of [[steps]] tables)");
  }
  top.finish();

  if (expanded) {
    detail::check_kinematics(plan_, rep_, have_mounting_, file_start());
    detail::check_gyro(plan_, rep_, gyro_rate_at_);
    detail::check_table_device(plan_, rep_);
  }

  auto& d = rep_.diagnostics();
  std::stable_sort(d.begin(), d.end(), [this](const Diagnostic& a, const Diagnostic& b) {
    const bool ap = a.where.file != path_, bp = b.where.file != path_;
    if (ap != bp) return ap < bp;  // the plan's own diagnostics first, then the profile's
    if (a.where.line != b.where.line) return a.where.line < b.where.line;
    return a.where.column < b.where.column;
  });
  // Generated and repeated steps can report the same thing at the same place: once is enough.
  d.erase(std::unique(d.begin(), d.end(),
                      [](const Diagnostic& a, const Diagnostic& b) {
                        return a.severity == b.severity && a.where == b.where &&
                               a.message == b.message;
                      }),
          d.end());
  result.diagnostics = std::move(d);
  if (expanded) result.plan = std::move(plan_);
  return result;
}

// ---- devices -------------------------------------------------------------------------------

void Loader::read_devices(Section& top) {
  const toml::table* dev = top.table("devices");
  Section s(rep_, path_, dev, "devices");
  if (auto p = s.string("profile")) {
    const auto base = std::filesystem::path(path_).parent_path();
    const auto resolved =
        std::filesystem::path(p->v).is_absolute() ? std::filesystem::path(p->v) : base / p->v;
    profile_file_ = resolved.lexically_normal().string();
    try {
      plan_.devices.profile_text = read_text(profile_file_);
      plan_.devices.profile_path = profile_file_;
      profile_ = toml::parse(plan_.devices.profile_text, profile_file_);
    } catch (const input::DocumentError& e) {
      rep_.error(p->where, "devices: cannot read the device profile '" + profile_file_ +
                               "': " + e.reason());
    } catch (const toml::parse_error& e) {
      rep_.error(detail::ref(e.source(), profile_file_), std::string(e.description()));
    }
    if (profile_) {
      Section ps(rep_, profile_file_, &*profile_, "profile");
      ps.string("name");
      ps.string("description");
      ps.table("table");
      ps.table("gyro");
      ps.table("limits");
      ps.finish();
    }
  }
  const toml::table* table = s.table("table");
  const toml::table* ptable = profile_table(profile_, "table");
  if (!table && !ptable) {
    rep_.error(
        dev ? s.where() : file_start(),
        "devices: missing [devices.table] (the turntable link), and no device profile gives one");
  } else {
    Section ts(rep_, table ? path_ : profile_file_, table ? table : ptable, "devices.table",
               table ? ptable : nullptr);
    read_table_link(ts);
    ts.finish();
  }
  const toml::table* gyro = s.table("gyro");
  const toml::table* pgyro = profile_table(profile_, "gyro");
  if (!gyro && !pgyro) {
    rep_.error(dev ? s.where() : file_start(),
               "devices: missing [devices.gyro] (the gyro link), and no device profile gives one");
  } else {
    Section gs(rep_, gyro ? path_ : profile_file_, gyro ? gyro : pgyro, "devices.gyro",
               gyro ? pgyro : nullptr);
    read_gyro(gs);
    gs.finish();
  }
  s.finish();
}

void Loader::read_table_link(Section& s) {
  auto& t = plan_.devices.table;
  const auto tcp = s.string("tcp");
  const auto rtu = s.string("rtu");
  if (tcp && rtu) {
    rep_.error(rtu->where, "devices.table: give either 'tcp' or 'rtu', not both");
  } else if (tcp) {
    if (auto hp = parse_host_port(tcp->v)) {
      t.transport = TableTransport::tcp;
      t.host = hp->first;
      t.port = hp->second;
    } else {
      rep_.error(tcp->where, "devices.table: 'tcp' = \"" + tcp->v +
                                 "\" is not HOST:PORT with a port in 1..65535");
    }
  } else if (rtu) {
    if (rtu->v.empty())
      rep_.error(rtu->where, "devices.table: 'rtu' is empty (want a serial device)");
    t.transport = TableTransport::rtu;
    t.device = rtu->v;
  } else if (!s.has("tcp") && !s.has("rtu")) {
    rep_.error(s.where(), "devices.table: give 'tcp' = \"HOST:PORT\" or 'rtu' = \"DEVICE\"");
  }
  auto int_in = [&](std::string_view key, std::int64_t lo, std::int64_t hi, auto&& set) {
    if (auto v = s.integer(key)) {
      if (v->v < lo || v->v > hi)
        rep_.error(v->where, "devices.table: '" + std::string(key) + "' = " + std::to_string(v->v) +
                                 " is outside " + std::to_string(lo) + ".." + std::to_string(hi));
      else
        set(v->v);
    }
  };
  auto positive = [&](std::string_view key, auto&& set) {
    if (auto v = s.number(key)) {
      if (!(v->v > 0.0))
        rep_.error(v->where, "devices.table: '" + std::string(key) + "' must be > 0");
      else
        set(v->v);
    }
  };
  int_in("rtu_baud", 1200, 4000000, [&](std::int64_t v) {
    t.baud = static_cast<unsigned>(v);
    t.baud_given = true;
  });
  if (auto p = s.choice("rtu_parity", {"N", "E", "O"})) {
    t.parity = p->v[0];
    t.parity_given = true;
  }
  int_in("rtu_data_bits", 7, 8, [&](std::int64_t v) { t.data_bits = static_cast<int>(v); });
  int_in("rtu_stop_bits", 1, 2, [&](std::int64_t v) {
    t.stop_bits = static_cast<int>(v);
    t.stop_bits_given = true;
  });
  int_in("unit_id", 1, 247, [&](std::int64_t v) { t.unit_id = static_cast<int>(v); });
  if (auto u = s.integer("unit_id")) t.unit_id_where = u->where;
  if (auto w = s.choice("word_order", {"abcd", "cdab"}))
    t.word_order = *protocols::turntable::parse_word_order(w->v);
  int_in("response_timeout_ms", 1, 60000,
         [&](std::int64_t v) { t.response_timeout = std::chrono::milliseconds(v); });
  positive("poll_hz", [&](double v) { t.poll_hz = v; });
  if (t.poll_hz > 1000.0)
    rep_.error(s.where(), "devices.table: 'poll_hz' above 1000 Hz is not supported");
  int_in("watchdog_ms", 0, 65535,
         [&](std::int64_t v) { t.watchdog = std::chrono::milliseconds(v); });
  positive("at_rate_tolerance_dps", [&](double v) { t.at_rate_tolerance_dps = v; });
  positive("in_position_tolerance_deg", [&](double v) { t.in_position_tolerance_deg = v; });
  int_in("settle_time_ms", 0, 65535,
         [&](std::int64_t v) { t.settle_time = std::chrono::milliseconds(v); });
  if (auto d = s.string("device")) {
    // docs/devices.md "Choosing a description": a shipped name, or a file next to the plan or
    // profile that names it.
    t.description = d->v;
    t.description_where = d->where;
    const auto base = std::filesystem::path(d->where.file).parent_path().string();
    if (auto map = detail::load_table_description(d->v, base, d->where, rep_, "devices.table: 'device'")) {
      t.map = std::move(map);
      // The description fixes the unit id (a profile's unit_id is the one of the profile's own
      // table, e.g. benches/lab.toml's fogrig-v1); RTU settings apply unless given.
      t.unit_id = t.map->modbus.unit_id;
      if (t.unit_id_where)
        rep_.warning(*t.unit_id_where, "devices.table: 'unit_id' is ignored: the description '" +
                                           d->v + "' fixes the unit id (" +
                                           std::to_string(t.unit_id) + ")");
      if (!t.baud_given) t.baud = t.map->modbus.rtu_baud;
      if (!t.parity_given) t.parity = t.map->modbus.rtu_parity;
      if (!t.stop_bits_given) t.stop_bits = t.map->modbus.rtu_stop_bits;
      if (auto w = s.string("word_order"))
        rep_.warning(w->where, "devices.table: 'word_order' is ignored: the description '" + d->v +
                                   "' fixes the word order of every register");
    }
  }
}

void Loader::read_gyro(Section& s) {
  auto& g = plan_.devices.gyro;
  if (auto p = s.string("port", true)) {
    if (p->v.empty()) rep_.error(p->where, "devices.gyro: 'port' is empty");
    g.port = p->v;
  }
  if (auto d = s.string("device")) {
    if (d->v.empty()) rep_.error(d->where, "devices.gyro: 'device' is empty");
    g.device = d->v;
    g.device_where = d->where;
  }
  for (const char* k : {"rotfmt", "temp_units", "baud", "configure"})
    if (s.has(k)) g.link_keys.emplace_back(k);
  if (auto b = s.integer("baud")) {
    if (b->v <= 0 || b->v > 16000000)
      rep_.error(b->where, "devices.gyro: 'baud' must be in 1..16000000");
    else
      g.baud = static_cast<unsigned>(b->v);
  }
  if (auto r = s.choice("rotfmt", {"delta", "rate"}))
    g.link.rotfmt = *protocols::kvh::parse_rotfmt(r->v);
  if (auto r = s.number("rate_hz", true)) {
    gyro_rate_at_ = r->where;
    g.link.rate_hz = r->v;
  } else {
    gyro_rate_at_ = s.where();
    g.link.rate_hz = 0.0;  // reported above; keep the link check quiet
  }
  if (auto u = s.choice("temp_units", {"C", "C_100"}))
    g.link.temp_units = *protocols::kvh::parse_temp_units(u->v);
  if (auto c = s.boolean("configure")) g.configure = c->v;
  if (auto st = s.integer("stall_timeout_ms")) {
    if (st->v < 1 || st->v > 600000)
      rep_.error(st->where, "devices.gyro: 'stall_timeout_ms' must be in 1..600000");
    else
      g.stall_timeout = std::chrono::milliseconds(st->v);
    if (g.link.rate_hz > 0.0 && st->v < 3000.0 / g.link.rate_hz)
      rep_.warning(st->where, "devices.gyro: 'stall_timeout_ms' = " + std::to_string(st->v) +
                                  " is less than 3 frame periods at " + num(g.link.rate_hz) +
                                  " Hz; normal jitter will look like stalls");
  }
}

// ---- mounting, limits, interlocks, defaults, filters ---------------------------------------

void Loader::read_mounting(Section& top) {
  const toml::table* m = top.table("mounting");
  if (!m) {
    rep_.error(file_start(),
               "plan: missing [mounting] (the gyro's input axis and the latitude_deg)");
    return;
  }
  have_mounting_ = true;
  Section s(rep_, path_, m, "mounting");
  auto& mt = plan_.mounting;
  if (auto a = s.integer("input_axis")) {
    if (a->v < 1 || a->v > kAxes)
      rep_.error(a->where, "mounting: 'input_axis' must be 1, 2 or 3");
    else
      mt.input_axis = static_cast<int>(a->v);
  }
  if (auto p = s.integer("polarity")) {
    if (p->v != 1 && p->v != -1)
      rep_.error(p->where, "mounting: 'polarity' must be 1 or -1");
    else
      mt.polarity = static_cast<int>(p->v);
  }
  static const std::vector<std::string> dirs{"up", "down", "north", "south", "east", "west"};
  if (auto o = s.choice("orientation", dirs))
    mt.orientation =
        static_cast<Direction>(std::find(dirs.begin(), dirs.end(), o->v) - dirs.begin());
  if (auto l = s.number("latitude_deg", true)) {
    if (l->v < -90.0 || l->v > 90.0)
      rep_.error(l->where, "mounting: 'latitude_deg' must be in -90..90");
    else
      mt.latitude_deg = l->v;
  }
  if (auto c = s.string("channel")) {
    mt.channel = c->v;
    mt.channel_where = c->where;
  }
  s.finish();
  // The gyro's description (devices.gyro.device) and the channel recorded from it.
  auto& g = plan_.devices.gyro;
  try {
    if (!g.device.empty()) {
      const auto base = std::filesystem::path(g.device_where.file).parent_path().string();
      for (auto& note : apply_gyro_device(plan_, g.device, base, g.device_where))
        rep_.warning(g.device_where, "note: " + note);
    } else {
      resolve_gyro_channel(plan_);
    }
  } catch (const GyroDeviceError& e) {
    rep_.error(e.where, e.reason);
  }
}

void Loader::read_limits(Section& top) {
  const toml::table* lim = top.table("limits");
  const toml::table* plim = profile_table(profile_, "limits");
  if (!lim && !plim) return;  // steps on an axis without limits are reported there
  Section s(rep_, lim ? path_ : profile_file_, lim ? lim : plim, "limits", lim ? plim : nullptr);
  for (int axis = 1; axis <= kAxes; ++axis) {
    const std::string key = "axis" + std::to_string(axis);
    const toml::table* a = lim ? (lim->get(key) ? lim->get(key)->as_table() : nullptr) : nullptr;
    const toml::table* pa =
        plim ? (plim->get(key) ? plim->get(key)->as_table() : nullptr) : nullptr;
    if (!s.table(key)) continue;
    Section as(rep_, a ? path_ : profile_file_, a ? a : pa, "limits." + key, a ? pa : nullptr);
    AxisLimits& L = plan_.limits[static_cast<std::size_t>(axis - 1)];
    L.configured = true;
    if (auto r = as.number("max_rate_dps", true)) {
      if (!(r->v > 0.0)) rep_.error(r->where, "limits." + key + ": 'max_rate_dps' must be > 0");
      L.max_rate_dps = r->v;
    }
    if (auto r = as.number("max_accel_dps2", true)) {
      if (!(r->v > 0.0)) rep_.error(r->where, "limits." + key + ": 'max_accel_dps2' must be > 0");
      L.max_accel_dps2 = r->v;
    }
    if (auto w = as.range("cable_wrap_deg")) L.cable_wrap_deg = w->v;
    if (auto p = as.number("start_position_deg")) {
      L.start_position_deg = p->v;
      if (L.cable_wrap_deg && (p->v < L.cable_wrap_deg->first || p->v > L.cable_wrap_deg->second))
        rep_.error(p->where, "limits." + key + ": 'start_position_deg' = " + num(p->v) +
                                 " is outside the cable wrap [" + num(L.cable_wrap_deg->first) +
                                 ", " + num(L.cable_wrap_deg->second) + "]");
    }
    as.finish();
  }
  s.finish();
}

void Loader::read_interlocks(Section& top) {
  const toml::table* t = top.table("interlocks");
  if (!t) return;
  Section s(rep_, path_, t, "interlocks");
  auto& il = plan_.interlocks;
  auto reaction = [&](std::string_view key, Reaction& out) {
    if (auto r = s.choice(key, kReactions))
      out = r->v == "pause" ? Reaction::pause : Reaction::abort;
  };
  reaction("table_fault", il.table_fault);
  reaction("link_loss", il.link_loss);
  reaction("gyro_stall", il.gyro_stall);
  reaction("gyro_unplug", il.gyro_unplug);
  reaction("temperature", il.temperature);
  if (auto r = s.range("temperature_range_c")) il.temperature_range_c = r->v;
  if (auto p = s.number("pause_timeout_s")) {
    if (!(p->v > 0.0))
      rep_.error(p->where, "interlocks: 'pause_timeout_s' must be > 0");
    else
      il.pause_timeout = Seconds{p->v};
  }
  if (auto g = s.integer("gap_max_ms")) {
    if (g->v < 1 || g->v > 3600000) {
      rep_.error(g->where, "interlocks: 'gap_max_ms' must be in 1..3600000 (device time)");
    } else {
      il.gap_max = std::chrono::milliseconds(g->v);
      // The stall timeout only says "no frame for a while"; a stall that reaches gap_max is
      // gyro_stall's. At or below the timeout, every stall is a long one.
      if (il.gap_max <= plan_.devices.gyro.stall_timeout)
        rep_.warning(g->where, "interlocks: 'gap_max_ms' = " + std::to_string(g->v) +
                                   " is not above devices.gyro.stall_timeout_ms = " +
                                   std::to_string(plan_.devices.gyro.stall_timeout.count()) +
                                   ": every stall will act as gyro_stall");
    }
  }
  if (auto o = s.choice("on_gap", {"continue", "extend", "repeat"}))
    il.on_gap = o->v == "extend"   ? GapPolicy::extend
                : o->v == "repeat" ? GapPolicy::repeat
                                   : GapPolicy::continue_;
  s.finish();
}

void Loader::read_defaults(Section& top) {
  const toml::table* t = top.table("defaults");
  if (!t) return;
  Section s(rep_, path_, t, "defaults");
  auto& d = defaults_;
  d.axis = s.integer("axis");
  if (d.axis && (d.axis->v < 1 || d.axis->v > kAxes)) {
    rep_.error(d.axis->where, "defaults: 'axis' must be 1, 2 or 3");
    d.axis.reset();
  }
  auto non_negative = [&](std::string_view key, std::optional<Val<double>>& out, bool strictly) {
    out = s.number(key);
    if (out && (strictly ? !(out->v > 0.0) : out->v < 0.0)) {
      rep_.error(out->where,
                 "defaults: '" + std::string(key) + "' must be " + (strictly ? "> 0" : ">= 0"));
      out.reset();
    }
  };
  non_negative("accel_dps2", d.accel_dps2, true);
  non_negative("settle_s", d.settle_s, false);
  non_negative("settle_timeout_s", d.settle_timeout_s, true);
  non_negative("dwell_s", d.dwell_s, false);
  non_negative("slew_dps", d.slew_dps, true);
  d.settle = s.choice("settle", {"at_rate", "time", "none"});
  s.finish();
}

bool valid_label(const std::string& s) {
  if (s.empty() || s.size() > 64) return false;
  return std::all_of(s.begin(), s.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.' ||
           c == '+';
  });
}

std::optional<std::string> param_text(const toml::node& n) {
  if (const auto* s = n.as_string()) return s->get();
  if (const auto* i = n.as_integer()) return std::to_string(i->get());
  if (const auto* b = n.as_boolean()) return std::string(b->get() ? "true" : "false");
  if (const auto* f = n.as_floating_point()) {
    if (!std::isfinite(f->get())) return std::nullopt;
    return num(f->get());
  }
  return std::nullopt;
}

void Loader::read_filters(Section& top) {
  const toml::array* fa = top.array("filters");
  if (!fa) return;
  std::set<std::string> labels;
  for (std::size_t i = 0; i < fa->size(); ++i) {
    const toml::node& el = *fa->get(i);
    FilterSpec f;
    f.where = detail::ref(el.source(), path_);
    const std::string ctx = "filters[" + std::to_string(i) + "]";
    SourceRef type_at = f.where, label_at = f.where;
    if (const auto* s = el.as_string()) {
      f.type = s->get();
    } else if (const auto* t = el.as_table()) {
      Section fs(rep_, path_, t, ctx);
      if (auto ty = fs.string("type", true)) {
        f.type = ty->v;
        type_at = ty->where;
      }
      if (auto l = fs.string("label")) {
        f.label = l->v;
        label_at = l->where;
      }
      if (const toml::table* params = fs.table("params")) {
        for (auto&& [k, v] : *params) {
          const std::string key(k.str());
          const auto at = detail::ref(v.source(), path_);
          if (auto text = param_text(v)) {
            f.params[key] = *text;
            f.param_where[key] = at;
          } else {
            rep_.error(at, ctx + ".params: '" + key +
                               "' must be a single string, number or boolean, not " +
                               detail::type_name(v));
          }
        }
      }
      fs.finish();
    } else {
      rep_.error(f.where,
                 std::string("filters: each entry must be a filter name or a table, not ") +
                     detail::type_name(el));
      continue;
    }
    if (f.type.empty()) continue;
    const auto& types = opt_.filter_types;
    if (std::find(types.begin(), types.end(), f.type) == types.end()) {
      std::string list;
      for (const auto& t : types) list.append(list.empty() ? "" : ", ").append(t);
      rep_.error(type_at, ctx + ": unknown filter '" + f.type + "' (known: " + list + ")" +
                              detail::did_you_mean(f.type, types));
      continue;
    }
    if (f.label.empty()) f.label = f.type;
    if (!valid_label(f.label)) {
      rep_.error(label_at,
                 ctx + ": label '" + f.label +
                     "' must be 1-64 letters, digits or - _ . + (it names a stored column)");
      continue;
    }
    if (!labels.insert(f.label).second) {
      rep_.error(label_at, ctx + ": a filter labelled '" + f.label +
                               "' is already listed; give this one a distinct 'label'");
      continue;
    }
    if (opt_.check_filter) {
      for (const auto& issue : opt_.check_filter(f, plan_.devices.gyro.link.rate_hz)) {
        const auto it = f.param_where.find(issue.key);
        rep_.error(it != f.param_where.end() ? it->second : f.where,
                   ctx + " (" + f.label +
                       "): " + (issue.key.empty() ? "" : "'" + issue.key + "': ") + issue.message);
      }
    }
    plan_.filters.push_back(std::move(f));
  }
}

}  // namespace

std::string format(const Diagnostic& d) { return devices::format_diagnostic(d, "<plan>"); }

std::size_t LoadResult::error_count() const noexcept {
  return static_cast<std::size_t>(
      std::count_if(diagnostics.begin(), diagnostics.end(),
                    [](const Diagnostic& d) { return d.severity == Severity::error; }));
}

std::size_t LoadResult::warning_count() const noexcept {
  return diagnostics.size() - error_count();
}

LoadResult parse_plan(std::string_view text, const std::string& path, const LoadOptions& options) {
  return Loader(text, path, options).run();
}

LoadResult load_plan_file(const std::string& path, const LoadOptions& options) {
  const std::string text = read_text(path);
  return parse_plan(text, path, options);
}

}  // namespace fogrig::rig::plan
