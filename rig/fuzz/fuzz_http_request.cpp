// libFuzzer target: the monitor's HTTP request handling on arbitrary bytes. The request goes
// through Beast's parser (what the server reads off the socket), then, when it parses, its target
// through the JSON API against a small database with one run (ids, ranges, percent-decoding,
// traversal checks, routing, decimation). Beyond "no crash / no UB / no hang": Api::get never
// throws, answers with a valid status, and never 2xx for a path that decodes to a traversal.
#include <unistd.h>
#include <boost/beast/core/error.hpp>
#include <boost/beast/http/parser.hpp>
#include <boost/beast/http/string_body.hpp>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>

#include "../serve/api.hpp"
#include "fogrig/rig/run_recorder.hpp"
#include "fogrig/rig/run_store.hpp"

namespace {

namespace store = fogrig::rig::store;
namespace http = boost::beast::http;

std::string make_database() {
  const auto dir =
      std::filesystem::temp_directory_path() / ("fogrig-fuzz-http-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "runs.db").string();
  std::filesystem::remove(path);
  store::RunStore db(path);
  store::NewRun nr;
  nr.plan_name = "fuzz";
  nr.plan_text = "name = \"fuzz\"\n";
  nr.gyro_rate_hz = 100.0;
  nr.step_count = 1;
  nr.filters.push_back({"ckf", "ckf", "{}", "live", ""});
  const auto run = db.create_run(nr);
  store::RunRecorder rec(db, run, {"ckf"});
  store::SegmentStart seg;
  seg.kind = "rest";
  const auto s = rec.begin_segment(seg);
  rec.mark_dwell_start(s, 0, 0);
  for (std::int64_t i = 0; i < 2000; ++i) {
    store::Sample x;
    x.sample_index = i;
    x.t_ns = i * 10'000'000;
    x.device_t_ns = x.t_ns;
    x.device_seq = static_cast<std::uint8_t>(i % 128);
    x.status = 0x77;
    x.rate_dps = 0.01 * std::sin(0.01 * static_cast<double>(i));
    x.temperature_c = 25.0;
    (void)rec.add_sample(x);
    (void)rec.add_filtered(0, {i, x.rate_dps, 0});
  }
  rec.mark_dwell_end(s, 2000, 2000 * 10'000'000LL);
  rec.end_segment(s, store::SegmentStatus::complete);
  rec.finish(store::RunStatus::completed);
  return path;
}

fogrig::rig::serve::Api& api() {
  static const std::string path = make_database();
  static fogrig::rig::serve::Api a(path);
  return a;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  auto& a = api();
  http::request_parser<http::string_body> parser;
  parser.body_limit(4096);  // as the server (monitor.cpp)
  parser.header_limit(16 * 1024);
  boost::beast::error_code ec;
  const std::size_t used = parser.put(boost::asio::buffer(data, size), ec);
  (void)used;
  std::string_view target;
  std::string owned;
  if (!ec && parser.is_header_done()) {
    owned = std::string(parser.get().target());
  } else {
    // Also the raw bytes as a target: what a client can put between "GET " and " HTTP/1.1".
    owned.assign(reinterpret_cast<const char*>(data), size);
  }
  target = owned;
  fogrig::rig::serve::Response r;
  try {
    r = a.get(target);
  } catch (...) {
    std::abort();  // Api::get must turn every error into a response
  }
  if (r.status < 200 || r.status > 599) std::abort();
  const auto q = target.find('?');
  const auto decoded = fogrig::rig::serve::percent_decode(target.substr(0, q));
  if (decoded && decoded->find("..") != std::string::npos && r.status < 300) std::abort();
  if (r.next_chunk) {
    for (int i = 0; i < 3; ++i)
      if (!r.next_chunk()) break;
  }
  return 0;
}
