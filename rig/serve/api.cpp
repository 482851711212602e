#include "api.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <system_error>
#include <vector>

#include "../cli/store_options.hpp"
#include "fogrig/drivers/input_checks.hpp"

#if __has_include("fogrig/rig/run_analysis.hpp")
#include "fogrig/rig/run_analysis.hpp"
#define FOGRIG_HAVE_RUN_ANALYSIS 1
#endif

namespace fogrig::rig::serve {
namespace {

using ojson = nlohmann::ordered_json;

/// Thrown inside the API for a request that is wrong; becomes a 4xx.
struct BadRequest {
  unsigned status;
  std::string message;
  std::string parameter = {};  ///< the query parameter at fault, if any
};

std::optional<std::int64_t> parse_id(std::string_view s) {
  if (s.empty() || s.size() > 18) return std::nullopt;
  std::int64_t v = 0;
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc{} || p != s.data() + s.size() || v <= 0) return std::nullopt;
  return v;
}

// A time in seconds since the run start (from=, to=): a finite decimal number >= 0, as
// input::parse_number reads it (1e-400 is 0; 1e400, nan and inf are refused).
double parse_time_s(const std::string& key, std::string_view s) {
  const auto n = input::parse_number(s);
  if (!n.ok())
    throw BadRequest{400,
                     "query parameter " + key + ": " + input::describe(n.error) + ": '" +
                         std::string(s) + "'",
                     key};
  if (n.value < 0.0)
    throw BadRequest{400, "query parameter " + key + ": must be >= 0 s (seconds since the run "
                              "start), got '" + std::string(s) + "'",
                     key};
  return n.value;
}

// Seconds since the run start as int64 nanoseconds, saturating: any time past the int64 range
// is after every sample (a run does not last 292 years), never an out-of-range conversion.
std::int64_t time_ns(double s) {
  if (!(s < kMaxSampleTimeS)) return std::numeric_limits<std::int64_t>::max() - 1;
  return std::llround(s * 1e9);
}

std::map<std::string, std::string> parse_query(std::string_view q,
                                               std::initializer_list<std::string_view> allowed) {
  std::map<std::string, std::string> out;
  while (!q.empty()) {
    const auto amp = q.find('&');
    const std::string_view part = q.substr(0, amp);
    q = amp == std::string_view::npos ? std::string_view{} : q.substr(amp + 1);
    if (part.empty()) continue;
    const auto eq = part.find('=');
    const auto key = percent_decode(part.substr(0, eq), true);
    const auto value = percent_decode(
        eq == std::string_view::npos ? std::string_view{} : part.substr(eq + 1), true);
    if (!key || !value) throw BadRequest{400, "malformed query string"};
    bool ok = false;
    for (const auto a : allowed) ok = ok || a == *key;
    if (!ok) throw BadRequest{400, "unknown query parameter '" + *key + "'", *key};
    if (out.count(*key))
      throw BadRequest{400, "query parameter '" + *key + "' given twice", *key};
    out[*key] = *value;
  }
  return out;
}

std::vector<std::string_view> split_path(std::string_view p) {
  std::vector<std::string_view> parts;
  while (!p.empty()) {
    if (p.front() == '/') {
      p.remove_prefix(1);
      continue;
    }
    const auto slash = p.find('/');
    parts.push_back(p.substr(0, slash));
    p = slash == std::string_view::npos ? std::string_view{} : p.substr(slash);
  }
  return parts;
}

ojson nullable(double v) {
  return std::isfinite(v) ? ojson(v) : ojson(nullptr);
}

std::string csv_number(double v) {
  if (!std::isfinite(v)) return {};
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

}  // namespace

Response error_response(unsigned status, const std::string& message,
                        const std::string& parameter) {
  Response r;
  r.status = status;
  ojson j{{"error", message}, {"status", status}};
  if (!parameter.empty()) j["parameter"] = parameter;
  r.body = j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  return r;
}

std::optional<std::string> percent_decode(std::string_view s, bool form) {
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    char c = s[i];
    if (c == '%') {
      if (i + 2 >= s.size()) return std::nullopt;
      unsigned v = 0;
      const auto [p, ec] = std::from_chars(s.data() + i + 1, s.data() + i + 3, v, 16);
      if (ec != std::errc{} || p != s.data() + i + 3) return std::nullopt;
      c = static_cast<char>(v);
      i += 2;
    } else if (c == '+' && form) {
      c = ' ';
    }
    if (c == '\0') return std::nullopt;
    out.push_back(c);
  }
  return out;
}

bool safe_path(std::string_view p) {
  if (p.empty() || p.front() != '/') return false;
  if (p.find('\\') != std::string_view::npos || p.find('\0') != std::string_view::npos ||
      p.find("//") != std::string_view::npos)
    return false;
  for (const auto part : split_path(p))
    if (part == ".." || part == ".") return false;
  return true;
}

Api::Api(std::string db_path) : db_path_(std::move(db_path)) {}
Api::~Api() = default;

