#pragma once
// The plan loader reads TOML with the same position-aware reader as the device descriptions
// (devices/include/fogrig/devices/toml_reader.hpp), so both report problems alike.
#include "fogrig/devices/toml_reader.hpp"
#include "fogrig/rig/plan_loader.hpp"

namespace fogrig::rig::plan::detail {

using devices::toml_reader::as_number;
using devices::toml_reader::did_you_mean;
using devices::toml_reader::edit_distance;
using devices::toml_reader::ref;
using devices::toml_reader::Reporter;
using devices::toml_reader::Section;
using devices::toml_reader::suggest;
using devices::toml_reader::type_name;
using devices::toml_reader::Val;
using devices::toml_reader::num;

}  // namespace fogrig::rig::plan::detail
