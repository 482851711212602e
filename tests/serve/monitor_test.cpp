// The Monitor over the wire: HTTP (page, API, read-only, traversal, chunked CSV) and the
// WebSocket /api/live fed by synthetic LiveSink calls, including a client that stops reading:
// its bounded queue drops the oldest updates and neither the producer nor the other clients wait.
#include <utility>  // before Asio: GCC 12 + C++20

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "monitor_client.hpp"
#include "process.hpp"

using fogrig::test::bin;
using fogrig::test::run;
using fogrig::test::TempDir;
using namespace fogrig::test::monitor;  // NOLINT: the wire helpers

namespace {

std::string demo_db(TempDir& d) {
  const auto db = d.file("runs.db");
  const auto r = run({bin("fogrig-make-run"), "--db", db});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return db;
}

}  // namespace

TEST(Monitor, ServesThePageAndTheApiReadOnly) {
  TempDir d;
  const auto db = demo_db(d);
  Served s(db);
  const auto page = request(s.port(), http::verb::get, "/");
  EXPECT_EQ(page.status, 200U);
  EXPECT_EQ(page.content_type, "text/html; charset=utf-8");
  EXPECT_NE(page.body.find("fogrig"), std::string::npos);
  EXPECT_EQ(request(s.port(), http::verb::get, "/index.html").body, page.body);
  const auto runs = request(s.port(), http::verb::get, "/api/runs");
  EXPECT_EQ(runs.status, 200U);
  EXPECT_EQ(json::parse(runs.body)["runs"].size(), 1U);
  for (const auto verb :
       {http::verb::post, http::verb::put, http::verb::delete_, http::verb::patch}) {
    const auto r = request(s.port(), verb, "/api/runs");
    EXPECT_EQ(r.status, 405U) << http::to_string(verb);
    EXPECT_TRUE(json::parse(r.body).contains("error"));
  }
  EXPECT_EQ(request(s.port(), http::verb::get, "/api/runs/42").status, 404U);
  EXPECT_EQ(request(s.port(), http::verb::get, "/etc/passwd").status, 404U);
  EXPECT_EQ(request(s.port(), http::verb::get, "/api/live").status, 426U);
  // Traversal as a browser would never send it: raw on the wire.
  for (const char* t : {"/../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd", "/api/runs/1/..%2f..%2f",
                        "/static/..%5c..%5cwin.ini", "/%2E%2E%2F"}) {
    const auto r =
        raw_request(s.port(), std::string("GET ") + t +
                                  " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n");
    EXPECT_EQ(r.status, 400U) << t;
    EXPECT_EQ(r.content_type, "application/json") << t;
  }
  const auto bad = raw_request(s.port(), "BLAH\r\n\r\n");
  EXPECT_EQ(bad.status, 400U);
  const auto csv = request(s.port(), http::verb::get, "/api/runs/1/samples.csv");
  EXPECT_EQ(csv.status, 200U);
  EXPECT_TRUE(csv.chunked);
  EXPECT_EQ(csv.content_type, "text/csv; charset=utf-8");
  EXPECT_GT(std::count(csv.body.begin(), csv.body.end(), '\n'), 500);
  EXPECT_GE(s.stats().http_requests, 10U);
}