store::RunStore& Api::db() {
  if (!store_) {
    // Read-only: the monitor never creates, migrates or checkpoints the database it shows.
    store_ = std::make_unique<store::RunStore>(db_path_, store::RunStore::Open::read_only);
    store_->set_abort_flag(&abort_);
  }
  return *store_;
}

// Every body is dumped with invalid UTF-8 replaced (U+FFFD), never thrown: request paths and
// query values echoed in errors, and text from the store, are not guaranteed UTF-8 (found by
// fuzz_http_request).
Response Api::get(std::string_view target) {
  const auto qpos = target.find('?');
  const auto raw_path = target.substr(0, qpos);
  const auto query = qpos == std::string_view::npos ? std::string_view{} : target.substr(qpos + 1);
  const auto path = percent_decode(raw_path);
  if (!path || !safe_path(*path)) return error_response(400, "malformed or unsafe path");
  try {
    return route(*path, query);
  } catch (const BadRequest& e) {
    return error_response(e.status, e.message, e.parameter);
  } catch (const std::system_error& e) {
    if (e.code() == store::store_errc::unknown_run) return error_response(404, e.what());
    if (e.code() == store::store_errc::missing_database)
      return error_response(503, "no run database at " + db_path_ + " (yet)");
    if (e.code() == store::store_errc::not_a_run_database ||
        e.code() == store::store_errc::schema_too_new)
      return error_response(503, e.what());
    return error_response(500, e.what());
#ifdef FOGRIG_HAVE_RUN_ANALYSIS
  } catch (const analysis::AnalysisError& e) {
    return error_response(e.kind() == analysis::AnalysisError::Kind::bad_request ? 400 : 422,
                          e.what());
#endif
  } catch (const std::exception& e) {
    return error_response(500, e.what());
  }
}

Response Api::route(std::string_view path, std::string_view query) {
  const auto parts = split_path(path);
  Response r;
  if (parts.size() >= 2 && parts[0] == "api" && parts[1] == "runs") {
    if (parts.size() == 2) {
      parse_query(query, {});
      r.body = runs_json().dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
      return r;
    }
    const auto id = parse_id(parts[2]);
    if (!id) throw BadRequest{400, "bad run id '" + std::string(parts[2]) + "'"};
    if (!db().has_run(*id)) throw BadRequest{404, "unknown run " + std::to_string(*id)};
    if (parts.size() == 3) {
      parse_query(query, {});
      r.body = run_json(*id).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
      return r;
    }
    if (parts.size() == 4) {
      const auto what = parts[3];
      if (what == "samples") {
        const auto q = parse_query(query, {"from", "to", "max_points"});
        std::optional<double> from, to;
        std::int64_t max_points = kDefaultMaxPoints;
        if (q.count("from")) from = parse_time_s("from", q.at("from"));
        if (q.count("to")) to = parse_time_s("to", q.at("to"));
        if (q.count("max_points")) {
          const auto mp = parse_id(q.at("max_points"));
          if (!mp || *mp < 2 || *mp > kMaxMaxPoints)
            throw BadRequest{
                400,
                "query parameter max_points: must be an integer in [2, " +
                    std::to_string(kMaxMaxPoints) + "], got '" + q.at("max_points") + "'",
                "max_points"};
          max_points = *mp;
        }
        if (from && to && *to < *from)
          throw BadRequest{400, "query parameter to: " + q.at("to") + " s is before from = " +
                                    q.at("from") + " s",
                           "to"};
        r.body = samples_json(*id, from, to, max_points)
                     .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
        return r;
      }
      if (what == "samples.csv") {
        parse_query(query, {});
        return samples_csv(*id);
      }
      if (what == "allan" || what == "segments" || what == "calibration") {
        parse_query(query, {});
        auto j = analysis_json(*id, what);
        if (!j) throw BadRequest{501, "fogrig was built without the run analysis"};
        r.body = j->dump();
        return r;
      }
    }
  }
  throw BadRequest{404, "no such endpoint: " + std::string(path)};
}

ojson Api::runs_json() {
  ojson a = ojson::array();
  for (const auto& r : db().list_runs()) a.push_back(ojson(cli::run_json(r, false)));
  return ojson{{"runs", a}};
}

ojson Api::run_json(store::RunId run) {
  return ojson(cli::run_detail_json(db(), run));  // what `fogrig show RUN --json` prints
}

