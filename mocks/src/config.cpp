#include "fogrig/mocks/config.hpp"

#include <toml++/toml.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <limits>
#include <set>
#include <sstream>

#include "fogrig/drivers/input_checks.hpp"

namespace fogrig::mocks {
namespace {

using protocols::kvh::RotFmt;
using protocols::kvh::TempUnits;

// Reads the keys of one TOML table into fields, remembering which keys it consumed so that
// anything left over is reported as unknown (a misspelt key must not be silently ignored).
class Section {
 public:
  Section(const toml::table& t, std::string prefix, const std::string& src)
      : t_(t), prefix_(std::move(prefix)), src_(src) {}

  [[noreturn]] void fail(const toml::source_region& where, std::string_view key,
                         const std::string& msg) const {
    std::ostringstream s;
    s << src_ << ':' << where.begin.line << ':' << where.begin.column << ": " << prefix_ << key
      << ": " << msg;
    throw ConfigError(s.str());
  }
  [[noreturn]] void fail_here(std::string_view key, const std::string& msg) const {
    const toml::node* n = t_.get(key);
    fail(n ? n->source() : t_.source(), key, msg);
  }

  const toml::node* node(std::string_view key) {
    const toml::node* n = t_.get(key);
    if (n) seen_.insert(std::string(key));
    return n;
  }

