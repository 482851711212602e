// The monitor must never disturb the acquisition (issue 15 §4; docs/monitor.md, "Limits"):
// Host / Origin refusals (DNS rebinding, cross-site WebSocket hijacking), the WebSocket read
// limit, the connection cap under a flood, accept back-off at EMFILE (fogrig serve with its fd
// limit lowered: CPU time and accept attempts), big API requests that cannot starve small ones,
// the bounded request queue, work dropped for clients that have gone, a producer that never
// waits on a stalled server, and `fogrig run --monitor` exiting promptly with busy clients.
#include <utility>  // before Asio: GCC 12 + C++20

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "monitor_client.hpp"
#include "process.hpp"

using fogrig::test::bin;
using fogrig::test::Child;
using fogrig::test::run;
using fogrig::test::TempDir;
using namespace fogrig::test::monitor;  // NOLINT: the wire helpers
using namespace std::chrono_literals;

namespace {

rig::MonitorOptions options(const std::string& db) {
  rig::MonitorOptions o;
  o.listen = "127.0.0.1:0";
  o.db_path = db;
  o.thread_nice = 0;  // the test host is shared: measure the limits, not the scheduler
  return o;
}

/// Waits (bounded) until cond() holds; false on timeout.
template <class F>
bool eventually(F cond, std::chrono::milliseconds limit = 20s) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (!cond()) {
    if (std::chrono::steady_clock::now() > end) return false;
    std::this_thread::sleep_for(5ms);
  }
  return true;
}

std::uint16_t port_of(const std::string& url) {  // "http://127.0.0.1:PORT/"
  const auto colon = url.rfind(':');
  return static_cast<std::uint16_t>(std::stoi(url.substr(colon + 1)));
}

/// A WebSocket upgrade of /api/live as a browser sends it; the HTTP answer when it is refused.
Reply upgrade(std::uint16_t port, const std::string& host, const std::string& origin) {
  return raw_request(port, "GET /api/live HTTP/1.1\r\nHost: " + host +
                               "\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                               "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
                               "Sec-WebSocket-Version: 13\r\n" +
                               (origin.empty() ? "" : "Origin: " + origin + "\r\n") + "\r\n");
}

/// A live client by hand (a plain socket that never reads after the upgrade): the fd, or -1
/// when the upgrade is not answered within `limit` (the server cannot accept: its socket stays
/// connected in the backlog, returned through `pending`).
int raw_live_client(std::uint16_t port, std::chrono::milliseconds limit, int& pending) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  const std::string req =
      "GET /api/live HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\n"
      "Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
      "Sec-WebSocket-Version: 13\r\n\r\n";
  (void)::send(fd, req.data(), req.size(), MSG_NOSIGNAL);
  pollfd p{fd, POLLIN, 0};
  if (::poll(&p, 1, static_cast<int>(limit.count())) != 1) {
    pending = fd;
    return -1;
  }
  char buf[64] = {};
  const auto n = ::recv(fd, buf, sizeof buf - 1, 0);
  if (n < 12 || std::string(buf, 12) != "HTTP/1.1 101") {
    ::close(fd);
    return -1;
  }
  return fd;
}

/// A database with one long run (100 000 samples at 1 kHz, one filter), made once: big enough
/// that /samples takes a good part of a second in the dev build (Debug + sanitizers).
class MonitorLoad : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    db_ = dir_->file("big.db");
    const auto plan = dir_->file("big.toml");
    std::ofstream(plan) << R"(name = "big"
campaign = "limits"
[devices.table]
tcp = "127.0.0.1:1502"
[devices.gyro]
port = "/dev/null"
rate_hz = 1000
[mounting]
latitude_deg = 45.0
[limits.axis1]
max_rate_dps = 100.0
max_accel_dps2 = 100.0
[defaults]
accel_dps2 = 50.0
settle_s = 0.5
[[filters]]
type = "ckf"
[[steps]]
kind = "rest"
dwell_s = 100.0
)";
    const auto r = run({bin("fogrig-make-run"), "--db", db_, "--plan", plan, "--seed", "2"},
                       std::chrono::seconds(170));
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static constexpr const char* kBig = "/api/runs/1/samples?max_points=5000";
  static TempDir* dir_;
  static std::string db_;
};
TempDir* MonitorLoad::dir_ = nullptr;
std::string MonitorLoad::db_;

}  // namespace

