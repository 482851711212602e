#include "fogrig/devices/toml_reader.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>

namespace fogrig::devices::toml_reader {

SourceRef ref(const toml::source_region& r, const std::string& fallback_file) {
  SourceRef s;
  s.file = r.path && !r.path->empty() ? *r.path : fallback_file;
  s.line = static_cast<int>(r.begin.line);
  s.column = static_cast<int>(r.begin.column);
  return s;
}

std::string num(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return {buf, r.ptr};
}

const char* type_name(const toml::node& n) noexcept {
  switch (n.type()) {
    case toml::node_type::table:
      return "a table";
    case toml::node_type::array:
      return "an array";
    case toml::node_type::string:
      return "a string";
    case toml::node_type::integer:
      return "an integer";
    case toml::node_type::floating_point:
      return "a floating-point number";
    case toml::node_type::boolean:
      return "a boolean";
    case toml::node_type::date:
      return "a date";
    case toml::node_type::time:
      return "a time";
    case toml::node_type::date_time:
      return "a date-time";
    case toml::node_type::none:
      break;
  }
  return "nothing";
}

std::size_t edit_distance(std::string_view a, std::string_view b) {
  const std::size_t n = a.size(), m = b.size();
  std::vector<std::vector<std::size_t>> d(n + 1, std::vector<std::size_t>(m + 1));
  for (std::size_t i = 0; i <= n; ++i) d[i][0] = i;
  for (std::size_t j = 0; j <= m; ++j) d[0][j] = j;
  for (std::size_t i = 1; i <= n; ++i) {
    for (std::size_t j = 1; j <= m; ++j) {
      const std::size_t cost = a[i - 1] == b[j - 1] ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1])
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);  // transposition
    }
  }
  return d[n][m];
}

std::string suggest(std::string_view word, const std::vector<std::string>& candidates) {
  std::string best;
  std::size_t best_d = static_cast<std::size_t>(-1);
  for (const auto& c : candidates) {
    // A unit suffix left out ("rate" for "rate_dps") is the commonest slip: suggest it first.
    if (c.size() > word.size() && c.compare(0, word.size(), word) == 0 && c[word.size()] == '_')
      return c;
    const std::size_t d = edit_distance(word, c);
    if (d < best_d) {
      best_d = d;
      best = c;
    }
  }
  const std::size_t allowed = std::max<std::size_t>(1, (word.size() + 2) / 3);
  return best_d <= allowed ? best : std::string{};
}

std::string did_you_mean(std::string_view word, const std::vector<std::string>& candidates) {
  const std::string s = suggest(word, candidates);
  return s.empty() ? std::string{} : "; did you mean '" + s + "'?";
}

Section::Section(Reporter& rep, const std::string& file, const toml::table* primary,
                 std::string context, const toml::table* fallback)
    : rep_(rep), file_(file), primary_(primary), fallback_(fallback), context_(std::move(context)) {
  if (primary_)
    where_ = ref(primary_->source(), file_);
  else if (fallback_)
    where_ = ref(fallback_->source(), file_);
  else
    where_.file = file_;
}

const toml::node* Section::node(std::string_view key) {
  if (std::find(known_.begin(), known_.end(), key) == known_.end()) known_.emplace_back(key);
  if (primary_) {
    if (const toml::node* n = primary_->get(key)) return n;
  }
  if (fallback_) return fallback_->get(key);
  return nullptr;
}

bool Section::has(std::string_view key) {
  return node(key) != nullptr;
}

void Section::missing(std::string_view key) {
  rep_.error(where_, context_ + ": missing required key '" + std::string(key) + "'");
}

void Section::type_error(std::string_view key, const toml::node& n, const char* expected) {
  rep_.error(where_of(n), context_ + ": '" + std::string(key) + "' must be " + expected + ", not " +
                              type_name(n));
}

std::optional<double> as_number(Reporter& rep, const std::string& file, const toml::node& n,
                                const std::string& what) {
  double v = 0.0;
  if (const auto* i = n.as_integer())
    v = static_cast<double>(i->get());
  else if (const auto* f = n.as_floating_point())
    v = f->get();
  else {
    rep.error(ref(n.source(), file), what + " must be a number, not " + type_name(n));
    return std::nullopt;
  }
  if (!std::isfinite(v)) {
    rep.error(ref(n.source(), file), what + " must be a finite number");
    return std::nullopt;
  }
  return v;
}

