// `fogrig report`: the page with one run's data inlined, so the file opens without a server.
#include <stdexcept>
#include <string>

#include "api.hpp"
#include "assets.hpp"
#include "fogrig/rig/monitor.hpp"

namespace fogrig::rig {

namespace {
/// JSON inside <script>: "</script>" or "<!--" in a string must not end or confuse the element;
/// "<" only ever occurs inside JSON strings, where \u003c means the same.
std::string script_safe(const std::string& json) {
  std::string out;
  out.reserve(json.size());
  for (const char c : json) {
    if (c == '<')
      out += "\\u003c";
    else
      out += c;
  }
  return out;
}

nlohmann::ordered_json analysis_or_error(serve::Api& api, store::RunId run, const char* what) {
  try {
    auto j = api.analysis_json(run, what);
    if (!j) return {{"error", "fogrig was built without the run analysis"}};
    return *j;
  } catch (const std::exception& e) {
    return {{"error", e.what()}};  // e.g. a run too short for a calibration: the rest still shows
  }
}
}  // namespace

std::string report_html(const std::string& db_path, std::int64_t run_id) {
  if (!serve::have_page())
    throw std::runtime_error("fogrig was built without the web page (FOGRIG_WEB=OFF): no report");
  serve::Api api(db_path);
  nlohmann::ordered_json data;
  data["mode"] = "report";
  data["run_id"] = run_id;
  data["generated_at"] = store::utc_now_iso();
  data["run"] = api.run_json(run_id);  // throws unknown_run first
  data["samples"] = api.samples_json(run_id, std::nullopt, std::nullopt, 4000);
  data["allan"] = analysis_or_error(api, run_id, "allan");
  data["segments"] = analysis_or_error(api, run_id, "segments");
  data["calibration"] = analysis_or_error(api, run_id, "calibration");
  std::string page(serve::index_html());
  const auto at = page.find(serve::kDataMarker);
  if (at == std::string::npos) throw std::runtime_error("the embedded page has no data marker");
  page.replace(
      at, serve::kDataMarker.size(),
      "<script id=\"fogrig-data\" type=\"application/json\">" +
          script_safe(data.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace)) +
          "</script>");
  return page;
}

}  // namespace fogrig::rig