// ---- Host and Origin --------------------------------------------------------------------------

TEST(MonitorHostOrigin, ForeignHostsAndCrossOriginRequestsGetA403WithAJsonBody) {
  TempDir d;
  auto o = options(d.file("none.db"));
  o.allowed_hosts = {"Rig.Lab"};
  Served s(o);
  const auto p = std::to_string(s.port());
  // Answered (503: no database yet, but past the checks).
  for (const std::string& h :
       std::vector<std::string>{"127.0.0.1", "127.0.0.1:" + p, "localhost:" + p, "LOCALHOST",
                                "localhost.", "[::1]:" + p, "127.5.6.7", "rig.lab:" + p}) {
    const auto r = get(s.port(), "/api/runs", {{"Host", h}});
    EXPECT_EQ(r.status, 503U) << h << ": " << r.body;
  }
  // DNS rebinding: a name that resolves to us but is not ours.
  for (const std::string& h :
       std::vector<std::string>{"evil.example", "evil.example:" + p, "127.0.0.1.evil.example",
                                "localhost.evil.example", "0x7f000001", "rig.lab.evil", "[::1"}) {
    const auto r = get(s.port(), "/api/runs", {{"Host", h}});
    EXPECT_EQ(r.status, 403U) << h;
    EXPECT_EQ(r.content_type, "application/json") << h;
    const auto j = json::parse(r.body);
    EXPECT_EQ(j["status"], 403) << h;
    EXPECT_NE(j["error"].get<std::string>().find("Host"), std::string::npos) << h;
    EXPECT_EQ(get(s.port(), "/", {{"Host", h}}).status, 403U) << h << ": the page too";
  }
  // No Host at all (HTTP/1.0 lets a client omit it): refused.
  EXPECT_EQ(raw_request(s.port(), "GET /api/runs HTTP/1.0\r\n\r\n").status, 400U);
  // Cross-origin: another site's page, even with our Host.
  const std::string self = "http://127.0.0.1:" + p;
  for (const std::string& origin :
       std::vector<std::string>{"http://evil.example", "http://localhost:" + p, "null",
                                "https://127.0.0.1:" + p, self + ".evil.example"}) {
    const auto r = get(s.port(), "/api/runs", {{"Host", "127.0.0.1:" + p}, {"Origin", origin}});
    EXPECT_EQ(r.status, 403U) << origin;
    EXPECT_NE(json::parse(r.body)["error"].get<std::string>().find("Origin"), std::string::npos);
  }
  EXPECT_EQ(get(s.port(), "/api/runs", {{"Host", "127.0.0.1:" + p}, {"Origin", self}}).status,
            503U);
  EXPECT_GE(s.stats().forbidden, 7U * 2 + 5);
}

TEST(MonitorHostOrigin, CrossSiteWebSocketUpgradesAreRefusedSameOriginOnesServed) {
  TempDir d;
  Served s(options(d.file("none.db")));
  const auto p = std::to_string(s.port());
  for (const auto& [host, origin] : std::vector<std::pair<std::string, std::string>>{
           {"127.0.0.1:" + p, "http://evil.example"},
           {"127.0.0.1:" + p, "null"},
           {"evil.example:" + p, ""},
           {"evil.example:" + p, "http://evil.example:" + p}}) {
    const auto r = upgrade(s.port(), host, origin);
    EXPECT_EQ(r.status, 403U) << host << " " << origin;
    EXPECT_EQ(r.content_type, "application/json") << host << " " << origin;
    EXPECT_EQ(json::parse(r.body)["status"], 403) << host << " " << origin;
  }
  EXPECT_EQ(s.stats().clients, 0U);
  // The monitor's own page: same origin.
  WsClient ok(s.port(), 0, "http://127.0.0.1:" + p, "127.0.0.1:" + p);
  EXPECT_EQ(ok.read()["type"], "snapshot");
  // A non-browser client sends no Origin.
  WsClient tool(s.port());
  EXPECT_EQ(tool.read()["type"], "snapshot");
}

// ---- WebSocket read limit -----------------------------------------------------------------------

