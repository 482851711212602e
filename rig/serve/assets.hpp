#pragma once
// The page, embedded at build time (rig/serve/web, built by CMake with npm + esbuild into one
// HTML file with its JS and CSS inlined; see rig/serve/CMakeLists.txt).
#include <string_view>

namespace fogrig::rig::serve {

/// The page: the full monitor, or a placeholder when built with FOGRIG_WEB=OFF.
[[nodiscard]] std::string_view index_html() noexcept;
/// False when built with FOGRIG_WEB=OFF (no page: the API still works, reports cannot be made).
[[nodiscard]] bool have_page() noexcept;

/// Where the report inlines its data: the page reads it instead of calling the API.
inline constexpr std::string_view kDataMarker = "<!--FOGRIG_DATA-->";

}  // namespace fogrig::rig::serve