ojson Api::samples_json(store::RunId run, std::optional<double> from_s, std::optional<double> to_s,
                        std::int64_t max_points) {
  auto& s = db();
  ojson j;
  j["run_id"] = run;
  j["max_points"] = max_points;
  const auto last_index = s.last_sample_index(run);
  std::int64_t first = 0, last = -1;
  if (last_index) {
    last = *last_index;
    if (from_s) {
      const auto i = s.first_sample_at(run, time_ns(*from_s));
      first = i ? *i : last + 1;
    }
    if (to_s) {
      // last sample with t <= to: one before the first one after it
      const auto i = s.first_sample_at(run, time_ns(*to_s) + 1);
      if (i) last = *i - 1;
    }
  }
  const std::int64_t n = std::max<std::int64_t>(0, last - first + 1);
  const std::int64_t w = std::max<std::int64_t>(1, (n + max_points - 1) / max_points);
  j["first_index"] = first;
  j["last_index"] = last;
  j["bucket_samples"] = w;
  j["decimated"] = w > 1;
  ojson t = ojson::array(), dev = ojson::array(), mn = ojson::array(), mx = ojson::array(),
        me = ojson::array();
  std::vector<std::int64_t> buckets;
  if (n > 0) {
    const cli::DeviceClock clock(s, run);
    const auto e = s.sample_envelope(run, {first, last}, w);
    buckets = e.bucket;
    for (std::size_t k = 0; k < e.size(); ++k) {
      t.push_back(static_cast<double>(e.t_ns[k]) / 1e9);
      dev.push_back(clock.of(e.device_t_ns[k]));
      mn.push_back(nullable(e.min[k]));
      mx.push_back(nullable(e.max[k]));
      me.push_back(nullable(e.mean[k]));
    }
  }
  j["points"] = buckets.size();
  j["t_s"] = t;           // host time of each bucket's first sample (from/to select on it)
  j["device_t_s"] = dev;  // device time of the same sample: what the report's x axis shows
  j["raw"] = ojson{{"min", mn}, {"max", mx}, {"mean", me}};
  ojson filters = ojson::object();
  for (const auto& f : s.filters(run)) {
    ojson fmn = ojson::array(), fmx = ojson::array(), fme = ojson::array();
    if (n > 0) {
      const auto e = s.filtered_envelope(run, f.filter, {first, last}, w);
      std::size_t k = 0;
      for (const auto b : buckets) {  // align on the raw buckets; null where the filter has none
        while (k < e.size() && e.bucket[k] < b) ++k;
        const bool has = k < e.size() && e.bucket[k] == b;
        fmn.push_back(has ? nullable(e.min[k]) : ojson(nullptr));
        fmx.push_back(has ? nullable(e.max[k]) : ojson(nullptr));
        fme.push_back(has ? nullable(e.mean[k]) : ojson(nullptr));
      }
    }
    filters[f.filter] = ojson{{"min", fmn}, {"max", fmx}, {"mean", fme}};
  }
  j["filters"] = filters;
  return j;
}

std::optional<ojson> Api::analysis_json(store::RunId run, std::string_view what) {
#ifdef FOGRIG_HAVE_RUN_ANALYSIS
  auto& s = db();
  if (what == "allan") return analysis::allan_json(s, run, {});
  if (what == "segments") return analysis::segments_json(s, run, {});
  const store::RunId runs[] = {run};
  return analysis::calibration_json(s, runs, {});
#else
  (void)run;
  (void)what;
  return std::nullopt;
#endif
}

Response Api::samples_csv(store::RunId run) {
  auto& s = db();
  const auto filters = s.filters(run);
  const auto last = s.last_sample_index(run).value_or(-1);
  Response r;
  r.content_type = "text/csv; charset=utf-8";
  r.content_disposition = "attachment; filename=\"run-" + std::to_string(run) + "-samples.csv\"";
  struct State {
    std::int64_t next = 0;
    bool header = true;
  };
  auto st = std::make_shared<State>();
  std::vector<std::string> labels;
  for (const auto& f : filters) labels.push_back(f.filter);
  r.next_chunk = [this, run, last, st, labels]() -> std::optional<std::string> {
    std::string out;
    if (st->header) {
      st->header = false;
      out = "sample_index,t_s,rate_dps,temperature_c,valid,suspect";
      for (const auto& l : labels) out += "," + l;
      out += "\n";
      return out;
    }
    if (st->next > last) return std::nullopt;
    constexpr std::int64_t kChunk = 20000;  // rows per piece: bounded memory per request
    const store::SampleRange range{st->next, std::min(last, st->next + kChunk - 1)};
    st->next = range.last + 1;
    auto& db = this->db();
    const auto c = db.samples(run, range);
    std::vector<store::FilteredColumns> fc;
    std::vector<std::size_t> pos(labels.size(), 0);
    for (const auto& l : labels) fc.push_back(db.filtered(run, l, range));
    char buf[160];
    for (std::size_t i = 0; i < c.size(); ++i) {
      std::snprintf(buf, sizeof buf, "%lld,%.9f,%s,%s,%d,%d",
                    static_cast<long long>(c.sample_index[i]), static_cast<double>(c.t_ns[i]) / 1e9,
                    csv_number(c.rate_dps[i]).c_str(), csv_number(c.temperature_c[i]).c_str(),
                    (c.status[i] & 0x04) ? 1 : 0, static_cast<int>(c.suspect[i]));
      out += buf;
      for (std::size_t f = 0; f < fc.size(); ++f) {
        auto& k = pos[f];
        while (k < fc[f].size() && fc[f].sample_index[k] < c.sample_index[i]) ++k;
        out += ',';
        if (k < fc[f].size() && fc[f].sample_index[k] == c.sample_index[i])
          out += csv_number(fc[f].value[k]);
      }
      out += '\n';
    }
    return out;
  };
  return r;
}

}  // namespace fogrig::rig::serve