TEST(Monitor, LiveStreamCarriesSamplesTableProgressCountersEvents) {
  TempDir d;
  Served s(d.file("none.db"));
  WsClient c(s.port());
  const auto hello = c.read();
  EXPECT_EQ(hello["type"], "snapshot");
  EXPECT_EQ(hello["status"], "idle");
  EXPECT_TRUE(hello["run"].is_null());
  s.on_io([&] { start_run(s.monitor()); });
  // The run start makes a fresh snapshot; later data comes as updates.
  const json snap = c.read_run_snapshot();
  EXPECT_EQ(snap["run"]["run_id"], 7);
  EXPECT_EQ(snap["run"]["filters"], json({"ckf", "dfakf"}));
  EXPECT_EQ(snap["bucket_samples"], 1);
  EXPECT_EQ(snap["status"], "running");
  s.on_io([&] {
    feed(s.monitor(), 0, 200);
    const rig::LiveAxis axes[] = {
        {1, "RATE", 10.0, 12.5, 0x0005, "ENABLED|AT_RATE", "NONE"},
        {2, "POSITION", 0.0, 90.0, 0x0009, "ENABLED|IN_POSITION", "NONE"}};
    s.monitor().on_table(axes);
    rig::LiveProgress p;
    p.step_index = 1;
    p.step_count = 3;
    p.step = "rate axis 1 +10 deg/s";
    p.phase = "dwell";
    p.run_left_s = 12.0;
    s.monitor().on_progress(p);
    rig::LiveCounters k;
    k.crc_errors = 3;
    s.monitor().on_counters(k);
    s.monitor().on_event({1.5, "GAP", "warning", "4 frames missing"});
  });
  json u = c.read();
  ASSERT_EQ(u["type"], "update");
  EXPECT_EQ(u["status"], "running");
  ASSERT_EQ(u["raw"]["b"].size(), 200U);
  EXPECT_EQ(u["raw"]["b"][199], 199);
  EXPECT_DOUBLE_EQ(u["raw"]["t_s"][100].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(u["raw"]["cmd"][0].get<double>(), 10.0);
  // The gyro temperature, a bucket mean (one sample per bucket here), for the live chart.
  ASSERT_EQ(u["raw"]["temp_c"].size(), 200U);
  EXPECT_NEAR(u["raw"]["temp_c"][3].get<double>(), 25.03, 1e-12);
  ASSERT_EQ(u["filtered"]["dfakf"]["mean"].size(), 200U);
  EXPECT_DOUBLE_EQ(u["filtered"]["dfakf"]["mean"][3].get<double>(), 10.5);
  EXPECT_EQ(u["filtered"]["dfakf"]["flag"][50], 1);
  ASSERT_EQ(u["table"].size(), 2U);
  EXPECT_EQ(u["table"][0]["mode"], "RATE");
  EXPECT_TRUE(u["table"][0]["at_rate"].get<bool>());
  EXPECT_FALSE(u["table"][1]["at_rate"].get<bool>());
  EXPECT_EQ(u["progress"]["step"], "rate axis 1 +10 deg/s");
  EXPECT_EQ(u["counters"]["crc_errors"], 3);
  ASSERT_EQ(u["events"].size(), 1U);
  EXPECT_EQ(u["events"][0]["kind"], "GAP");
  // A client that connects now gets the history.
  WsClient late(s.port());
  const auto h = late.read();
  EXPECT_EQ(h["type"], "snapshot");
  EXPECT_EQ(h["raw"]["b"].size(), 200U);
  EXPECT_EQ(h["table"].size(), 2U);
  EXPECT_EQ(h["events"].size(), 1U);
  s.on_io([&] { s.monitor().on_run_finished("aborted", "operator stop"); });
  u = c.read();
  EXPECT_EQ(u["status"], "aborted");
  EXPECT_EQ(u["reason"], "operator stop");
}

// An accelerated run is bucketed per wall second: 100 Hz at speed 100 is 10 000 samples per wall
// second, 100 per bucket, so the history and the updates stay at ~100 buckets/s.
TEST(Monitor, AcceleratedRunsAreBucketedPerWallSecond) {
  TempDir d;
  Served s(d.file("none.db"));
  WsClient c(s.port());
  (void)c.read();
  s.on_io([&] { start_run(s.monitor(), 100.0, 100.0); });
  const json snap = c.read_run_snapshot();
  EXPECT_EQ(snap["bucket_samples"], 100);
  EXPECT_EQ(snap["run"]["speed"], 100.0);
  s.on_io([&] {
    for (std::uint64_t i = 0; i < 10000; ++i)
      s.monitor().on_sample({i, static_cast<double>(i) / 10000.0, 1.0, 0.0, true, 0.0});
  });
  json u = c.read();
  while (u["type"] != "update") u = c.read();
  EXPECT_EQ(u["raw"]["b"].size(), 100U);
}

TEST(Monitor, LiveDecimatesToMinMaxBuckets) {
  TempDir d;
  Served s(d.file("none.db"));
  WsClient c(s.port());
  (void)c.read();
  s.on_io([&] { start_run(s.monitor(), 1000.0); });  // 1 kHz, 100 buckets/s: 10 per bucket
  EXPECT_EQ(c.read_run_snapshot()["bucket_samples"], 10);
  s.on_io([&] {
    for (std::uint64_t i = 0; i < 1000; ++i)
      s.monitor().on_sample(
          {i, static_cast<double>(i) / 1000.0, static_cast<double>(i % 10), 0.0, true, 0.0});
  });
  json u = c.read();
  while (u["type"] != "update") u = c.read();
  EXPECT_EQ(u["raw"]["b"].size(), 100U);
  EXPECT_DOUBLE_EQ(u["raw"]["min"][5].get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(u["raw"]["max"][5].get<double>(), 9.0);
  EXPECT_DOUBLE_EQ(u["raw"]["mean"][5].get<double>(), 4.5);
  EXPECT_DOUBLE_EQ(u["raw"]["t_s"][5].get<double>(), 0.05);
}

TEST(Monitor, AStalledClientDropsOldestAndBlocksNobody) {
  TempDir d;
  Served s(d.file("none.db"), /*queue=*/4);
  WsClient stalled(s.port(), /*rcvbuf=*/4096);  // never read after the handshake
  WsClient reader(s.port());
  (void)reader.read();
  s.on_io([&] { start_run(s.monitor()); });
  (void)reader.read_run_snapshot();
  std::uint64_t next = 0;
  std::int64_t last_b = -1;
  // Big updates (2000 buckets of ~100 bytes each) fill the stalled client's socket buffers within
  // a few periods; the producer keeps feeding, the reader keeps receiving the newest data.
  int rounds = 0;
  for (; rounds < 80 && (rounds < 5 || s.stats().messages_dropped == 0); ++rounds) {
    const int round = rounds;
    s.on_io([&] { feed(s.monitor(), next, 2000); });
    next += 2000;
    for (;;) {
      const auto u = reader.read();
      if (u["type"] == "update" && !u["raw"]["b"].empty()) {
        last_b = u["raw"]["b"].back().get<std::int64_t>();
        break;
      }
    }
    EXPECT_EQ(last_b, static_cast<std::int64_t>(next) - 1) << "round " << round;
  }
  const auto st = s.stats();
  EXPECT_GT(st.messages_dropped, 0U);
  EXPECT_EQ(st.clients, 2U);
}

TEST(Monitor, RejectsBadListenAddresses) {
  net::io_context io;
  rig::MonitorOptions o;
  for (const char* bad :
       {"nonsense", "127.0.0.1", "127.0.0.1:99999", "host.example:80", "[::1]80"}) {
    o.listen = bad;
    EXPECT_THROW(rig::Monitor(io, o), std::invalid_argument) << bad;
  }
  o.listen = "127.0.0.1:0";
  rig::Monitor a(io, o);
  o.listen = "127.0.0.1:" + std::to_string(a.port());
  EXPECT_THROW(rig::Monitor(io, o), std::system_error);
}