TEST(MonitorWebSocket, AnOversizedMessageClosesThatClientOnly) {
  TempDir d;
  Served s(options(d.file("none.db")));
  WsClient small(s.port()), big(s.port());
  (void)small.read();
  (void)big.read();
  small.ws.text(true);
  small.ws.write(net::buffer(std::string(512, 's')));  // a short note is fine
  big.ws.text(true);
  big.ws.write(net::buffer(std::string(4096, 'b')));  // 4 KiB: over the 1 KiB limit
  s.on_io([&] { start_run(s.monitor()); });
  EXPECT_EQ(small.read_run_snapshot()["run"]["run_id"], 7);
  // `big` may still get what was sent before its message was read; then the 1009 close (and the
  // server's end of the connection: answering the close may then fail with a broken pipe).
  bool ended = false;
  for (int i = 0; i < 100 && !ended; ++i) {
    try {
      (void)big.read();
    } catch (const std::exception& e) {
      ended = true;
      EXPECT_EQ(big.ws.reason().code, websocket::close_code::too_big) << e.what();
    }
  }
  EXPECT_TRUE(ended) << "the client that sent 4 KiB is still served";
  s.on_io([&] { feed(s.monitor(), 0, 100); });
  json u = small.read();
  while (u["type"] != "update") u = small.read();
  EXPECT_EQ(u["raw"]["b"].size(), 100U) << "the other client is still served";
  EXPECT_EQ(s.stats().ws_too_big, 1U);
}

// ---- connections --------------------------------------------------------------------------------

TEST_F(MonitorLoad, AConnectionFloodPastTheCapClosesIdleOnesAndApiRunsIsStillAnswered) {
  auto o = options(db_);
  o.max_connections = 16;
  Served s(o);
  net::io_context io;
  std::vector<tcp::socket> idle;
  for (int i = 0; i < 100; ++i) {
    idle.emplace_back(io);
    idle.back().connect({net::ip::make_address("127.0.0.1"), s.port()});
  }
  ASSERT_TRUE(eventually([&] { return s.stats().accept_attempts > 100; }))
      << s.stats().accept_attempts;
  for (int k = 0; k < 5; ++k) {
    const auto r = get(s.port(), "/api/runs");
    ASSERT_EQ(r.status, 200U) << r.body;
    EXPECT_EQ(json::parse(r.body)["runs"].size(), 1U);
  }
  // The server closed the oldest idle connections to make room: their clients see the end.
  std::vector<pollfd> fds;
  for (auto& x : idle) fds.push_back({x.native_handle(), POLLIN | POLLRDHUP, 0});
  std::size_t closed = 0;
  eventually(
      [&] {
        (void)::poll(fds.data(), fds.size(), 100);
        closed = 0;
        for (const auto& f : fds) closed += (f.revents & (POLLIN | POLLRDHUP | POLLHUP)) ? 1 : 0;
        return closed >= 100 - 16;
      },
      10s);
  EXPECT_GE(closed, 100U - 16U) << "idle connections beyond the cap still open";
  const auto st = s.stats();
  EXPECT_LE(st.connections, 16U);
  EXPECT_GE(st.connections_evicted, 100U - 16U);
}

TEST_F(MonitorLoad, AtTheCapWithEveryConnectionBusyANewOneGetsA503) {
  auto o = options(db_);
  o.max_connections = 6;
  Served s(o);
  std::vector<std::unique_ptr<WsClient>> live;
  for (int i = 0; i < 6; ++i) {
    live.push_back(std::make_unique<WsClient>(s.port()));
    (void)live.back()->read();
  }
  // Live clients are never closed to make room: the seventh connection is refused.
  const auto r = raw_request(s.port(), "");
  EXPECT_EQ(r.status, 503U);
  EXPECT_EQ(r.content_type, "application/json");
  EXPECT_EQ(r.retry_after, "1");
  EXPECT_EQ(json::parse(r.body)["status"], 503);
  EXPECT_GE(s.stats().connections_refused, 1U);
  live.pop_back();  // one leaves: there is room again
  ASSERT_TRUE(eventually([&] { return s.stats().connections < 6; }));
  EXPECT_TRUE(eventually([&] { return get(s.port(), "/api/runs").status == 200U; }));
}

