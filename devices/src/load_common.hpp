#pragma once
// Helpers shared by the table-map and frame-format loaders (private to devices/src): ranged
// integers, byte lists, units, and the fixed-or-by-setting values of frame fields. Every
// problem becomes a diagnostic at the key's position; nothing throws for bad input.
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "fogrig/devices/toml_reader.hpp"
#include "fogrig/devices/units.hpp"

namespace fogrig::devices::detail {

using toml_reader::did_you_mean;
using toml_reader::ref;
using toml_reader::Reporter;
using toml_reader::Section;
using toml_reader::Val;

/// "0x0106" for addresses in messages.
[[nodiscard]] std::string hex(std::uint64_t v, int digits = 4);

/// An integer in [lo, hi] (error naming the range otherwise).
std::optional<Val<std::int64_t>> int_in(Section& s, std::string_view key, std::int64_t lo,
                                        std::int64_t hi, bool required = false);
/// A number in [lo, hi]; `open_lo`: lo itself excluded.
std::optional<Val<double>> number_in(Section& s, std::string_view key, double lo, double hi,
                                     bool required = false, bool open_lo = false);
/// An array of byte values (0..255), 1..max_len of them.
std::optional<Val<std::vector<std::uint8_t>>> byte_list(Section& s, std::string_view key,
                                                        std::size_t max_len, bool required = false);
/// An array of strings.
std::optional<Val<std::vector<Val<std::string>>>> string_list(Section& s, std::string_view key,
                                                              bool required = false);
/// A unit by name (error with a suggestion from the unit table otherwise).
const Unit* unit_named(Reporter& rep, const SourceRef& at, const std::string& context,
                       const std::string& name);
/// The names of every unit of a dimension, for messages ("deg/s, rad/s, ...").
[[nodiscard]] std::string units_of(Dimension d);
/// Every key of a table, for "did you mean" among names the description itself defines.
[[nodiscard]] std::vector<std::string> keys_of(const toml::table& t);

/// The byte-name list of the first bytes ("FE 81 FF 55").
[[nodiscard]] std::string hex_bytes(const std::vector<std::uint8_t>& b);

}  // namespace fogrig::devices::detail
