#include "load_common.hpp"

#include <cmath>
#include <cstdio>

namespace fogrig::devices::detail {

std::string hex(std::uint64_t v, int digits) {
  char b[32];
  std::snprintf(b, sizeof b, "0x%0*llX", digits, static_cast<unsigned long long>(v));
  return b;
}

std::string hex_bytes(const std::vector<std::uint8_t>& b) {
  std::string s;
  char buf[4];
  for (const auto v : b) {
    std::snprintf(buf, sizeof buf, "%02X", v);
    if (!s.empty()) s += ' ';
    s += buf;
  }
  return s;
}

std::optional<Val<std::int64_t>> int_in(Section& s, std::string_view key, std::int64_t lo,
                                        std::int64_t hi, bool required) {
  auto v = s.integer(key, required);
  if (!v) return std::nullopt;
  if (v->v < lo || v->v > hi) {
    s.reporter().error(v->where, s.context() + ": '" + std::string(key) + "' = " +
                                     std::to_string(v->v) + " is outside " + std::to_string(lo) +
                                     ".." + std::to_string(hi));
    return std::nullopt;
  }
  return v;
}

std::optional<Val<double>> number_in(Section& s, std::string_view key, double lo, double hi,
                                     bool required, bool open_lo) {
  auto v = s.number(key, required);
  if (!v) return std::nullopt;
  if (v->v < lo || v->v > hi || (open_lo && v->v == lo)) {
    char b[160];
    std::snprintf(b, sizeof b, "' = %g must be %s %g and at most %g", v->v,
                  open_lo ? "above" : "at least", lo, hi);
    s.reporter().error(v->where, s.context() + ": '" + std::string(key) + b);
    return std::nullopt;
  }
  return v;
}

std::optional<Val<std::vector<std::uint8_t>>> byte_list(Section& s, std::string_view key,
                                                        std::size_t max_len, bool required) {
  const toml::array* a = s.array(key, required);
  if (!a) return std::nullopt;
  const SourceRef at = s.where_of(*a);
  const std::string what = s.context() + ": '" + std::string(key) + "'";
  if (a->empty() || a->size() > max_len) {
    s.reporter().error(at, what + " must list 1 to " + std::to_string(max_len) + " bytes, not " +
                               std::to_string(a->size()));
    return std::nullopt;
  }
  Val<std::vector<std::uint8_t>> out{{}, at};
  bool ok = true;
  for (const toml::node& el : *a) {
    const auto* i = el.as_integer();
    if (!i || i->get() < 0 || i->get() > 255) {
      s.reporter().error(s.where_of(el), what + ": every element must be a byte (0..255, e.g. 0xFE)");
      ok = false;
      continue;
    }
    out.v.push_back(static_cast<std::uint8_t>(i->get()));
  }
  if (!ok) return std::nullopt;
  return out;
}

std::optional<Val<std::vector<Val<std::string>>>> string_list(Section& s, std::string_view key,
                                                              bool required) {
  const toml::array* a = s.array(key, required);
  if (!a) return std::nullopt;
  Val<std::vector<Val<std::string>>> out{{}, s.where_of(*a)};
  bool ok = true;
  for (const toml::node& el : *a) {
    const auto* str = el.as_string();
    if (!str) {
      s.reporter().error(s.where_of(el), s.context() + ": '" + std::string(key) +
                                             "' must list strings, not " +
                                             toml_reader::type_name(el));
      ok = false;
      continue;
    }
    out.v.push_back({str->get(), s.where_of(el)});
  }
  if (!ok) return std::nullopt;
  return out;
}

std::string units_of(Dimension d) {
  std::string s;
  for (const auto& u : units()) {
    if (u.dimension != d || u.name.empty()) continue;
    if (!s.empty()) s += ", ";
    s += u.name;
  }
  return s;
}

const Unit* unit_named(Reporter& rep, const SourceRef& at, const std::string& context,
                       const std::string& name) {
  if (const Unit* u = find_unit(name)) return u;
  std::vector<std::string> names;
  for (const auto& u : units())
    if (!u.name.empty()) names.emplace_back(u.name);
  rep.error(at, context + ": unknown unit '" + name + "'" + did_you_mean(name, names) +
                    " (docs/devices.md, \"Units\")");
  return nullptr;
}

std::vector<std::string> keys_of(const toml::table& t) {
  std::vector<std::string> v;
  for (auto&& [k, n] : t) v.emplace_back(k.str());
  return v;
}

}  // namespace fogrig::devices::detail