std::optional<Val<double>> Section::number(std::string_view key, bool required) {
  const toml::node* n = node(key);
  if (!n) {
    if (required) missing(key);
    return std::nullopt;
  }
  const auto v = as_number(rep_, file_, *n, context_ + ": '" + std::string(key) + "'");
  if (!v) return std::nullopt;
  return Val<double>{*v, where_of(*n)};
}

std::optional<Val<std::int64_t>> Section::integer(std::string_view key, bool required) {
  const toml::node* n = node(key);
  if (!n) {
    if (required) missing(key);
    return std::nullopt;
  }
  const auto* i = n->as_integer();
  if (!i) {
    type_error(key, *n, "an integer");
    return std::nullopt;
  }
  return Val<std::int64_t>{i->get(), where_of(*n)};
}

std::optional<Val<std::string>> Section::string(std::string_view key, bool required) {
  const toml::node* n = node(key);
  if (!n) {
    if (required) missing(key);
    return std::nullopt;
  }
  const auto* s = n->as_string();
  if (!s) {
    type_error(key, *n, "a string");
    return std::nullopt;
  }
  return Val<std::string>{s->get(), where_of(*n)};
}

std::optional<Val<bool>> Section::boolean(std::string_view key, bool required) {
  const toml::node* n = node(key);
  if (!n) {
    if (required) missing(key);
    return std::nullopt;
  }
  const auto* b = n->as_boolean();
  if (!b) {
    type_error(key, *n, "true or false");
    return std::nullopt;
  }
  return Val<bool>{b->get(), where_of(*n)};
}

const toml::table* Section::table(std::string_view key, bool required) {
  const toml::node* n = node(key);
  if (!n) {
    if (required) missing(key);
    return nullptr;
  }
  if (!n->is_table()) {
    type_error(key, *n, "a table");
    return nullptr;
  }
  return n->as_table();
}

const toml::array* Section::array(std::string_view key, bool required) {
  const toml::node* n = node(key);
  if (!n) {
    if (required) missing(key);
    return nullptr;
  }
  if (!n->is_array()) {
    type_error(key, *n, "an array");
    return nullptr;
  }
  return n->as_array();
}

std::optional<Val<std::string>> Section::choice(std::string_view key,
                                                const std::vector<std::string>& choices,
                                                bool required) {
  auto s = string(key, required);
  if (!s) return std::nullopt;
  if (std::find(choices.begin(), choices.end(), s->v) != choices.end()) return s;
  std::string list;
  for (const auto& c : choices) list.append(list.empty() ? "" : ", ").append(c);
  rep_.error(s->where, context_ + ": '" + std::string(key) + "' = \"" + s->v + "\" is not one of " +
                           list + did_you_mean(s->v, choices));
  return std::nullopt;
}

std::optional<Val<std::pair<double, double>>> Section::range(std::string_view key) {
  const toml::array* a = array(key);
  if (!a) return std::nullopt;
  const SourceRef at = where_of(*a);
  const std::string what = context_ + ": '" + std::string(key) + "'";
  if (a->size() != 2) {
    rep_.error(at, what + " must be [low, high] (two numbers), not " + std::to_string(a->size()) +
                       " elements");
    return std::nullopt;
  }
  const auto lo = as_number(rep_, file_, *a->get(0), what + " low");
  const auto hi = as_number(rep_, file_, *a->get(1), what + " high");
  if (!lo || !hi) return std::nullopt;
  if (!(*lo < *hi)) {
    rep_.error(at, what + " must have low < high");
    return std::nullopt;
  }
  return Val<std::pair<double, double>>{{*lo, *hi}, at};
}

void Section::unknown_in(const toml::table* t) {
  if (!t) return;
  for (auto&& [k, v] : *t) {
    const std::string_view name = k.str();
    if (std::find(known_.begin(), known_.end(), name) != known_.end()) continue;
    rep_.error(ref(k.source(), file_),
               context_ + ": unknown key '" + std::string(name) + "'" + did_you_mean(name, known_));
  }
}

void Section::finish() {
  unknown_in(primary_);
  unknown_in(fallback_);
}

}  // namespace fogrig::devices::toml_reader
