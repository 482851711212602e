#pragma once
/// Filters by name. The registry names are a contract shared by the rig (plans, the
/// filtered_samples table), `fogrig filter --filters` and the tests.
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "fogrig/filters/filter.hpp"
#include "fogrig/filters/params.hpp"

namespace fogrig::filters {

/// "ckf", "rwe-akfg", "dmkf", "dmakf", "dfakf", "cskf", in this order (the paper's five, then the
/// rig's command-scheduled KF).
[[nodiscard]] std::span<const std::string_view> filter_names() noexcept;

/// The registry name of a kind, and the paper's name ("AMA-RWE-DFAKF").
[[nodiscard]] std::string_view filter_name(FilterKind kind) noexcept;
[[nodiscard]] std::string_view paper_name(FilterKind kind) noexcept;

/// What the filter is (and is not), in a few sentences for users: the report page, `--help`.
[[nodiscard]] std::string_view filter_description(FilterKind kind) noexcept;

/// The kind of a registry name, or nullopt.
[[nodiscard]] std::optional<FilterKind> parse_filter_name(std::string_view name) noexcept;

/// "ckf, rwe-akfg, dmkf, dmakf, dfakf, cskf" (for messages).
[[nodiscard]] std::string filter_names_list();

/// Creates a filter. Throws ParamError: key "filter" for an unknown name (the message lists the
/// valid ones), or the key of an invalid parameter.
[[nodiscard]] std::unique_ptr<Filter> make_filter(std::string_view name, const FilterParams& p);

/// Same, with parameters from a key/value map on top of `base` (see params_from_map).
[[nodiscard]] std::unique_ptr<Filter> make_filter(std::string_view name,
                                                  const std::map<std::string, std::string>& kv,
                                                  const FilterParams& base = {});

}  // namespace fogrig::filters