// fogrig serve with its descriptor limit lowered until accept fails with EMFILE, every
// connection a live client (nothing idle to close) and more waiting in the backlog: the acceptor
// must wait on a timer, not spin (it took 56 s of CPU in 63 s before).
TEST(MonitorConnections, AcceptBacksOffOnEmfileInsteadOfSpinning) {
  TempDir d;
  auto srv = Child::spawn({bin("fogrig"), "serve", "--db", d.file("none.db"), "--listen",
                           "127.0.0.1:0", "--max-connections", "1000"},
                          d.file("serve.err"));
  const auto ready = srv.wait_for_line("READY ", 30s);
  ASSERT_TRUE(ready) << "fogrig serve did not start";
  const auto port = port_of(ready->substr(6));
  const std::string proc = "/proc/" + std::to_string(srv.pid());
  const auto open_fds = [&] {
    std::size_t n = 0;
    for (const auto& e : std::filesystem::directory_iterator(proc + "/fd")) n += e.exists() ? 1 : 0;
    return n;
  };
  constexpr std::size_t kRoom = 10;
  rlimit lim{};
  ASSERT_EQ(::prlimit(srv.pid(), RLIMIT_NOFILE, nullptr, &lim), 0);
  lim.rlim_cur = open_fds() + kRoom;
  ASSERT_EQ(::prlimit(srv.pid(), RLIMIT_NOFILE, &lim, nullptr), 0);
  // Fill the descriptors with live clients (never closed to make room) until an upgrade is not
  // answered: the server cannot accept any more.
  std::vector<int> fds;
  int pending = -1;
  for (std::size_t i = 0; i < kRoom + 5 && pending < 0; ++i) {
    const int fd = raw_live_client(port, 2s, pending);
    if (fd >= 0) fds.push_back(fd);
  }
  ASSERT_GE(pending, 0) << "the descriptor limit was not reached";
  fds.push_back(pending);
  EXPECT_GE(fds.size(), kRoom - 3);
  for (int i = 0; i < 20; ++i) {  // more in the backlog
    int more = -1;
    (void)raw_live_client(port, 0ms, more);
    if (more >= 0) fds.push_back(more);
  }
  const auto cpu_ticks = [&] {
    std::ifstream f(proc + "/stat");
    std::string all((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    std::istringstream rest(all.substr(all.rfind(')') + 2));
    std::string field;
    std::vector<std::string> v;
    while (rest >> field) v.push_back(field);
    return std::stoll(v.at(11)) + std::stoll(v.at(12));  // utime, stime (fields 14, 15)
  };
  // A busy loop gets what a spinning thread can get on this (shared) host: a thread here spins
  // over the same window as the yardstick, so that a loaded host cannot hide one.
  std::atomic<bool> spin{true};
  double spinner_cpu_s = 0.0;
  const auto t0 = std::chrono::steady_clock::now();
  const auto c0 = cpu_ticks();
  std::thread spinner([&] {
    while (spin.load(std::memory_order_relaxed)) {
    }
    timespec ts{};
    ::clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    spinner_cpu_s = static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) / 1e9;
  });
  std::this_thread::sleep_for(3s);  // the window measured, not a readiness wait
  const auto c1 = cpu_ticks();
  spin = false;
  spinner.join();
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double cpu_s = static_cast<double>(c1 - c0) / static_cast<double>(::sysconf(_SC_CLK_TCK));
  // Before: accept re-armed at once, as much CPU as the spinner (56 s in 63 s on an idle host).
  EXPECT_LT(cpu_s, 0.2 * spinner_cpu_s)
      << "fogrig serve used " << cpu_s << " s of CPU in " << wall_s
      << " s at EMFILE; a spinning thread got " << spinner_cpu_s << " s";
  // The limit back first (a sanitizer build's runtime needs descriptors of its own to handle
  // what happens next: UBSan's type check opens a pipe), then the descriptors released: the
  // server recovers and tells what it did.
  lim.rlim_cur = std::min<rlim_t>(1024, lim.rlim_max);
  ASSERT_EQ(::prlimit(srv.pid(), RLIMIT_NOFILE, &lim, nullptr), 0);
  for (const int fd : fds) ::close(fd);
  json m;
  ASSERT_TRUE(eventually([&] {
    try {
      const auto r = get(port, "/api/monitor");
      if (r.status != 200U) return false;
      m = json::parse(r.body);
      return true;
    } catch (const std::exception&) {
      return false;
    }
  }));
  EXPECT_GE(m["accept_errors"].get<int>(), 1) << m.dump();
  // What was accepted, a few /api/monitor tries, and while the errors last at most one retry
  // per 20 ms (the first back-off; it doubles to 1 s): a busy loop makes 10^5 and more.
  const double errors_s = wall_s + 2.0 + 5.0;  // the window, the last upgrade's wait, recovery
  EXPECT_LT(m["accept_attempts"].get<double>(),
            static_cast<double>(fds.size()) + 20.0 + errors_s * 50.0)
      << m.dump();
  std::ifstream err(d.file("serve.err"));
  const std::string log((std::istreambuf_iterator<char>(err)), std::istreambuf_iterator<char>());
  EXPECT_NE(log.find("Too many open files"), std::string::npos) << log;
  srv.signal(SIGTERM);
  EXPECT_EQ(srv.wait(20s), 0);
}

// ---- the API workers and their queue -----------------------------------------------------------

TEST_F(MonitorLoad, SmallRequestsAreNotStarvedByBigOnes) {
  auto o = options(db_);
  o.api_workers = 2;
  Served s(o);
  constexpr int kBigRequests = 12;
  std::atomic<int> done{0}, failed{0};
  std::vector<std::thread> big;
  for (int i = 0; i < kBigRequests; ++i)
    big.emplace_back([&] {
      try {
        failed += get(s.port(), kBig).status == 200U ? 0 : 1;
      } catch (const std::exception&) {
        ++failed;
      }
      ++done;
    });
  // Every big request is in: two run, the others wait.
  ASSERT_TRUE(eventually([&] { return s.stats().requests_queued >= kBigRequests - 2; }))
      << s.stats().requests_queued;
  const auto r = get(s.port(), "/api/runs");
  const int finished = done.load();
  const auto one = get(s.port(), "/api/runs/1");
  const int finished_after_two = done.load();
  for (auto& t : big) t.join();
  EXPECT_EQ(r.status, 200U);
  EXPECT_EQ(one.status, 200U);
  EXPECT_EQ(failed.load(), 0);
  // With one worker for everything, /api/runs came after all 12 (53 s on a 2.6 M-sample run).
  EXPECT_LE(finished, 4) << "/api/runs waited for the big requests";
  EXPECT_LE(finished_after_two, 6) << "/api/runs/1 waited for the big requests";
}

TEST_F(MonitorLoad, TheRequestQueueIsBoundedAndTheRestGetA503WithRetryAfter) {
  auto o = options(db_);
  o.api_workers = 1;
  o.max_queued_requests = 2;
  Served s(o);
  constexpr int kRequests = 10;
  std::vector<Reply> replies(kRequests);
  std::vector<std::thread> t;
  for (int i = 0; i < kRequests; ++i)
    t.emplace_back([&, i] {
      try {
        replies[static_cast<std::size_t>(i)] = get(s.port(), kBig);
      } catch (const std::exception&) {
      }
    });
  for (auto& x : t) x.join();
  int ok = 0, busy = 0;
  for (const auto& r : replies) {
    if (r.status == 200U) ++ok;
    if (r.status == 503U) {
      ++busy;
      EXPECT_EQ(r.retry_after, "1");
      EXPECT_NE(json::parse(r.body)["error"].get<std::string>().find("busy"), std::string::npos);
    }
  }
  EXPECT_EQ(ok + busy, kRequests);
  EXPECT_GE(ok, 3);  // the one running and the two queued
  EXPECT_GE(busy, 1);
  EXPECT_EQ(s.stats().requests_refused, static_cast<std::uint64_t>(busy));
}

TEST_F(MonitorLoad, WorkOfClientsThatHaveGoneIsDroppedOrInterrupted) {
  auto o = options(db_);
  o.api_workers = 1;
  Served s(o);
  constexpr int kGone = 10;
  {
    // All sent (one runs, nine wait for the one heavy worker), then all gone.
    net::io_context io;
    std::vector<tcp::socket> gone;
    for (int i = 0; i < kGone; ++i) {
      gone.emplace_back(io);
      gone.back().connect({net::ip::make_address("127.0.0.1"), s.port()});
      net::write(gone.back(),
                 net::buffer(std::string("GET ") + kBig + " HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n"));
    }
    ASSERT_TRUE(eventually([&] { return s.stats().http_requests >= kGone; }));
  }
  ASSERT_TRUE(eventually(
      [&] {
        const auto st = s.stats();
        return st.requests_queued == 0 &&
               st.requests_run + st.requests_dropped + st.requests_interrupted == kGone;
      },
      60s));
  const auto st = s.stats();
  EXPECT_LE(st.requests_run, 1U) << "work was done for clients that had gone";
  EXPECT_GE(st.requests_dropped, kGone - 3U);
  // The worker is free again at once.
  EXPECT_EQ(get(s.port(), "/api/runs").status, 200U);
}

// ---- the producer never waits ------------------------------------------------------------------

TEST(MonitorProducer, NeverWaitsOnAStalledServerAndTheNewestDataArrivesAfter) {
  TempDir d;
  Served s(options(d.file("none.db")));
  WsClient c(s.port());
  (void)c.read();
  std::promise<void> release, stuck;
  auto released = release.get_future().share();
  s.monitor().post_to_server([&stuck, released] {
    stuck.set_value();
    released.wait();  // the server thread is held here, as a descheduled one would be
  });
  stuck.get_future().wait();
  // The producer feeds 30 s of a 1 kHz run (30 000 buckets) through several hand-off periods
  // while the server cannot run: none of it may wait (on_io fails after 20 s otherwise).
  s.on_io([&] { start_run(s.monitor(), 1000.0, 10.0); });  // bucket_samples 100
  for (int k = 0; k < 10; ++k) {
    s.on_io([&] {
      for (std::uint64_t i = 0; i < 300000; ++i) {
        const std::uint64_t n = static_cast<std::uint64_t>(k) * 300000 + i;
        s.monitor().on_sample({n, static_cast<double>(n) / 10000.0, 1.0, 25.0, true, 0.0});
      }
    });
    std::this_thread::sleep_for(60ms);  // let a hand-off period pass
  }
  s.on_io([&] { s.monitor().on_run_finished("completed", ""); });
  release.set_value();
  const auto snap = c.read_run_snapshot();
  EXPECT_EQ(snap["status"], "completed");
  ASSERT_FALSE(snap["raw"]["b"].empty());
  EXPECT_EQ(snap["raw"]["b"].back(), 29999) << "the newest bucket reaches the clients";
  EXPECT_GT(s.stats().live_buckets_dropped, 0U) << "the oldest were dropped, bounded";
}

// ---- fogrig run --monitor: prompt exit --------------------------------------------------------

TEST_F(MonitorLoad, RunExitsPromptlyAfterItsSummaryWithBusyClients) {
  TempDir d;
  const auto db = d.file("run.db");
  std::filesystem::copy_file(db_, db);
  const auto plan = d.file("short.toml");
  std::ofstream(plan) << R"(name = "short"
campaign = "limits"
[devices.table]
tcp = "127.0.0.1:1"
watchdog_ms = 3000
[devices.gyro]
port = "/dev/null"
rate_hz = 100
stall_timeout_ms = 2000
[mounting]
input_axis = 1
orientation = "up"
latitude_deg = 45.0
[limits.axis1]
max_rate_dps = 100.0
max_accel_dps2 = 200.0
[defaults]
axis = 1
accel_dps2 = 100.0
settle_s = 0.2
[[steps]]
kind = "rest"
dwell_s = 3.0
[[steps]]
kind = "rate"
rate_dps = 10.0
dwell_s = 3.0
)";
  auto fr = Child::spawn({bin("fogrig"), "run", plan, "--mock", "--speed", "1", "--db", db,
                          "--monitor", "127.0.0.1:0", "-q"},
                         d.file("run.err"));
  const auto mon = fr.wait_for_line("monitor: ", 60s);
  ASSERT_TRUE(mon) << "no monitor line";
  const auto port = port_of(mon->substr(9));
  std::atomic<bool> stop{false};
  std::atomic<int> answered{0};
  std::vector<std::thread> clients;
  for (int i = 0; i < 20; ++i)
    clients.emplace_back([&] {
      while (!stop) {
        try {
          if (get(port, kBig).status == 200U) ++answered;
        } catch (const std::exception&) {
          if (stop) return;
          std::this_thread::sleep_for(20ms);
        }
      }
    });
  const auto summary = fr.wait_for_line("  look at it:", 120s);
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_TRUE(summary) << fr.stdout_text();
  const auto code = fr.wait(60s);
  const double exit_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  stop = true;
  for (auto& t : clients) t.join();
  EXPECT_EQ(code, 0) << fr.stdout_text();
  // 20 queued /samples requests each take a good part of a second: waiting for them was 13 s.
  EXPECT_LT(exit_s, 3.0) << "fogrig run exited " << exit_s << " s after its summary";
  EXPECT_GT(answered.load(), 0) << "the clients were served during the run";
}
