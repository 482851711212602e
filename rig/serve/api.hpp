#pragma once
// The monitor's read-only JSON API (docs/monitor.md), independent of the network: a request
// target in, a response out. The Beast server (monitor.cpp) and the report (report.cpp) call it;
// the tests call it directly as well as over HTTP.
#include <nlohmann/json.hpp>

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "fogrig/rig/run_store.hpp"

namespace fogrig::rig::serve {

struct Response {
  unsigned status = 200;
  std::string content_type = "application/json";
  std::string body;
  /// Set for streamed bodies (CSV): called repeatedly on the API thread, returns the next piece
  /// or nullopt at the end; `body` is then ignored.
  std::function<std::optional<std::string>()> next_chunk;
  std::string content_disposition;  ///< e.g. attachment; filename="run-1-samples.csv"
};

/// A JSON error response {"error": message, "status": status}, plus "parameter": the query
/// parameter at fault when there is one.
[[nodiscard]] Response error_response(unsigned status, const std::string& message,
                                      const std::string& parameter = {});

/// Decodes %XX (RFC 3986 §2.1); nullopt for a malformed escape or a decoded NUL. '+' is a
/// space only in a query string of form encoding (`form`, HTML 4.01 §17.13.4), never in a path
/// (RFC 3986: '+' is an ordinary sub-delimiter there).
[[nodiscard]] std::optional<std::string> percent_decode(std::string_view s, bool form = false);

/// True when the decoded path is one the server may look at: absolute, no "..", no backslash,
/// no NUL, no "//".
[[nodiscard]] bool safe_path(std::string_view decoded);

/// /samples?from=&to=: seconds since the run start, finite and >= 0; a time beyond the last
/// sample (up to the double range) means "after every sample". Times are compared in int64
/// nanoseconds, which end at this many seconds (292 years): later ones saturate there.
inline constexpr double kMaxSampleTimeS = 9.2e9;

/// Default and bounds of /samples?max_points=.
inline constexpr std::int64_t kDefaultMaxPoints = 2000;
inline constexpr std::int64_t kMaxMaxPoints = 100000;

class Api {
 public:
  /// `db_path` is opened read-only on first use (it may not exist when the server starts).
  explicit Api(std::string db_path);
  ~Api();
  /// Answers GET `target` (path and query, percent-encoded as received) for /api/...;
  /// 404 for anything else. Never throws: errors become 4xx/5xx JSON responses.
  [[nodiscard]] Response get(std::string_view target);

  // The pieces, for the report (throw store errors; ids and ranges already checked).
  [[nodiscard]] nlohmann::ordered_json runs_json();
  [[nodiscard]] nlohmann::ordered_json run_json(store::RunId run);
  /// from_s/to_s: seconds since the run start (host clock), inclusive.
  [[nodiscard]] nlohmann::ordered_json samples_json(store::RunId run, std::optional<double> from_s,
                                                    std::optional<double> to_s,
                                                    std::int64_t max_points);
  /// The run analysis (allan, segments, calibration); nullopt when fogrig was built without it.
  [[nodiscard]] std::optional<nlohmann::ordered_json> analysis_json(store::RunId run,
                                                                    std::string_view what);
  store::RunStore& db();
  /// Makes the queries of the request this Api runs now (on another thread) fail soon (a 500
  /// the caller drops), until clear_interrupt(); safe from any thread while the Api exists.
  /// For the monitor's request cancellation (api_pool.hpp).
  void interrupt() noexcept { abort_.store(true, std::memory_order_relaxed); }
  void clear_interrupt() noexcept { abort_.store(false, std::memory_order_relaxed); }

 private:
  Response route(std::string_view path, std::string_view query);
  Response samples_csv(store::RunId run);
  std::string db_path_;
  std::atomic<bool> abort_{false};  ///< the store's abort flag (RunStore::set_abort_flag)
  std::unique_ptr<store::RunStore> store_;
};

}  // namespace fogrig::rig::serve
