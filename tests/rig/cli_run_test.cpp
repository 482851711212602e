// `fogrig run` end to end against fogrig-mock (accelerated): a ladder run through --mock that
// matches the mock's truth log sample for sample and recovers its scale factor and bias; faults
// injected through the mock's control channel while fogrig runs (table fault, gyro unplug, link
// loss) and a SIGKILL of fogrig: the table ends stopped, the run says what happened, the
// database is intact. Processes are started here, READY lines awaited, killed by pid.
#include <SQLiteCpp/Database.h>
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <set>
#include <nlohmann/json.hpp>
#include <sstream>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "fogrig/filters/analysis/calibration.hpp"
#include "fogrig/rig/run_store.hpp"
#include "process.hpp"

namespace {

using namespace std::chrono_literals;
using fogrig::test::bin;
using fogrig::test::Child;
using fogrig::test::run;
using fogrig::test::TempDir;
namespace store = fogrig::rig::store;

constexpr const char* kSpeed = "20";

// A short ladder: a rest, +/-10, +/-20, +/-40 deg/s, 2 s dwells, at 100 Hz.
std::string ladder_plan(const std::string& interlocks = "") {
  return R"(name = "e2e-ladder"
campaign = "e2e"
[devices.table]
tcp = "127.0.0.1:1"
watchdog_ms = 3000          # wall clock: heartbeats delayed by a loaded CI host must not trip it
settle_time_ms = 200
[devices.gyro]
port = "/dev/null"
rate_hz = 100
stall_timeout_ms = 2000     # wall clock: a loaded CI host must not look like a stalled gyro
[mounting]
input_axis = 1
orientation = "up"
latitude_deg = 45.0
[limits.axis1]
max_rate_dps = 100.0
max_accel_dps2 = 200.0
[interlocks]
table_fault = "abort"
link_loss = "abort"
gyro_stall = "abort"
gyro_unplug = "abort"
)" + interlocks +
         R"(
[defaults]
axis = 1
accel_dps2 = 100.0
settle_s = 0.2
[[filters]]
type = "ckf"
params = { model = "dynamic", ar_fit_samples = 100 }
[[steps]]
kind = "rest"
dwell_s = 2.0
[[steps]]
kind = "ladder"
rates_dps = [10.0, 20.0, 40.0]
mirror = true
alternate = true
dwell_s = 2.0
)";
}

// The mock's FOG without noise, with a known scale-factor error and bias; no table ripple.
constexpr const char* kMockConfig = R"([table.axis1]
ripple_ppm = 0.0
[fog]
preset = "ideal"
scale_factor_ppm = 500.0
bias_deg_per_h = 36.0
)";
constexpr double kScaleFactor = 1.0 + 500e-6;
constexpr double kBiasDegH = 36.0;

struct TruthRow {
  int seq = -1;
  double axis1_dps = 0.0;
  double fog_input_dps = 0.0;
};

std::vector<TruthRow> read_truth(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);  // header
  std::vector<TruthRow> rows;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
    if (f.size() < 11) continue;
    TruthRow r;
    r.seq = f[2].empty() ? -1 : std::stoi(f[2]);
    // strtod, not stod: the rate of an axis coming to rest decays through subnormal values
    // (e.g. -1.57e-308), which stod refuses as out of range.
    r.axis1_dps = std::strtod(f[4].c_str(), nullptr);
    r.fog_input_dps = std::strtod(f[9].c_str(), nullptr);
    rows.push_back(r);
  }
  return rows;
}

std::int64_t last_run_id(const std::string& db) {
  store::RunStore st(db, store::RunStore::Open::existing);
  const auto runs = st.list_runs();
  return runs.empty() ? 0 : runs.back().run_id;
}