  void get(std::string_view key, double& out, std::function<bool(double)> ok = {},
           const char* rule = "") {
    const toml::node* n = node(key);
    if (!n) return;
    const auto v = n->value<double>();
    if (!v || !(n->is_floating_point() || n->is_integer()))
      fail(n->source(), key, "expected a number");
    if (!std::isfinite(*v) || (ok && !ok(*v)))
      fail(n->source(), key, std::string("must be ") + rule);
    out = *v;
  }
  void get(std::string_view key, bool& out) {
    const toml::node* n = node(key);
    if (!n) return;
    if (!n->is_boolean()) fail(n->source(), key, "expected true or false");
    out = *n->value<bool>();
  }
  template <class Int>
  void get_int(std::string_view key, Int& out, std::int64_t lo, std::int64_t hi) {
    const toml::node* n = node(key);
    if (!n) return;
    if (!n->is_integer()) fail(n->source(), key, "expected an integer");
    const std::int64_t v = *n->value<std::int64_t>();
    if (v < lo || v > hi)
      fail(n->source(), key, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    out = static_cast<Int>(v);
  }
  void get(std::string_view key, std::string& out) {
    const toml::node* n = node(key);
    if (!n) return;
    if (!n->is_string()) fail(n->source(), key, "expected a string");
    out = *n->value<std::string>();
  }
  const toml::table* table(std::string_view key) {
    const toml::node* n = node(key);
    if (!n) return nullptr;
    if (!n->is_table()) fail(n->source(), key, "expected a table");
    return n->as_table();
  }
  const toml::array* array(std::string_view key) {
    const toml::node* n = node(key);
    if (!n) return nullptr;
    if (!n->is_array()) fail(n->source(), key, "expected an array");
    return n->as_array();
  }
  void done() const {
    for (const auto& [k, v] : t_) {
      if (!seen_.count(std::string(k.str()))) fail(k.source(), k.str(), "unknown key");
    }
  }
  [[nodiscard]] std::string child(std::string_view key) const {
    return prefix_ + std::string(key) + ".";
  }
  [[nodiscard]] const std::string& src() const { return src_; }

 private:
  const toml::table& t_;
  std::string prefix_;
  const std::string& src_;
  std::set<std::string> seen_;
};

const auto positive = [](double v) { return v > 0.0; };
const auto non_negative = [](double v) { return v >= 0.0; };
const auto probability = [](double v) { return v >= 0.0 && v <= 1.0; };

void read_axis(Section& s, AxisConfig& a) {
  s.get("factory_rate_max_dps", a.factory_rate_max_dps, positive, "> 0");
  s.get("factory_accel_max_dps2", a.factory_accel_max_dps2, positive, "> 0");
  s.get("continuous", a.continuous);
  s.get(
      "initial_position_deg", a.initial_position_deg, [](double v) { return std::fabs(v) < 2000; },
      "within +/-2000 deg");
  s.get("limit_rate_dps", a.limit_rate_dps, non_negative, ">= 0");
  s.get("limit_accel_dps2", a.limit_accel_dps2, non_negative, ">= 0");
  const auto in_i32 = [](double v) { return std::fabs(v) < 2147.0; };
  s.get("limit_pos_low_deg", a.limit_pos_low_deg, in_i32, "within +/-2147 deg");
  s.get("limit_pos_high_deg", a.limit_pos_high_deg, in_i32, "within +/-2147 deg");
  s.get("position_limits_active", a.position_limits_active);
  s.get("at_rate_tol_dps", a.at_rate_tol_dps, non_negative, ">= 0");
  s.get(
      "in_pos_tol_deg", a.in_pos_tol_deg, [](double v) { return v >= 0 && v < 2147; },
      "in [0, 2147)");
  s.get_int("settle_ms", a.settle_ms, 0, 65535);
  s.get(
      "lag_s", a.lag_s, [](double v) { return v >= 0 && v <= 10; }, "in [0, 10]");
  s.get(
      "ripple_ppm", a.ripple_ppm, [](double v) { return v >= 0 && v <= 1e4; }, "in [0, 10000]");
  s.get("ripple_phase_deg", a.ripple_phase_deg);
  s.get(
      "position_gain_per_s", a.position_gain_per_s, [](double v) { return v > 0 && v <= 1000; },
      "in (0, 1000]");
  s.get("home_rate_dps", a.home_rate_dps, positive, "> 0");
  s.get("homed", a.homed);
  s.get("current_per_accel_a", a.current_per_accel_a, non_negative, ">= 0");
  s.get("friction_current_a", a.friction_current_a, non_negative, ">= 0");
  s.get("ambient_c", a.ambient_c);
  s.done();
  if (a.limit_pos_low_deg >= a.limit_pos_high_deg)
    s.fail_here("limit_pos_low_deg", "must be below limit_pos_high_deg");
}

void read_table(Section& s, TableConfig& t) {
  s.get(
      "update_hz", t.update_hz, [](double v) { return v >= 1 && v <= 1e5; }, "in [1, 100000]");
  std::string wo;
  s.get("word_order", wo);
  if (!wo.empty()) {
    const auto o = protocols::turntable::parse_word_order(wo);
    if (!o) s.fail_here("word_order", "expected \"abcd\" or \"cdab\"");
    t.word_order = *o;
  }
  s.get("remote_at_start", t.remote_at_start);
  s.get(
      "overspeed_margin", t.overspeed_margin, [](double v) { return v >= 1.0 && v <= 10; },
      "in [1, 10]");
  if (const toml::array* prof = s.array("profile")) {
    t.profile.clear();
    for (const auto& el : *prof) {
      const toml::array* seg = el.as_array();
      const auto bad = [&] {
        s.fail(el.source(), "profile", "each segment is [rate_dps, duration_s] with duration > 0");
      };
      if (!seg || seg->size() != 2) bad();
      const auto r = (*seg)[0].value<double>();
      const auto d = (*seg)[1].value<double>();
      if (!r || !d || !std::isfinite(*r) || !std::isfinite(*d) || *d <= 0) bad();
      t.profile.push_back({*r, *d});
    }
  }
  for (int i = 0; i < 3; ++i) {
    const std::string key = "axis" + std::to_string(i + 1);
    if (const toml::table* at = s.table(key)) {
      Section as(*at, s.child(key), s.src());
      read_axis(as, t.axes[static_cast<std::size_t>(i)]);
    }
  }
  s.done();
}

void read_model(Section& s, FogErrorParams& m) {
  s.get(
      "scale_factor_ppm", m.scale_factor_ppm, [](double v) { return std::fabs(v) < 1e5; },
      "within +/-1e5");
  s.get(
      "scale_factor_nonlinearity_ppm", m.scale_factor_nonlinearity_ppm,
      [](double v) { return std::fabs(v) < 1e5; }, "within +/-1e5");
  s.get(
      "scale_factor_asymmetry_ppm", m.scale_factor_asymmetry_ppm,
      [](double v) { return std::fabs(v) < 1e5; }, "within +/-1e5");
  s.get("full_scale_dps", m.full_scale_dps, positive, "> 0");
  s.get("bias_deg_per_h", m.bias_deg_per_h);
  s.get("bias_tc_deg_per_h_per_c", m.bias_tc_deg_per_h_per_c);
  s.get("temp_ref_c", m.temp_ref_c);
  s.get("arw_deg_per_sqrt_h", m.arw_deg_per_sqrt_h, non_negative, ">= 0");
  s.get("bias_instability_deg_per_h", m.bias_instability_deg_per_h, non_negative, ">= 0");
  s.get("rrw_deg_per_h_per_sqrt_h", m.rrw_deg_per_h_per_sqrt_h, non_negative, ">= 0");
  s.get("rate_ramp_deg_per_h2", m.rate_ramp_deg_per_h2);
  s.get("quantization_urad", m.quantization_urad, non_negative, ">= 0");
  s.get("flicker_tau_min_s", m.flicker_tau_min_s, positive, "> 0");
  s.get("flicker_tau_max_s", m.flicker_tau_max_s, positive, "> 0");
  s.get(
      "flicker_per_decade", m.flicker_per_decade, [](double v) { return v >= 0.5 && v <= 10; },
      "in [0.5, 10]");
  s.get("gm_sigma_deg_per_h", m.gm_sigma_deg_per_h, non_negative, ">= 0");
  s.get("gm_tau_s", m.gm_tau_s, positive, "> 0");
  s.get("ambient_c", m.ambient_c);
  s.get("warmup_rise_c", m.warmup_rise_c);
  s.get("warmup_tau_s", m.warmup_tau_s, positive, "> 0");
  if (m.flicker_tau_min_s >= m.flicker_tau_max_s)
    s.fail_here("flicker_tau_min_s", "must be below flicker_tau_max_s");
}

void read_fog(Section& s, FogConfig& f) {
  // The preset first: the other keys override what it sets.
  std::string preset;
  s.get("preset", preset);
  if (!preset.empty()) {
    try {
      apply_fog_preset(f, preset);
    } catch (const std::invalid_argument& e) {
      s.fail_here("preset", e.what());
    }
  }
  s.get(
      "data_rate_hz", f.data_rate_hz,
      [](double v) { return v >= protocols::kvh::kMinRateHz && v <= protocols::kvh::kMaxRateHz; },
      "in [1, 10000]");
  s.get_int("baud", f.baud, 1200, 100000000);
  std::string text;
  s.get("rotfmt", text);
  if (!text.empty()) {
    const auto r = protocols::kvh::parse_rotfmt(text);
    if (!r) s.fail_here("rotfmt", "expected \"delta\" or \"rate\"");
    f.rotfmt = *r;
  }
  text.clear();
  s.get("tempunits", text);
  if (!text.empty()) {
    const auto u = protocols::kvh::parse_temp_units(text);
    if (!u) s.fail_here("tempunits", "expected \"C\" or \"C_100\"");
    f.temp_units = *u;
  }
  if (const toml::array* ia = s.array("input_axis")) {
    if (ia->size() != 3) s.fail(ia->source(), "input_axis", "expected [x, y, z]");
    double norm = 0.0;
    for (std::size_t i = 0; i < 3; ++i) {
      const auto v = (*ia)[i].value<double>();
      if (!v || !std::isfinite(*v)) s.fail(ia->source(), "input_axis", "expected three numbers");
      f.input_axis[i] = *v;
      norm += *v * *v;
    }
    if (norm < 1e-12) s.fail(ia->source(), "input_axis", "must not be the zero vector");
  }
  s.get(
      "latitude_deg", f.latitude_deg, [](double v) { return v >= -90 && v <= 90; }, "in [-90, 90]");
  s.get("earth_rate", f.earth_rate);
  s.get(
      "output_buffer_s", f.output_buffer_s, [](double v) { return v > 0 && v <= 3600; },
      "in (0, 3600]");
  read_model(s, f.model);
  s.done();
}

void read_modbus(Section& s, ModbusConfig& m) {
  s.get_int("max_connections", m.max_connections, 1, 64);
  s.get(
      "idle_timeout_s", m.idle_timeout_s, [](double v) { return v >= 0.0 && v <= 1e6; },
      "in [0, 1000000] (0 = never)");
  s.get_int("rtu_baud", m.rtu_baud, 1200, 4000000);
  std::string parity;
  s.get("rtu_parity", parity);
  if (!parity.empty()) {
    if (parity != "N" && parity != "E" && parity != "O")
      s.fail_here("rtu_parity", "expected \"N\", \"E\" or \"O\"");
    m.rtu_parity = parity[0];
  }
  s.get_int("rtu_stop_bits", m.rtu_stop_bits, 1, 2);
  s.done();
}

void read_axes_list(Section& s, std::string_view key, std::vector<int>& out) {
  const toml::array* a = s.array(key);
  if (!a) return;
  out.clear();
  for (const auto& el : *a) {
    const auto v = el.value<std::int64_t>();
    if (!el.is_integer() || !v || *v < 1 || *v > 3) s.fail(el.source(), key, "axes are 1, 2 or 3");
    out.push_back(static_cast<int>(*v));
  }
}

void read_faults(Section& s, FaultConfig& f) {
  read_axes_list(s, "drive", f.drive);
  read_axes_list(s, "overspeed", f.overspeed);
  s.get("estop", f.estop);
  s.get("guard", f.guard);
  s.get("local", f.local);
  s.get_int("reply_delay_ms", f.reply_delay_ms, 0, 600000);
  s.get_int("drop_replies", f.drop_replies, 0, std::numeric_limits<std::int64_t>::max());
  s.get_int("drop_every", f.drop_every, 0, std::numeric_limits<std::int64_t>::max());
  s.get_int("exception", f.exception, 0, 11);
  s.get_int("exception_count", f.exception_count, 0, std::numeric_limits<std::int64_t>::max());
  s.get("fog_ber", f.fog_ber, probability, "in [0, 1]");
  s.get("fog_drop_byte_rate", f.fog_drop_byte_rate, probability, "in [0, 1]");
  s.get("fog_invalid_rate", f.fog_invalid_rate, probability, "in [0, 1]");
  s.get("fog_seq_jump_rate", f.fog_seq_jump_rate, probability, "in [0, 1]");
  s.get("fog_bit_fail", f.fog_bit_fail);
  s.done();
}

}  // namespace

const std::vector<std::string>& fog_preset_names() {
  static const std::vector<std::string> names{"ideal", "paper-100hz", "paper-200hz", "tactical",
                                              "navigation"};
  return names;
}

void apply_fog_preset(FogConfig& fog, std::string_view name) {
  FogErrorParams m;  // every term off
  if (name == "ideal") {
  } else if (name == "paper-100hz" || name == "paper-200hz") {
    // docs/algorithms.md §11.5: white rate noise of sigma = 0.038 deg/s per sample at the data
    // rate, plus a Gauss-Markov drift at 1.5 % of sigma.
    fog.data_rate_hz = name == "paper-100hz" ? 100.0 : 200.0;
    constexpr double sigma_dps = 0.038;
    m.arw_deg_per_sqrt_h = sigma_dps / std::sqrt(fog.data_rate_hz) * 60.0;
    m.gm_sigma_deg_per_h = 0.015 * sigma_dps * 3600.0;
    m.gm_tau_s = 100.0;
  } else if (name == "tactical") {
    // A tactical-grade FOG, of the order of the KVH DSP-1750/1760 family's datasheets.
    fog.data_rate_hz = 1000.0;
    m.scale_factor_ppm = 200.0;
    m.scale_factor_nonlinearity_ppm = 100.0;
    m.scale_factor_asymmetry_ppm = 50.0;
    m.full_scale_dps = 490.0;
    m.bias_deg_per_h = 2.0;
    m.bias_tc_deg_per_h_per_c = 0.05;
    m.arw_deg_per_sqrt_h = 0.05;
    m.bias_instability_deg_per_h = 0.5;
    m.rrw_deg_per_h_per_sqrt_h = 0.2;
    m.rate_ramp_deg_per_h2 = 0.05;
    m.quantization_urad = 0.1;  // a step of 0.02 deg/s a frame at 1 kHz, below the white noise
    m.warmup_rise_c = 8.0;
    m.warmup_tau_s = 900.0;
  } else if (name == "navigation") {
    fog.data_rate_hz = 1000.0;
    m.scale_factor_ppm = 10.0;
    m.scale_factor_nonlinearity_ppm = 5.0;
    m.scale_factor_asymmetry_ppm = 2.0;
    m.full_scale_dps = 500.0;
    m.bias_deg_per_h = 0.05;
    m.bias_tc_deg_per_h_per_c = 0.002;
    m.arw_deg_per_sqrt_h = 0.002;
    m.bias_instability_deg_per_h = 0.005;
    m.rrw_deg_per_h_per_sqrt_h = 0.002;
    m.rate_ramp_deg_per_h2 = 0.001;
    m.quantization_urad = 0.01;
    m.warmup_rise_c = 5.0;
    m.warmup_tau_s = 1800.0;
  } else {
    std::string known;
    for (const auto& n : fog_preset_names()) known.append(known.empty() ? "" : ", ").append(n);
    throw std::invalid_argument("unknown preset \"" + std::string(name) + "\" (known: " + known +
                                ")");
  }
  fog.preset = std::string(name);
  fog.model = m;
}

MockConfig::MockConfig() {
  apply_fog_preset(fog, fog.preset);
}

void validate(const MockConfig& cfg, const std::string& source_name) {
  const auto lb = protocols::kvh::link_budget(cfg.fog.data_rate_hz, cfg.fog.baud);
  if (!lb.feasible) {
    std::ostringstream s;
    s << source_name << ": fog.data_rate_hz: " << cfg.fog.data_rate_hz << " Hz needs "
      << lb.bits_per_s << " bit/s, more than fog.baud = " << cfg.fog.baud;
    throw ConfigError(s.str());
  }
}

MockConfig parse_config(std::string_view toml_text, const std::string& source_name) {
  toml::table root;
  try {
    root = toml::parse(toml_text, source_name);
  } catch (const toml::parse_error& e) {
    std::ostringstream s;
    s << source_name << ':' << e.source().begin.line << ':' << e.source().begin.column << ": "
      << e.description();
    throw ConfigError(s.str());
  }
  MockConfig cfg;
  Section top(root, "", source_name);
  top.get_int("seed", cfg.seed, 0, std::numeric_limits<std::int64_t>::max());
  top.get(
      "speed", cfg.speed, [](double v) { return v > 0 && v <= 1e5; }, "in (0, 100000]");
  if (const toml::table* t = top.table("table")) {
    Section s(*t, "table.", source_name);
    read_table(s, cfg.table);
  }
  if (const toml::table* t = top.table("fog")) {
    Section s(*t, "fog.", source_name);
    read_fog(s, cfg.fog);
  }
  if (const toml::table* t = top.table("modbus")) {
    Section s(*t, "modbus.", source_name);
    read_modbus(s, cfg.modbus);
  }
  if (const toml::table* t = top.table("faults")) {
    Section s(*t, "faults.", source_name);
    read_faults(s, cfg.faults);
  }
  top.done();
  validate(cfg, source_name);
  return cfg;
}

MockConfig load_config(const std::string& path) {
  // A regular file of at most 16 MiB: `--config /dev/zero` must not fill the memory, nor a FIFO
  // hang the start.
  std::string text;
  try {
    text = input::read_document(path, input::kMaxTomlBytes);
  } catch (const input::DocumentError& e) {
    throw ConfigError(path + ": " + e.reason());
  }
  return parse_config(text, path);
}

}  // namespace fogrig::mocks
