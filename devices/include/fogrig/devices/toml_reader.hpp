#pragma once
/// Typed, position-aware reading of TOML tables (toml++): every getter records the key as known,
/// so unknown keys (typos) can be reported with a suggestion; every type error names the key and
/// its line and column. Shared by the device-description loader and the plan loader (rig/plan),
/// so both report problems the same way (FILE:LINE:COLUMN, "did you mean").
#include <toml++/toml.h>

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "fogrig/devices/diagnostics.hpp"

namespace fogrig::devices::toml_reader {

/// A value and where it was written.
template <class T>
struct Val {
  T v{};
  SourceRef where;
};

/// Collects diagnostics, in the order found.
class Reporter {
 public:
  void error(const SourceRef& at, std::string message) {
    diags_.push_back({Severity::error, at, std::move(message)});
  }
  void warning(const SourceRef& at, std::string message) {
    diags_.push_back({Severity::warning, at, std::move(message)});
  }
  [[nodiscard]] std::vector<Diagnostic>& diagnostics() noexcept { return diags_; }

 private:
  std::vector<Diagnostic> diags_;
};

[[nodiscard]] SourceRef ref(const toml::source_region& r, const std::string& fallback_file);
/// A number as the diagnostics print it: the shortest text that reads back the same.
[[nodiscard]] std::string num(double v);
[[nodiscard]] const char* type_name(const toml::node& n) noexcept;
/// Edit distance (optimal string alignment) between two keys.
[[nodiscard]] std::size_t edit_distance(std::string_view a, std::string_view b);
/// The closest of `candidates` to `word`, or "" when none is close enough.
[[nodiscard]] std::string suggest(std::string_view word,
                                  const std::vector<std::string>& candidates);
/// "; did you mean 'x'?" or "".
[[nodiscard]] std::string did_you_mean(std::string_view word,
                                       const std::vector<std::string>& candidates);

/// One TOML table read through typed getters; an optional fallback table (a device profile)
/// supplies keys the primary lacks. finish() reports keys no getter asked for.
class Section {
 public:
  Section(Reporter& rep, const std::string& file, const toml::table* primary, std::string context,
          const toml::table* fallback = nullptr);

  /// The node for `key` (primary first), or nullptr; records the key as known.
  const toml::node* node(std::string_view key);
  [[nodiscard]] bool has(std::string_view key);

  std::optional<Val<double>> number(std::string_view key, bool required = false);
  std::optional<Val<std::int64_t>> integer(std::string_view key, bool required = false);
  std::optional<Val<std::string>> string(std::string_view key, bool required = false);
  std::optional<Val<bool>> boolean(std::string_view key, bool required = false);
  /// A sub-table, or nullptr (error when present but not a table).
  const toml::table* table(std::string_view key, bool required = false);
  /// An array, or nullptr (error when present but not an array).
  const toml::array* array(std::string_view key, bool required = false);
  /// A string that must be one of `choices` (error with a suggestion otherwise).
  std::optional<Val<std::string>> choice(std::string_view key,
                                         const std::vector<std::string>& choices,
                                         bool required = false);
  /// [lo, hi] with lo < hi.
  std::optional<Val<std::pair<double, double>>> range(std::string_view key);

  /// Reports unknown keys (with "did you mean") in the primary and fallback tables.
  void finish();

  [[nodiscard]] const SourceRef& where() const noexcept { return where_; }
  [[nodiscard]] const std::string& context() const noexcept { return context_; }
  [[nodiscard]] SourceRef where_of(const toml::node& n) const { return ref(n.source(), file_); }
  /// Adds keys that are valid here although no getter read them (e.g. consumed elsewhere).
  void allow(std::string_view key) { known_.emplace_back(key); }
  /// The keys asked for so far (valid here), in the order asked.
  [[nodiscard]] const std::vector<std::string>& known() const noexcept { return known_; }

  Reporter& reporter() noexcept { return rep_; }

 private:
  void missing(std::string_view key);
  void type_error(std::string_view key, const toml::node& n, const char* expected);
  void unknown_in(const toml::table* t);

  Reporter& rep_;
  std::string file_;
  const toml::table* primary_;
  const toml::table* fallback_;
  std::string context_;
  SourceRef where_;
  std::vector<std::string> known_;
};

/// A number from an arbitrary node (array elements): int or float, finite.
std::optional<double> as_number(Reporter& rep, const std::string& file, const toml::node& n,
                                const std::string& what);

}  // namespace fogrig::devices::toml_reader
