#include "fogrig/devices/description.hpp"

#include <cerrno>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <system_error>

#include "fogrig/devices/toml_reader.hpp"
#include "loaders.hpp"

namespace fogrig::devices {

std::string_view to_string(DescriptionKind k) noexcept {
  return k == DescriptionKind::table ? "modbus-table" : "gyro-frame";
}

LoadResult parse_description(std::string_view text, const std::string& path) {
  toml_reader::Reporter rep;
  LoadResult out;
  toml::table root;
  try {
    root = toml::parse(text, path);
  } catch (const toml::parse_error& e) {
    rep.error(toml_reader::ref(e.source(), path), std::string(e.description()));
    out.diagnostics = std::move(rep.diagnostics());
    return out;
  }
  // The kind decides the schema; anything else about [device] is the loaders' to check.
  const toml::table* dev = root["device"].as_table();
  const toml::node* kind = dev ? dev->get("kind") : nullptr;
  std::string k = kind && kind->as_string() ? kind->as_string()->get() : std::string{};
  if (k != "modbus-table" && k != "gyro-frame") {
    const SourceRef at = kind ? toml_reader::ref(kind->source(), path)
                              : (dev ? toml_reader::ref(dev->source(), path) : SourceRef{path, 1, 1});
    rep.error(at, !dev    ? "a description starts with [device] (kind, name, summary)"
                  : !kind ? "[device]: missing required key 'kind' (\"modbus-table\" or \"gyro-frame\")"
                          : "[device]: 'kind' must be \"modbus-table\" or \"gyro-frame\"" +
                                toml_reader::did_you_mean(k, {"modbus-table", "gyro-frame"}));
    out.diagnostics = std::move(rep.diagnostics());
    return out;
  }
  Description d;
  d.path = path;
  d.text = std::string(text);
  if (k == "modbus-table") {
    auto map = detail::load_table_map(rep, path, root);
    if (map) {
      map->file = path;
      d.kind = DescriptionKind::table;
      d.name = map->name;
      d.summary = map->summary;
      d.table = std::move(map);
    }
  } else {
    auto fmt = detail::load_frame_format(rep, path, root);
    if (fmt) {
      fmt->file = path;
      d.kind = DescriptionKind::gyro;
      d.name = fmt->name;
      d.summary = fmt->summary;
      d.gyro = std::move(fmt);
    }
  }
  out.diagnostics = std::move(rep.diagnostics());
  if ((d.table || d.gyro) && error_count(out.diagnostics) == 0) out.description = std::move(d);
  return out;
}

LoadResult load_description_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    const int err = errno ? errno : ENOENT;
    throw std::system_error(err, std::generic_category(), "cannot read '" + path + "'");
  }
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw std::system_error(EIO, std::generic_category(), "cannot read '" + path + "'");
  return parse_description(ss.str(), path);
}

const Shipped* find_shipped(std::string_view name) noexcept {
  for (const auto& s : shipped_descriptions())
    if (s.name == name) return &s;
  return nullptr;
}

bool is_shipped_name(std::string_view spec) noexcept {
  return spec.find('/') == std::string_view::npos && !spec.ends_with(".toml");
}

LoadResult load_description(std::string_view spec, const std::string& base_dir) {
  if (is_shipped_name(spec)) {
    if (const Shipped* s = find_shipped(spec)) {
      auto r = parse_description(s->text, std::string(s->path));
      if (r.description) r.description->path = "shipped:" + std::string(s->name);
      return r;
    }
    std::vector<std::string> names;
    for (const auto& s : shipped_descriptions()) names.emplace_back(s.name);
    LoadResult r;
    std::string list;
    for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
    r.diagnostics.push_back(
        {Severity::error, SourceRef{std::string(spec), 0, 0},
         "no shipped description '" + std::string(spec) + "'" +
             toml_reader::did_you_mean(spec, names) + " (shipped: " + list +
             "; a file is named by a path with '/' or ending in .toml)"});
    return r;
  }
  std::filesystem::path p{std::string(spec)};
  if (p.is_relative() && !base_dir.empty()) p = std::filesystem::path(base_dir) / p;
  return load_description_file(p.string());
}

namespace {

template <class T, class Get>
std::shared_ptr<const T> shipped(std::string_view name, Get get) {
  const auto r = load_description(name);
  if (!r.ok()) {
    std::string why;
    for (const auto& d : r.diagnostics) why.append("\n").append(format_diagnostic(d));
    throw std::logic_error(
        std::string("shipped description '").append(name).append("' is invalid:").append(why));
  }
  auto p = get(*r.description);
  if (!p)
    throw std::logic_error(
        std::string("shipped description '").append(name).append("' is of another kind"));
  return p;
}

}  // namespace

std::shared_ptr<const TableMap> shipped_table(std::string_view name) {
  static std::mutex mu;
  static std::vector<std::pair<std::string, std::shared_ptr<const TableMap>>> cache;
  std::lock_guard lock(mu);
  for (const auto& [n, p] : cache)
    if (n == name) return p;
  auto p = shipped<TableMap>(name, [](const Description& d) { return d.table; });
  cache.emplace_back(std::string(name), p);
  return p;
}

std::shared_ptr<const FrameFormat> shipped_gyro(std::string_view name) {
  static std::mutex mu;
  static std::vector<std::pair<std::string, std::shared_ptr<const FrameFormat>>> cache;
  std::lock_guard lock(mu);
  for (const auto& [n, p] : cache)
    if (n == name) return p;
  auto p = shipped<FrameFormat>(name, [](const Description& d) { return d.gyro; });
  cache.emplace_back(std::string(name), p);
  return p;
}

}  // namespace fogrig::devices
