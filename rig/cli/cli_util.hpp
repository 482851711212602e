#pragma once
// Small helpers several subcommands share. One definition each, in namespace fogrig::cli (not
// copies in anonymous namespaces), so that the cli/ sources also compile as one unity batch.
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string_view>

#include "fogrig/rig/run_views.hpp"

namespace fogrig::cli {

struct FileCloser {
  void operator()(std::FILE* f) const noexcept { std::fclose(f); }
};
/// A FILE* that is closed when it goes out of scope.
using FilePtr = std::unique_ptr<std::FILE, FileCloser>;

/// `s` without leading blanks and trailing blanks or CR (CSV fields, CRLF lines).
inline std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}

using rig::analysis::or_null;  // the value, or JSON null when there is none
template <class T>
nlohmann::ordered_json ordered_or_null(const std::optional<T>& v) {
  return v ? nlohmann::ordered_json(*v) : nlohmann::ordered_json(nullptr);
}

}  // namespace fogrig::cli