// The mock started by a test (for faults through its control channel).
class Mock {
 public:
  explicit Mock(const TempDir& dir, const std::string& speed = kSpeed) : dir_(dir) {
    write(dir.file("mock.toml"), kMockConfig);
    child_ = std::make_unique<Child>(
        Child::spawn({bin("fogrig-mock"), "--tcp", "127.0.0.1:0", "--fog-pty", dir.file("fog"),
                      "--speed", speed, "--config", dir.file("mock.toml"), "--truth",
                      dir.file("truth.csv"), "--log-level", "warn"},
                     dir.file("mock.err"), /*pipe_stdin=*/true));
    const auto ready = child_->wait_for_line("READY", 20s);
    if (!ready) return;
    std::istringstream in(*ready);
    for (std::string f; in >> f;)
      if (f.rfind("tcp=", 0) == 0) tcp_ = f.substr(4);
  }
  static void write(const std::string& path, const std::string& text) {
    fogrig::test::write_file(path, text);
  }
  [[nodiscard]] const std::string& tcp() const { return tcp_; }
  [[nodiscard]] std::string fog() const { return dir_.file("fog"); }
  bool control(const std::string& line) {
    child_->write_stdin(line + "\n");
    return child_->wait_for_line("OK " + line, 10s).has_value();
  }
  /// The mock's counters (`stats`: STATS key=value ...).
  std::map<std::string, double> stats() {
    child_->write_stdin("stats\n");
    const auto line = child_->wait_for_line("STATS ", 10s);
    return line ? fogrig::test::parse_kv(*line) : std::map<std::string, double>{};
  }
  void signal(int sig) const { child_->signal(sig); }
  /// Reads the table until axis 1 is at rest (the watchdog or fogrig's stop), bounded.
  bool wait_table_at_rest(std::chrono::seconds limit) {
    const auto deadline = std::chrono::steady_clock::now() + limit;
    while (std::chrono::steady_clock::now() < deadline) {
      const auto r = run({bin("fogrig"), "table", "status", "--tcp", tcp_, "--json"}, 10s);
      if (r.exit_code == 0) {
        const auto j = nlohmann::json::parse(r.out, nullptr, false);
        if (!j.is_discarded() && j.contains("axes") &&
            std::abs(j["axes"][0].value("rate_dps", 1.0)) < 1e-6)
          return true;
      }
    }
    return false;
  }
  std::optional<int> stop() {
    child_->signal(SIGTERM);
    return child_->wait(20s);
  }

 private:
  const TempDir& dir_;
  std::unique_ptr<Child> child_;
  std::string tcp_;
};

