#pragma once
// The two description loaders (private to devices/src): each fills its model from a parsed
// TOML tree and reports every problem to `rep`; nullptr when there were errors.
#include <memory>
#include <string>

#include "fogrig/devices/frame_format.hpp"
#include "fogrig/devices/table_map.hpp"
#include "fogrig/devices/toml_reader.hpp"

namespace fogrig::devices::detail {

[[nodiscard]] std::shared_ptr<TableMap> load_table_map(toml_reader::Reporter& rep,
                                                       const std::string& file,
                                                       const toml::table& root);
[[nodiscard]] std::shared_ptr<FrameFormat> load_frame_format(toml_reader::Reporter& rep,
                                                             const std::string& file,
                                                             const toml::table& root);

}  // namespace fogrig::devices::detail