TEST(CliRun, InvalidPlanIsRefusedWithEveryErrorAndExit2) {
  TempDir dir;
  fogrig::test::write_file(dir.file("bad.toml"),
                           "name = \"bad\"\nbogus_key = 1\n[[steps]]\nkind = \"warp\"\n");
  const auto r = run({bin("fogrig"), "run", dir.file("bad.toml"), "--db", dir.file("x.db")}, 30s);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("bad.toml:2:1"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("bad.toml:4:"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("nothing was started or moved"), std::string::npos) << r.err;
}

// Issue 14: the monitor's address is checked (parsed and bound) before the mock is started or
// the database created: a busy or malformed --monitor leaves nothing behind.
TEST(CliRun, MonitorAddressIsCheckedBeforeAnythingStarts) {
  TempDir dir;
  fogrig::test::write_file(dir.file("plan.toml"), ladder_plan());
  // A port that is taken (listening here, on loopback).
  const int s = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  ASSERT_GE(s, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  ASSERT_EQ(bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  ASSERT_EQ(listen(s, 1), 0);
  socklen_t len = sizeof a;
  ASSERT_EQ(getsockname(s, reinterpret_cast<sockaddr*>(&a), &len), 0);
  const std::string busy = "127.0.0.1:" + std::to_string(ntohs(a.sin_port));
  for (const std::string& addr : {busy, std::string("not-an-address"),
                                  std::string("127.0.0.1:99999"), std::string("[::1")}) {
    const auto db = dir.file("runs.db");
    const auto r = run({bin("fogrig"), "run", dir.file("plan.toml"), "--mock", "--speed", kSpeed,
                        "--db", db, "--monitor", addr, "-q"},
                       60s);
    EXPECT_EQ(r.exit_code, 2) << addr << ": " << r.out << r.err;
    EXPECT_NE(r.err.find("--monitor " + addr), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(db)) << addr << ": the database was created";
    EXPECT_EQ(r.out.find("mock bench"), std::string::npos) << addr << ": the mock was started";
  }
  close(s);
}

// The whole path a user takes: fogrig run --mock, then the stored run against the truth log.
TEST(CliRun, MockLadderMatchesTruthLogAndRecoversCalibration) {
  TempDir dir;
  fogrig::test::write_file(dir.file("plan.toml"), ladder_plan());
  fogrig::test::write_file(dir.file("mock.toml"), kMockConfig);
  const auto db = dir.file("run.db");
  const auto r =
      run({bin("fogrig"), "run", dir.file("plan.toml"), "--mock", "--speed", kSpeed, "--db", db,
           "--mock-config", dir.file("mock.toml"), "--mock-truth", dir.file("truth.csv")},
          120s);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("completed"), std::string::npos) << r.out;

  store::RunStore st(db, store::RunStore::Open::existing);
  const auto id = last_run_id(db);
  const auto info = st.run(id);
  EXPECT_EQ(info.status, store::RunStatus::completed);
  EXPECT_EQ(st.integrity_check(), "ok");
  const auto s = st.samples(id);
  ASSERT_GT(s.size(), 1500u);
  // No gaps: device time advances by exactly one frame period per stored sample.
  for (std::size_t i = 1; i < s.size(); ++i)
    ASSERT_EQ(s.device_t_ns[i] - s.device_t_ns[i - 1], 10'000'000) << "gap at sample " << i;
  EXPECT_EQ(st.counters(id).missed_frames, 0);

  // Align with the truth log (one row per frame period) by sequence and rate, then every stored
  // sample is its frame: same sequence, rate = SF * input + bias to float32.
  const auto truth = read_truth(dir.file("truth.csv"));
  ASSERT_GT(truth.size(), s.size());
  const double bias_dps = kBiasDegH / 3600.0;
  auto expected = [&](std::size_t row) {
    return kScaleFactor * truth[row].fog_input_dps + bias_dps;
  };
  std::optional<std::size_t> k0;
  for (std::size_t k = 0; k + s.size() <= truth.size() && !k0; ++k) {
    if (truth[k].seq != s.device_seq[0]) continue;
    bool ok = true;
    for (std::size_t i = 0; i < s.size() && ok; i += 97)
      ok = truth[k + i].seq == s.device_seq[i] && std::abs(s.rate_dps[i] - expected(k + i)) < 1e-4;
    if (ok) k0 = k;
  }
  ASSERT_TRUE(k0.has_value()) << "stored samples not found in the truth log";
  std::size_t mismatches = 0;
  for (std::size_t i = 0; i < s.size(); ++i)
    if (truth[*k0 + i].seq != s.device_seq[i] || std::abs(s.rate_dps[i] - expected(*k0 + i)) > 1e-4)
      ++mismatches;
  EXPECT_EQ(mismatches, 0u);
  // The table ended at rest.
  EXPECT_LT(std::abs(truth.back().axis1_dps), 1e-9);

  // Calibration from the stored segments recovers the mock's scale factor and bias.
  std::vector<fogrig::filters::analysis::RateSegment> segs;
  for (const auto& g : st.segments(id)) {
    ASSERT_EQ(g.status, store::SegmentStatus::complete);
    ASSERT_TRUE(g.dwell_start_index && g.dwell_end_index && g.input_axis_rate_dps);
    ASSERT_EQ(*g.dwell_end_index - *g.dwell_start_index, 200);
    double sum = 0.0;
    for (auto i = *g.dwell_start_index; i < *g.dwell_end_index; ++i)
      sum += s.rate_dps[static_cast<std::size_t>(i)];
    segs.push_back({*g.input_axis_rate_dps, sum / 200.0, 200, 2.0, std::nullopt, std::nullopt});
  }
  ASSERT_EQ(segs.size(), 7u);
  fogrig::filters::analysis::CalibrationOptions co;
  co.earth =
      fogrig::filters::analysis::EarthRateSetup{45.0, fogrig::filters::analysis::InputAxis::up};
  const auto cal = fogrig::filters::analysis::calibrate(segs, co);
  EXPECT_NEAR(cal.scale_factor, kScaleFactor, 2e-6);
  EXPECT_NEAR(cal.bias_deg_h, kBiasDegH, 0.2);
  // The live filter's values are stored with the raw samples.
  EXPECT_GT(st.filtered(id, "ckf").size(), 1000u);
}

// Issue 15 §2: a gyro that sends at 100 Hz, read by a plan that says 1000 Hz without
// configuring it, scaled every delta angle by 10. The run is refused at connect, naming both
// rates, before any dwell is recorded or the table moved.
TEST(CliRun, AGyroAtAnotherRateThanThePlansIsRefusedBeforeAnythingMoves) {
  TempDir dir;
  auto plan = ladder_plan();
  const std::string rate_line = "rate_hz = 100\n";
  ASSERT_NE(plan.find(rate_line), std::string::npos);
  plan.replace(plan.find(rate_line), rate_line.size(), "rate_hz = 1000\nconfigure = false\n");
  fogrig::test::write_file(dir.file("plan.toml"), plan);
  fogrig::test::write_file(dir.file("mock.toml"),
                           std::string(kMockConfig) + "data_rate_hz = 100\n");
  const auto db = dir.file("run.db");
  const auto r =
      run({bin("fogrig"), "run", dir.file("plan.toml"), "--mock", "--speed", kSpeed, "--db", db,
           "--mock-config", dir.file("mock.toml"), "--mock-truth", dir.file("truth.csv")},
          120s);
  EXPECT_EQ(r.exit_code, 1) << r.out << r.err;
  EXPECT_NE(r.err.find("sends frames at 100.0 Hz"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("the plan's rate_hz is 1000 Hz"), std::string::npos) << r.err;
  store::RunStore st(db, store::RunStore::Open::existing);
  const auto id = last_run_id(db);
  EXPECT_EQ(st.run(id).status, store::RunStatus::aborted);
  EXPECT_TRUE(st.segments(id).empty()) << "a step was started";
  EXPECT_EQ(st.run(id).sample_count, 0);
  EXPECT_NE(r.out.find("never connected"), std::string::npos) << r.out;
  for (const auto& row : read_truth(dir.file("truth.csv")))
    ASSERT_EQ(row.axis1_dps, 0.0) << "the table moved";
}

// The ladder plan with a 120 s rest at the end (6 s of wall time at --speed 20) for the fault
// tests: without it steps 4 to 7 are ~0.6 s of wall time, and a loaded host that delays the
// fault by that much would see the run complete instead.
std::string ladder_plan_with_tail() {
  return ladder_plan() + R"(
[[steps]]
kind = "rest"
dwell_s = 120.0
)";
}

// fogrig run against a mock the test controls; returns the child once `step N/` is printed.
struct Running {
  TempDir dir;
  std::unique_ptr<Mock> mock;
  std::unique_ptr<Child> fogrig;
  std::string db;
  bool start(const std::string& plan_text, const std::string& at_step,
             const std::string& speed = kSpeed) {
    mock = std::make_unique<Mock>(dir, speed);
    if (mock->tcp().empty()) return false;
    fogrig::test::write_file(dir.file("plan.toml"), plan_text);
    db = dir.file("run.db");
    fogrig = std::make_unique<Child>(
        Child::spawn({bin("fogrig"), "run", dir.file("plan.toml"), "--table", mock->tcp(), "--gyro",
                      mock->fog(), "--speed", speed, "--db", db},
                     dir.file("fogrig.err")));
    return fogrig->wait_for_line(at_step, 60s).has_value();
  }
  std::string err() const { return fogrig::test::read_file(dir.file("fogrig.err")); }
  /// After fogrig ended: the run, intact, aborted with `reason`, the table at rest.
  void expect_aborted(const std::string& reason, const std::string& event_kind) {
    const auto code = fogrig->wait(60s);
    ASSERT_TRUE(code.has_value());
    EXPECT_EQ(*code, 1) << fogrig->stdout_text() << err();
    EXPECT_NE(err().find("aborted"), std::string::npos) << err();
    store::RunStore st(db, store::RunStore::Open::existing);
    const auto id = last_run_id(db);
    const auto info = st.run(id);
    EXPECT_EQ(info.status, store::RunStatus::aborted);
    EXPECT_NE(info.status_reason.find(reason), std::string::npos) << info.status_reason;
    EXPECT_EQ(st.integrity_check(), "ok");
    bool abort_event = false, kind_event = false;
    for (const auto& e : st.events(id)) {
      abort_event = abort_event || e.kind == "abort";
      kind_event = kind_event || e.kind == event_kind;
    }
    EXPECT_TRUE(abort_event);
    EXPECT_TRUE(kind_event) << event_kind;
    // The samples before the fault are all there: consecutive from 0, at least 2 steps' worth.
    const auto s = st.samples(id);
    ASSERT_GT(s.size(), 400u);
    EXPECT_EQ(s.sample_index.back(), static_cast<std::int64_t>(s.size()) - 1);
    EXPECT_TRUE(mock->control("clear all"));
    EXPECT_TRUE(mock->wait_table_at_rest(20s));
    ASSERT_EQ(mock->stop(), 0);
    const auto truth = read_truth(dir.file("truth.csv"));
    ASSERT_FALSE(truth.empty());
    EXPECT_LT(std::abs(truth.back().axis1_dps), 1e-9);
  }
};

TEST(CliRun, TableFaultDuringARunAbortsAndTheTableEndsStopped) {
  Running r;
  ASSERT_TRUE(r.start(ladder_plan_with_tail(), "step 4/"));
  ASSERT_TRUE(r.mock->control("fault drive 1"));
  r.expect_aborted("FAULT", "interlock");
}

TEST(CliRun, GyroUnplugDuringARunAbortsAndTheTableEndsStopped) {
  Running r;
  ASSERT_TRUE(r.start(ladder_plan_with_tail(), "step 4/"));
  ASSERT_TRUE(r.mock->control("fault fog_disconnect 3000"));
  r.expect_aborted("gyro unplugged", "unplug");
}

TEST(CliRun, LinkLossDuringARunAbortsAndTheTableEndsStopped) {
  Running r;
  ASSERT_TRUE(r.start(ladder_plan_with_tail(), "step 4/"));
  ASSERT_TRUE(r.mock->control("fault drop_replies 20"));
  r.expect_aborted("LINK_DOWN", "link");
}

// ---- stalls and gaps inside a long dwell (issue 15 §3) ------------------------------------------
// A one-step rest plan (the issue's "12 h static step", shortened): 40 s of device time at 100 Hz
// against the mock at --speed 5 (8 s of wall time). The stall timeout (250 ms of device time) is
// 50 ms of wall time there, gap_max (2000 ms) 400 ms. gyro_stall = "pause": what made a late
// gyro repeat the step before.
constexpr const char* kSlow = "5";

std::string long_rest_plan() {
  return R"(name = "e2e-long-rest"
[devices.table]
tcp = "127.0.0.1:1"
watchdog_ms = 3000
settle_time_ms = 200
[devices.gyro]
port = "/dev/null"
rate_hz = 100
[mounting]
input_axis = 1
latitude_deg = 45.0
[limits.axis1]
max_rate_dps = 100.0
max_accel_dps2 = 200.0
[interlocks]
gyro_stall = "pause"
[[steps]]
kind = "rest"
accel_dps2 = 100.0
dwell_s = 40.0
)";
}

// fogrig runs the long rest against a mock at kSlow, well inside its dwell: 10 s of device time
// after the step began.
bool start_in_long_dwell(Running& r) {
  if (!r.start(long_rest_plan(), "step 1/", kSlow)) return false;
  const auto t0 = r.mock->stats()["fog_t_s"];
  while (r.mock->stats()["fog_t_s"] < t0 + 10.0) std::this_thread::sleep_for(50ms);
  return true;
}

// The run completed in one segment, its dwell exactly 40 s of device time; returns the run id.
std::int64_t expect_one_complete_dwell(Running& r, std::int64_t frames_lost) {
  const auto code = r.fogrig->wait(120s);
  EXPECT_TRUE(code.has_value());
  EXPECT_EQ(code.value_or(-1), 0) << r.fogrig->stdout_text() << r.err();
  store::RunStore st(r.db, store::RunStore::Open::read_only);
  const auto id = last_run_id(r.db);
  EXPECT_EQ(st.run(id).status, store::RunStatus::completed);
  const auto segs = st.segments(id);
  EXPECT_EQ(segs.size(), 1u) << "a pause or repeat made a new segment";
  for (const auto& e : st.events(id)) {
    EXPECT_NE(e.kind, "pause") << e.message;
    EXPECT_NE(e.kind, "repeat") << e.message;
  }
  if (segs.size() == 1 && segs[0].dwell_start_index && segs[0].dwell_end_index) {
    const auto s = st.samples(id);
    const auto a = static_cast<std::size_t>(*segs[0].dwell_start_index);
    const auto b = static_cast<std::size_t>(*segs[0].dwell_end_index);
    if (b > s.size() || b <= a) {
      ADD_FAILURE() << "dwell [" << a << ", " << b << ") outside the samples";
      return id;
    }
    // From its first sample to one period after its last (the run may end right there).
    EXPECT_EQ(s.device_t_ns[b - 1] + 10'000'000 - s.device_t_ns[a], 40'000'000'000LL);
    EXPECT_EQ(static_cast<std::int64_t>(b - a), 4000 - frames_lost);
    EXPECT_EQ(segs[0].dwell_gap_frames, frames_lost);
  }
  EXPECT_EQ(st.integrity_check(), "ok");
  EXPECT_NE(r.fogrig->stdout_text().find("not stored: 0 samples, 0 other rows"), std::string::npos)
      << r.fogrig->stdout_text();
  return id;
}

// The mock's FOG loses 200 ms of wall time of frames (1 s of device time, 100 frames) in the
// dwell: a stall with frames lost, shorter than gap_max: a gap. The table keeps running, the
// dwell keeps its 40 s of device time (on_gap = continue), and the gap is recorded where it was
// with the frames the mock says it lost.
TEST(CliRun, AStallWithLostFramesInALongDwellIsARecordedGap) {
  Running r;
  ASSERT_TRUE(start_in_long_dwell(r));
  const auto before = r.mock->stats()["fog_stalled"];
  ASSERT_TRUE(r.mock->control("fault fog_stall 200"));
  std::this_thread::sleep_for(400ms);
  const auto lost = static_cast<std::int64_t>(r.mock->stats()["fog_stalled"] - before);
  ASSERT_GT(lost, 50);
  ASSERT_LT(lost, 128);
  const auto id = expect_one_complete_dwell(r, lost);
  store::RunStore st(r.db, store::RunStore::Open::read_only);
  const auto gaps = st.gaps(id);
  ASSERT_EQ(gaps.size(), 1u);
  EXPECT_EQ(gaps[0].frames_missed, lost);
  EXPECT_EQ(gaps[0].phase, "dwell");
  EXPECT_EQ(gaps[0].action, "continue");
  EXPECT_EQ(gaps[0].segment_index, 0);
  ASSERT_EQ(r.mock->stop(), 0);
}

// The mock frozen (SIGSTOP) for 300 ms of wall time: no frame for longer than the stall timeout,
// then every frame of that time at once, none missed. Not an interruption: one `stall` event.
TEST(CliRun, AStallWithoutLostFramesInALongDwellIsOnlyAnEvent) {
  Running r;
  ASSERT_TRUE(start_in_long_dwell(r));
  r.mock->signal(SIGSTOP);
  std::this_thread::sleep_for(300ms);
  r.mock->signal(SIGCONT);
  const auto id = expect_one_complete_dwell(r, 0);
  store::RunStore st(r.db, store::RunStore::Open::read_only);
  EXPECT_TRUE(st.gaps(id).empty());
  bool quiet = false;
  for (const auto& e : st.events(id))
    quiet = quiet || (e.kind == "stall" && e.message.find("no frame missed") != std::string::npos);
  EXPECT_TRUE(quiet) << "no stall event";
  ASSERT_EQ(r.mock->stop(), 0);
}

// fogrig itself frozen (SIGSTOP, a starved host) for 400 ms of wall time inside the dwell: the
// frames wait in the pty, none is lost, nothing is interrupted.
TEST(CliRun, AFrozenFogrigInALongDwellLosesNothingAndRepeatsNothing) {
  Running r;
  ASSERT_TRUE(start_in_long_dwell(r));
  r.fogrig->signal(SIGSTOP);
  std::this_thread::sleep_for(400ms);
  r.fogrig->signal(SIGCONT);
  const auto id = expect_one_complete_dwell(r, 0);
  store::RunStore st(r.db, store::RunStore::Open::read_only);
  EXPECT_TRUE(st.gaps(id).empty());
  ASSERT_EQ(r.mock->stop(), 0);
}

TEST(CliRun, SigkillOfFogrigLeavesARecoverableRunAndTheWatchdogStopsTheTable) {
  Running r;
  ASSERT_TRUE(r.start(ladder_plan_with_tail(), "step 4/"));
  r.fogrig->signal(SIGKILL);
  ASSERT_TRUE(r.fogrig->wait(20s).has_value());
  const auto rec = run({bin("fogrig"), "recover", "--db", r.db}, 30s);
  EXPECT_EQ(rec.exit_code, 0) << rec.out << rec.err;
  store::RunStore st(r.db, store::RunStore::Open::existing);
  const auto id = last_run_id(r.db);
  EXPECT_EQ(st.run(id).status, store::RunStatus::interrupted);
  EXPECT_EQ(st.integrity_check(), "ok");
  const auto s = st.samples(id);
  ASSERT_GT(s.size(), 300u);  // three steps were done: their samples were committed
  EXPECT_EQ(s.sample_index.back(), static_cast<std::int64_t>(s.size()) - 1);
  EXPECT_TRUE(r.mock->wait_table_at_rest(20s));
  ASSERT_EQ(r.mock->stop(), 0);
  const auto truth = read_truth(r.dir.file("truth.csv"));
  ASSERT_FALSE(truth.empty());
  EXPECT_LT(std::abs(truth.back().axis1_dps), 1e-9);
}

// Issue 17, live: experiments/demo-cskf.toml at --speed 10 on a mock without scale-factor
// nonlinearity or asymmetry (the paper-100hz FOG: white 0.038 deg/s a sample at 100 Hz, a 1.5 %
// Gauss-Markov drift, no scale-factor error; no table ripple; the plan's latitude), so the
// calibrated truth of `fogrig segments` is exact: cskf, given the runner's command hints, has
// less than half the CKF's RMSE_steady on every rate segment. It also measures how well the
// runner maps command times onto the gyro's samples: each hint against the sample where the
// table's ramp really starts in the truth log.
TEST(CliRun, DemoCskfPlanHalvesTheCkfSteadyErrorOnEveryRateSegment) {
  TempDir dir;
  fogrig::test::write_file(dir.file("mock.toml"), R"([table.axis1]
ripple_ppm = 0.0
[fog]
preset = "paper-100hz"
latitude_deg = 39.98
)");
  const auto db = dir.file("run.db");
  const auto r = run({bin("fogrig"), "run", std::string(FOGRIG_SOURCE_DIR) + "/experiments/demo-cskf.toml",
                      "--mock", "--speed", "10", "--db", db, "--mock-config", dir.file("mock.toml"),
                      "--mock-truth", dir.file("truth.csv")},
                     300s);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  const auto id = last_run_id(db);

  const auto seg = run({bin("fogrig"), "segments", std::to_string(id), "--db", db, "--json"}, 120s);
  ASSERT_EQ(seg.exit_code, 0) << seg.err;
  const auto j = nlohmann::json::parse(seg.out);
  EXPECT_EQ(j["truth"]["used"], "calibrated");
  // A loaded host can stall the mock's FOG thread past the stall timeout: the plan pauses and
  // repeats the step (as the demo does). A segment cut by such a pause (status aborted) ends in
  // the pause's uncommanded stop and is not what the issue compares; every rate step must have a
  // complete segment, and every complete rate segment must show the halving.
  store::RunStore st(db, store::RunStore::Open::existing);
  std::map<std::int64_t, store::Segment> stored;
  for (const auto& g : st.segments(id)) stored[g.segment_index] = g;
  std::set<std::int64_t> rate_steps;
  for (const auto& g : j["segments"]) {
    const double ckf = g["metrics"]["ckf"]["rmse_steady"].get<double>();
    const double cskf = g["metrics"]["cskf"]["rmse_steady"].get<double>();
    const auto& sg = stored.at(g["segment_index"].get<std::int64_t>());
    const bool complete = sg.status == store::SegmentStatus::complete;
    std::printf("segment %d %-4s %+6.1f deg/s%s: RMSE_steady ckf %.5f cskf %.5f (ratio %.2f)\n",
                g["segment_index"].get<int>(), g["kind"].get<std::string>().c_str(),
                g["commanded_dps"].get<double>(), complete ? "" : " (cut by a pause)", ckf, cskf,
                cskf / ckf);
    if (g["kind"] != "rate" || !complete) continue;
    rate_steps.insert(sg.step_index);
    EXPECT_LT(cskf, 0.5 * ckf) << "segment " << g["segment_index"];
  }
  EXPECT_EQ(rate_steps.size(), 6u);

  // The hints' timing. Stored sample i is truth row k0 + (its device periods since the first).
  const auto s = st.samples(id);
  const auto truth = read_truth(dir.file("truth.csv"));
  auto row_of = [&](std::size_t i) {
    return static_cast<std::size_t>((s.device_t_ns[i] - s.device_t_ns[0]) / 10'000'000);
  };
  std::optional<std::size_t> k0;
  for (std::size_t k = 0; k + row_of(s.size() - 1) < truth.size() && !k0; ++k) {
    bool ok = true;
    for (std::size_t i = 0; i < s.size() && ok; i += 97)
      ok = truth[k + row_of(i)].seq == s.device_seq[i] &&
           std::abs(s.rate_dps[i] - truth[k + row_of(i)].fog_input_dps) < 0.3;
    if (ok) k0 = k;
  }
  ASSERT_TRUE(k0.has_value()) << "stored samples not found in the truth log";
  auto moved = [&](std::size_t row) {
    return std::abs(truth[row + 1].axis1_dps - truth[row].axis1_dps) >= 1e-3;
  };
  std::vector<double> lead_ms, spread_ms;
  std::size_t commands = 0, skipped = 0;
  for (const auto& e : st.events(id)) {
    if (e.kind != "hint") continue;
    const auto h = nlohmann::json::parse(e.details_json);
    if (h["type"] != "command") continue;
    ++commands;
    const double from = h["sample"].get<double>();
    const double spread = h["spread_samples"].get<double>();
    // Only a command to a table at a constant rate has a ramp start to compare with (after a
    // pause the table may still be decelerating from the pause's stop).
    const std::size_t a = *k0 + static_cast<std::size_t>(std::max(0.0, from - 30.0));
    bool steady = true;
    for (std::size_t row = a; row < a + 20 && steady; ++row) steady = !moved(row);
    if (!steady) {
      ++skipped;
      std::printf("hint dW %+6.1f: the table was moving before it was sent, skipped\n",
                  h["delta_dps"].get<double>());
      continue;
    }
    // The ramp starts in the first truth period whose rate moved; as a position on the sample
    // index (sample i = the end of its period), the period's start.
    std::size_t r0 = a + 20;
    while (r0 + 1 < truth.size() && !moved(r0)) ++r0;
    const double ramp = static_cast<double>(r0 - *k0);  // row r0 + 1 moved: it started after r0
    lead_ms.push_back((ramp - from) * 10.0);
    spread_ms.push_back(spread * 10.0);
    std::printf("hint dW %+6.1f: the ramp started %+.1f ms after the time sent (+-10 ms, one "
                "sample), acknowledged %.1f ms after sending\n",
                h["delta_dps"].get<double>(), (ramp - from) * 10.0, spread * 10.0);
    // The window opens d = 50 ms before the time sent: the ramp must not start before that.
    EXPECT_GE(ramp, from - 5.0) << "hint " << commands;
  }
  EXPECT_GE(commands, 7u);  // six rungs and the final rest (and the repeats of paused steps)
  // Only a pause leaves the table moving at a command (never a mapping error 200 ms off).
  bool paused = false;
  for (const auto& e : st.events(id)) paused = paused || e.kind == "pause";
  if (!paused) {
    EXPECT_EQ(skipped, 0u);
  }
  ASSERT_FALSE(lead_ms.empty());
  std::printf("command hints: ramp start - time sent %.1f .. %.1f ms; acknowledged %.1f .. %.1f ms "
              "after sending (device time, speed 10)\n",
              *std::min_element(lead_ms.begin(), lead_ms.end()),
              *std::max_element(lead_ms.begin(), lead_ms.end()),
              *std::min_element(spread_ms.begin(), spread_ms.end()),
              *std::max_element(spread_ms.begin(), spread_ms.end()));

  // Offline, refilter gives cskf the same hints from the events: the same values, except in the
  // d = 5 samples before each time sent, which the live filter had already filtered when the
  // command went out (a live filter cannot revisit them; the ramp cannot start before it).
  const auto rf = run({bin("fogrig"), "refilter", std::to_string(id), "--db", db, "--filters",
                       "cskf:label=cskf-off,ar_fit_samples=1000", "--json"},
                      120s);
  ASSERT_EQ(rf.exit_code, 0) << rf.err;
  const auto added = nlohmann::json::parse(rf.out)["added"][0];
  EXPECT_EQ(added["hints"], commands);
  EXPECT_EQ(added["hint_source"], "events");
  store::RunStore st2(db, store::RunStore::Open::existing);
  const auto live = st2.filtered(id, "cskf");
  const auto off = st2.filtered(id, "cskf-off");
  ASSERT_EQ(live.size(), off.size());
  std::vector<double> sent;
  for (const auto& e : st2.events(id))
    if (e.kind == "hint" && nlohmann::json::parse(e.details_json)["type"] == "command")
      sent.push_back(nlohmann::json::parse(e.details_json)["sample"].get<double>());
  double diff = 0.0;
  for (std::size_t i = 0; i < live.size(); ++i) {
    const auto k = static_cast<double>(live.sample_index[i]);
    if (k < sent.front() - 6.0) {
      ASSERT_EQ(live.value[i], off.value[i]) << k;  // before the first hint: bit for bit
    }
    const bool lead = std::any_of(sent.begin(), sent.end(),
                                  [&](double t) { return k >= t - 6.0 && k <= t + 1.0; });
    if (!lead) diff = std::max(diff, std::abs(live.value[i] - off.value[i]));
  }
  EXPECT_LT(diff, 0.005);  // outside the leads the two agree to a fraction of the noise
}

}  // namespace
