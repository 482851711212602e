// The runner's state machine against in-process fake devices (fake_devices.hpp): a full run,
// every interlock path (table fault, gyro stall, unplug, link loss, temperature, recorder queue
// full, SIGINT), pause and resume, gaps, and --resume. Each abort asserts the stop was commanded,
// the run is `aborted` with its reason and events, every sample delivered was stored, and the
// database is intact.
#include <gtest/gtest.h>

#include <cmath>
#include <csignal>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include <algorithm>
#include <nlohmann/json.hpp>
#include <optional>
#include <vector>

#include <SQLiteCpp/Database.h>

#include <thread>

#include "fake_bench_plan.hpp"
#include "fake_devices.hpp"
#include "fogrig/rig/logical_run.hpp"
#include "process.hpp"
#include "fogrig/rig/plan_loader.hpp"
#include "fogrig/rig/plan_timeline.hpp"
#include "fogrig/rig/progress_sink.hpp"
#include "fogrig/rig/run_analysis.hpp"
#include "fogrig/rig/runner.hpp"

namespace {

using namespace std::chrono_literals;
using fogrig::test::FakeGyro;
using fogrig::test::FakeTable;
namespace rig = fogrig::rig;
namespace plan = fogrig::rig::plan;
namespace store = fogrig::rig::store;

std::string plan_text(const std::string& interlocks = "", const std::string& extra_steps = "") {
  return R"(name = "unit"
campaign = "unit"
)" + fogrig::test::fake_bench_toml() + R"([interlocks]
table_fault = "abort"
link_loss = "abort"
gyro_stall = "abort"
gyro_unplug = "abort"
temperature = "abort"
temperature_range_c = [0.0, 60.0]
)" + interlocks +
         R"(
[defaults]
axis = 1
accel_dps2 = 100.0
[[filters]]
type = "ckf"
params = { model = "dynamic", ar_fit_samples = 100 }
[[steps]]
kind = "rest"
dwell_s = 2.0
[[steps]]
kind = "ladder"
rates_dps = [10.0, 20.0]
mirror = true
dwell_s = 1.5
)" + extra_steps;
}

plan::Plan load(const std::string& text) {
  auto r = plan::parse_plan(text, "unit.toml");
  for (const auto& d : r.diagnostics) ADD_FAILURE() << plan::format(d);
  EXPECT_TRUE(r.ok());
  return *r.plan;
}

bool has_event(store::RunStore& st, store::RunId id, const std::string& kind,
               const std::string& text = "") {
  for (const auto& e : st.events(id))
    if (e.kind == kind && e.message.find(text) != std::string::npos) return true;
  return false;
}

struct Bench {
  boost::asio::io_context io;
  FakeTable table{io};
  FakeGyro gyro{io, table, 100.0};
  store::RunStore st{":memory:"};
  std::unique_ptr<store::RunStore> st_file;  // a file database, for the lock test
  plan::Plan p;
  rig::RunnerOptions opt;
  explicit Bench(const std::string& text) : p(load(text)) {
    opt.handle_signals = false;
    opt.speed = 50.0;  // timeouts in device time run 50x faster
  }
  rig::RunOutcome run() {
    rig::Runner r(io, p, table, gyro, st, opt);
    return r.run();
  }
  /// Every sample the gyro delivered was stored, and the file is intact.
  void expect_all_stored(const rig::RunOutcome& o) {
    EXPECT_EQ(st.run(o.run_id).sample_count, static_cast<std::int64_t>(gyro.sent()));
    EXPECT_EQ(o.samples_stored, gyro.sent());
    EXPECT_EQ(st.integrity_check(), "ok");
  }
  void expect_aborted(const rig::RunOutcome& o, const std::string& reason_part) {
    EXPECT_EQ(o.status, store::RunStatus::aborted);
    EXPECT_NE(o.reason.find(reason_part), std::string::npos) << o.reason;
    const auto info = st.run(o.run_id);
    EXPECT_EQ(info.status, store::RunStatus::aborted);
    EXPECT_EQ(info.status_reason, o.reason);
    EXPECT_TRUE(table.has_command("stop_all"));
    EXPECT_TRUE(has_event(st, o.run_id, "abort", reason_part));
    EXPECT_EQ(gyro.state(), fogrig::drivers::Gyroscope::State::unconfigured);
    EXPECT_EQ(table.state(), fogrig::drivers::Turntable::State::unconfigured);
  }
};

TEST(Runner, CompletesALadderWithExactDwellsAndLiveFilter) {
  Bench b(plan_text());
  const auto o = b.run();
  ASSERT_EQ(o.status, store::RunStatus::completed) << o.reason;
  EXPECT_EQ(o.steps_completed, b.p.steps.size());
  EXPECT_EQ(o.frames_lost, 0u);
  EXPECT_TRUE(o.table_stopped_verified);
  EXPECT_TRUE(b.table.all_stopped());
  b.expect_all_stored(o);
  const auto segs = b.st.segments(o.run_id);
  ASSERT_EQ(segs.size(), b.p.steps.size());
  for (std::size_t i = 0; i < segs.size(); ++i) {
    EXPECT_EQ(segs[i].status, store::SegmentStatus::complete);
    EXPECT_EQ(segs[i].step_index, static_cast<std::int64_t>(i));
    ASSERT_TRUE(segs[i].dwell_start_index && segs[i].dwell_end_index);
    // Dwell in samples: rate_hz x dwell_s, whatever the wall time.
    EXPECT_EQ(*segs[i].dwell_end_index - *segs[i].dwell_start_index,
              std::llround(b.p.steps[i].dwell.count() * 100.0));
  }
  // The commanded rates reach the gyro in the dwell (fake: rate = table rate + 0.01).
  const auto samples = b.st.samples(o.run_id);
  for (std::size_t i = 1; i < segs.size(); ++i) {
    const auto k = static_cast<std::size_t>(*segs[i].dwell_start_index);
    EXPECT_NEAR(samples.rate_dps[k], *segs[i].input_axis_rate_dps + 0.01, 1e-9) << i;
  }
  // The live filter starts at the first dwell and covers every sample from there on.
  const auto f = b.st.filtered(o.run_id, "ckf");
  EXPECT_EQ(static_cast<std::int64_t>(f.size()),
            static_cast<std::int64_t>(samples.size()) - *segs[0].dwell_start_index);
  EXPECT_TRUE(b.table.has_command("set_rate 1 -20.000000"));
}

// A gyro whose frames arrive late (a serial backlog on a starved host, 60 ms of wall time =
// 300 samples here, from sample 150 on): each dwell must still hold only samples the gyro
// produced after the table reached its rate, not the previous rate's backlog.
TEST(Runner, DwellsStartAfterTheGyroBacklogNotAtTheNextArrival) {
  Bench b(plan_text());
  b.gyro.realtime_speed = b.opt.speed;
  b.gyro.lag = [](std::uint64_t i) { return i < 150 ? 0us : 60000us; };
  const auto o = b.run();
  ASSERT_EQ(o.status, store::RunStatus::completed) << o.reason;
  b.expect_all_stored(o);
  const auto segs = b.st.segments(o.run_id);
  const auto samples = b.st.samples(o.run_id);
  ASSERT_EQ(segs.size(), b.p.steps.size());
  for (std::size_t i = 0; i < segs.size(); ++i) {
    ASSERT_TRUE(segs[i].dwell_start_index && segs[i].dwell_end_index);
    EXPECT_EQ(*segs[i].dwell_end_index - *segs[i].dwell_start_index,
              std::llround(b.p.steps[i].dwell.count() * 100.0));
    int wrong = 0;
    for (auto k = *segs[i].dwell_start_index; k < *segs[i].dwell_end_index; ++k)
      if (std::abs(samples.rate_dps[static_cast<std::size_t>(k)] -
                   (*segs[i].input_axis_rate_dps + 0.01)) > 1e-9)
        ++wrong;
    EXPECT_EQ(wrong, 0) << "step " << i << ": dwell samples at another rate";
  }
  EXPECT_TRUE(has_event(b.st, o.run_id, "backlog", "behind the table"));
}

TEST(Runner, TableFaultAbortsAndStopsTheTable) {
  Bench b(plan_text());
  b.gyro.before_frame = [&](std::uint64_t n) {
    if (n == 350) b.table.inject_fault(1);
  };
  const auto o = b.run();
  b.expect_aborted(o, "FAULT");
  EXPECT_TRUE(has_event(b.st, o.run_id, "interlock", "table fault -> abort"));
  EXPECT_TRUE(o.table_stopped_verified);
  b.expect_all_stored(o);
  EXPECT_GE(b.st.run(o.run_id).sample_count, 350);
}

TEST(Runner, GyroStallAborts) {
  Bench b(plan_text());
  b.opt.long_stall_min_wall = 100ms;  // gap_max (2 s device) is 40 ms of wall time at speed 50
  b.gyro.before_frame = [&](std::uint64_t n) {
    if (n == 300) b.gyro.stall();
  };
  const auto o = b.run();
  b.expect_aborted(o, "gyro stall");
  EXPECT_TRUE(has_event(b.st, o.run_id, "stall"));
  b.expect_all_stored(o);
  EXPECT_EQ(b.st.run(o.run_id).sample_count, 300);
}

TEST(Runner, GyroUnplugAborts) {
  Bench b(plan_text());
  b.gyro.before_frame = [&](std::uint64_t n) {
    if (n == 420) b.gyro.unplug();
  };
  const auto o = b.run();
  b.expect_aborted(o, "gyro unplugged");
  EXPECT_TRUE(has_event(b.st, o.run_id, "unplug"));
  b.expect_all_stored(o);
  EXPECT_EQ(b.st.run(o.run_id).sample_count, 420);
}

TEST(Runner, LinkLossAbortsAndSaysTheStopWasNotConfirmed) {
  Bench b(plan_text());
  b.gyro.before_frame = [&](std::uint64_t n) {
    if (n == 380) b.table.lose_link();
  };
  const auto o = b.run();
  b.expect_aborted(o, "LINK_DOWN");
  EXPECT_FALSE(o.table_stopped_verified);
  EXPECT_TRUE(has_event(b.st, o.run_id, "stop", "watchdog"));
  b.expect_all_stored(o);
}

TEST(Runner, TemperatureOutOfRangeAborts) {
  Bench b(plan_text());
  b.gyro.before_frame = [&](std::uint64_t n) {
    if (n == 333) b.gyro.temperature_c = 75.0;
  };
  const auto o = b.run();
  b.expect_aborted(o, "temperature");
  b.expect_all_stored(o);
  const auto s = b.st.samples(o.run_id);
  ASSERT_GT(s.size(), 334u);
  EXPECT_EQ(s.temperature_c[332], 25.0);
  EXPECT_EQ(s.temperature_c[333], 75.0);
}

TEST(Runner, RecorderQueueFullAborts) {
  Bench b(plan_text());
  b.opt.recorder.max_queued_rows = 200;
  b.opt.recorder.commit_rows = 1 << 20;
  b.opt.recorder.commit_interval = 60s;  // the writer does not drain: the queue fills
  const auto o = b.run();
  b.expect_aborted(o, "queue full");
  EXPECT_EQ(b.st.integrity_check(), "ok");
  // What was accepted is all there: consecutive indices from 0.
  const auto s = b.st.samples(o.run_id);
  ASSERT_FALSE(s.size() == 0);
  EXPECT_EQ(s.sample_index.back(), static_cast<std::int64_t>(s.size()) - 1);
  // Nothing silently dropped: what was not stored is counted, in the outcome and the run.
  const auto info = b.st.run(o.run_id);
  EXPECT_GT(o.samples_not_stored, 0u);
  EXPECT_EQ(info.samples_not_stored, static_cast<std::int64_t>(o.samples_not_stored));
  EXPECT_EQ(info.rows_not_stored, static_cast<std::int64_t>(o.rows_not_stored));
  EXPECT_EQ(info.sample_count + info.samples_not_stored, static_cast<std::int64_t>(b.gyro.sent()));
}

TEST(Runner, SigintAborts) {
  Bench b(plan_text());
  b.opt.handle_signals = true;
  b.gyro.before_frame = [&](std::uint64_t n) {
    if (n == 250) std::raise(SIGINT);
  };
  const auto o = b.run();
  b.expect_aborted(o, "SIGINT");
  b.expect_all_stored(o);
}

// Event details are JSON (nlohmann): a reason with control characters (a tab, a newline, 0x01)
// is escaped in the counters event's details, not dropped, so it reads back as given.
TEST(Runner, AnAbortReasonWithControlCharactersIsEscapedInTheEventJson) {
  Bench b(plan_text());
  const std::string reason = "operator:\tline one\nline two \x01 end \"quoted\" \\";
  rig::Runner r(b.io, b.p, b.table, b.gyro, b.st, b.opt);
  b.gyro.before_frame = [&](std::uint64_t n) {
    if (n == 250) r.request_abort(reason);
  };
  const auto o = r.run();
  b.expect_aborted(o, "operator:");
  EXPECT_EQ(o.reason, reason);
  int counters = 0;
  for (const auto& e : b.st.events(o.run_id)) {
    if (e.kind != "counters") continue;
    ++counters;
    const auto j = nlohmann::json::parse(e.details_json);
    EXPECT_EQ(j["reason"].get<std::string>(), reason) << e.details_json;
    EXPECT_EQ(e.details_json.find('\n'), std::string::npos) << "raw newline in JSON text";
  }
  EXPECT_EQ(counters, 1);
}

// A stall longer than gap_max (2 s of device time: 40 ms at speed 50, here at least 50 ms of
// wall time) is gyro_stall's: with `pause` the table stops and the step repeats.
TEST(Runner, LongStallWithPausePolicyRepeatsTheStepAndCompletes) {
  Bench b(plan_text("", ""));
  b.p.interlocks.gyro_stall = plan::Reaction::pause;
  b.opt.long_stall_min_wall = 50ms;
  bool stalled = false;
  boost::asio::steady_timer t(b.io);
  b.gyro.before_frame = [&](std::uint64_t n) {
    if (n == 450 && !stalled) {
      stalled = true;
      b.gyro.stall();
      t.expires_after(400ms);
      t.async_wait([&](boost::system::error_code) { b.gyro.resume_stream(); });
    }
  };
  const auto o = b.run();
  ASSERT_EQ(o.status, store::RunStatus::completed) << o.reason;
  EXPECT_TRUE(has_event(b.st, o.run_id, "stall", "ms of device time"));
  EXPECT_TRUE(has_event(b.st, o.run_id, "interlock", "gyro stall -> pause"));
  EXPECT_TRUE(has_event(b.st, o.run_id, "pause"));
  EXPECT_TRUE(has_event(b.st, o.run_id, "resume"));
  const auto segs = b.st.segments(o.run_id);
  ASSERT_EQ(segs.size(), b.p.steps.size() + 1);  // the interrupted step, then its repeat
  int aborted = 0;
  for (const auto& s : segs) aborted += s.status == store::SegmentStatus::aborted;
  EXPECT_EQ(aborted, 1);
  b.expect_all_stored(o);
}

TEST(Runner, LinkLossWithPausePolicyWaitsForTheLinkAndRepeatsTheStep) {
  Bench b(plan_text());
  b.p.interlocks.link_loss = plan::Reaction::pause;
  bool lost = false;
  boost::asio::steady_timer t(b.io);
  b.gyro.before_frame = [&](std::uint64_t n) {
    if (n == 480 && !lost) {
      lost = true;
      b.table.lose_link();
      t.expires_after(30ms);
      t.async_wait([&](boost::system::error_code) { b.table.restore_link(); });
    }
  };
  const auto o = b.run();
  ASSERT_EQ(o.status, store::RunStatus::completed) << o.reason;
  EXPECT_TRUE(has_event(b.st, o.run_id, "interlock", "table link loss -> pause"));
  EXPECT_TRUE(has_event(b.st, o.run_id, "pause", "LINK_DOWN"));
  EXPECT_TRUE(has_event(b.st, o.run_id, "interlock", "table link loss cleared"));
  EXPECT_TRUE(has_event(b.st, o.run_id, "resume"));
  EXPECT_EQ(b.st.segments(o.run_id).size(), b.p.steps.size() + 1);
  b.expect_all_stored(o);
}

TEST(Runner, PauseThatDoesNotClearAbortsAfterThePauseTimeout) {
  Bench b(plan_text());
  b.p.interlocks.gyro_unplug = plan::Reaction::pause;
  b.p.interlocks.pause_timeout = fogrig::Seconds(2.0);  // 40 ms at speed 50
  b.gyro.before_frame = [&](std::uint64_t n) {
    if (n == 300) b.gyro.unplug();
  };
  const auto o = b.run();
  b.expect_aborted(o, "paused for longer than");
  EXPECT_NE(o.reason.find("gyro unplug"), std::string::npos) << o.reason;
  b.expect_all_stored(o);
}

TEST(Runner, MissingFramesAreGapEventsAndNaNForTheFilters) {
  Bench b(plan_text());
  b.gyro.before_frame = [&](std::uint64_t n) {
    if (n == 500) b.gyro.skip(7);
  };
  const auto o = b.run();
  ASSERT_EQ(o.status, store::RunStatus::completed) << o.reason;
  EXPECT_EQ(o.frames_lost, 7u);
  EXPECT_TRUE(has_event(b.st, o.run_id, "gap", "7 frames"));
  b.expect_all_stored(o);
  EXPECT_EQ(b.st.counters(o.run_id).missed_frames, 7);
  // Filter values stay keyed by raw samples: one per sample after the filter started.
  const auto segs = b.st.segments(o.run_id);
  const auto f = b.st.filtered(o.run_id, "ckf");
  EXPECT_EQ(static_cast<std::int64_t>(f.size()),
            b.st.run(o.run_id).sample_count - *segs[0].dwell_start_index);
}

std::size_t count_commands(const FakeTable& t, const std::string& c) {
  return static_cast<std::size_t>(std::count(t.commands().begin(), t.commands().end(), c));
}

// The issue's starved host: the gyro goes quiet for a moment (stall events) and then delivers
// every frame, none missed. That is no interruption: no pause, no repeat, no new segment, one
// coalesced event (at most one a second), every dwell exactly its planned length.
TEST(Runner, StallsWithoutLostFramesAreCoalescedEventsNotPauses) {
  Bench b(plan_text());
  b.p.interlocks.gyro_stall = plan::Reaction::pause;  // what paused (and repeated) before
  b.p.interlocks.gap_max = std::chrono::milliseconds(600000);
  b.opt.long_stall_min_wall = 20s;  // never reached: the stalls last ~15 ms
  std::vector<bool> done(5, false);
  boost::asio::steady_timer t(b.io);
  b.gyro.before_frame = [&](std::uint64_t n) {
    for (std::size_t k = 0; k < done.size(); ++k)
      if (n == 250 + 50 * k && !done[k]) {
        done[k] = true;
        b.gyro.stall();
        t.expires_after(15ms);
        t.async_wait([&](boost::system::error_code) { b.gyro.resume_stream(); });
      }
  };
  const auto t0 = std::chrono::steady_clock::now();
  const auto o = b.run();
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(o.status, store::RunStatus::completed) << o.reason;
  EXPECT_EQ(o.frames_lost, 0u);
  EXPECT_EQ(o.stalls_without_loss, 5u);
  EXPECT_EQ(o.gaps, 0u);
  EXPECT_FALSE(has_event(b.st, o.run_id, "pause"));
  EXPECT_FALSE(has_event(b.st, o.run_id, "interlock"));
  EXPECT_FALSE(has_event(b.st, o.run_id, "repeat"));
  b.expect_all_stored(o);
  const auto segs = b.st.segments(o.run_id);
  ASSERT_EQ(segs.size(), b.p.steps.size());  // no new segment
  for (std::size_t i = 0; i < segs.size(); ++i) {
    EXPECT_EQ(segs[i].status, store::SegmentStatus::complete);
    ASSERT_TRUE(segs[i].dwell_start_index && segs[i].dwell_end_index);
    EXPECT_EQ(*segs[i].dwell_end_index - *segs[i].dwell_start_index,
              std::llround(b.p.steps[i].dwell.count() * 100.0));
  }
  // Coalesced: the first at once, the rest at most one a second (the last one at the end).
  std::int64_t reported = 0, events = 0;
  std::optional<std::int64_t> prev;
  for (const auto& e : b.st.events(o.run_id)) {
    if (e.kind != "stall") continue;
    EXPECT_EQ(e.severity, store::Severity::info) << e.message;
    EXPECT_NE(e.message.find("no frame missed"), std::string::npos) << e.message;
    const auto j = nlohmann::json::parse(e.details_json);
    reported += j["stalls"].get<std::int64_t>();
    EXPECT_EQ(j["frames_missed"], 0);
    ++events;
    prev = e.t_ns;
  }
  EXPECT_EQ(reported, 5);
  EXPECT_GE(events, 1);
  EXPECT_LE(events, 2 + static_cast<std::int64_t>(wall_s));
  EXPECT_LT(events, 5);
  EXPECT_EQ(count_commands(b.table, "stop_all"), 1u);  // the final stop only
}

// A plan whose first step is a long rest dwell (20 s = 2000 samples at 100 Hz), then a rate.
std::string long_dwell_plan(const std::string& on_gap) {
  return R"(name = "gaps"
)" + fogrig::test::fake_bench_toml() + R"([interlocks]
gyro_stall = "abort"
on_gap = ")" + on_gap + R"("
[[steps]]
kind = "rest"
accel_dps2 = 100.0
dwell_s = 20.0
[[steps]]
kind = "rate"
axis = 1
rate_dps = 10.0
accel_dps2 = 100.0
dwell_s = 1.0
)";
}

// A stall with 30 frames lost (0.3 s of device time, under gap_max) in the middle of the dwell:
// the table keeps running, the gap is recorded where it was, and on_gap decides the dwell.
struct GapRun {
  explicit GapRun(const std::string& on_gap) : b(long_dwell_plan(on_gap)) {
    b.gyro.before_frame = [this](std::uint64_t n) {
      if (n == 1000 && !stalled) {
        stalled = true;
        b.gyro.stall();
        b.gyro.skip(30);
        t.expires_after(15ms);
        t.async_wait([this](boost::system::error_code) { b.gyro.resume_stream(); });
      }
    };
    o = b.run();
  }
  Bench b;
  boost::asio::steady_timer t{b.io};
  bool stalled = false;
  rig::RunOutcome o;

  void expect_one_gap_in_the_dwell(const std::string& action, std::int64_t segment) {
    ASSERT_EQ(o.status, store::RunStatus::completed) << o.reason;
    EXPECT_EQ(o.frames_lost, 30u);
    EXPECT_FALSE(has_event(b.st, o.run_id, "pause"));
    EXPECT_FALSE(has_event(b.st, o.run_id, "interlock"));
    EXPECT_EQ(count_commands(b.table, "stop_all"), 1u);  // the final stop only: it kept running
    b.expect_all_stored(o);
    const auto gaps = b.st.gaps(o.run_id);
    ASSERT_EQ(gaps.size(), 1u);
    EXPECT_EQ(gaps[0].frames_missed, 30);
    EXPECT_EQ(gaps[0].phase, "dwell");
    EXPECT_EQ(gaps[0].action, action);
    EXPECT_EQ(gaps[0].segment_index, segment);
    EXPECT_EQ(gaps[0].device_end_t_ns - gaps[0].device_start_t_ns, 30 * 10'000'000LL);
    // "where": the first sample after it, whose device time ends the gap.
    const auto s = b.st.samples(o.run_id);
    const auto k = static_cast<std::size_t>(gaps[0].sample_index);
    ASSERT_LT(k, s.size());
    EXPECT_EQ(s.device_t_ns[k], gaps[0].device_end_t_ns);
    EXPECT_EQ(s.device_t_ns[k] - s.device_t_ns[k - 1], 31 * 10'000'000LL);
    EXPECT_EQ(b.st.counters(o.run_id).gaps, 1);
  }
  [[nodiscard]] std::int64_t dwell_samples(const store::Segment& g) const {
    return *g.dwell_end_index - *g.dwell_start_index;
  }
  [[nodiscard]] std::int64_t dwell_device_ns(const store::Segment& g) {
    const auto s = b.st.samples(o.run_id);
    return s.device_t_ns[static_cast<std::size_t>(*g.dwell_end_index)] -
           s.device_t_ns[static_cast<std::size_t>(*g.dwell_start_index)];
  }
};

TEST(Runner, ShortGapInADwellContinuesByDefault) {
  GapRun r("continue");
  r.expect_one_gap_in_the_dwell("continue", 0);
  const auto segs = r.b.st.segments(r.o.run_id);
  ASSERT_EQ(segs.size(), r.b.p.steps.size());  // no new segment
  EXPECT_EQ(segs[0].status, store::SegmentStatus::complete);
  // The dwell keeps its planned device-time length (20 s): 30 samples fewer.
  EXPECT_EQ(r.dwell_device_ns(segs[0]), 20'000'000'000LL);
  EXPECT_EQ(r.dwell_samples(segs[0]), 2000 - 30);
  EXPECT_EQ(segs[0].dwell_gaps, 1);
  EXPECT_EQ(segs[0].dwell_gap_frames, 30);
  EXPECT_EQ(segs[1].dwell_gaps, 0);
}

TEST(Runner, ShortGapInADwellWithExtendLengthensTheDwellByTheGap) {
  GapRun r("extend");
  r.expect_one_gap_in_the_dwell("extend", 0);
  const auto segs = r.b.st.segments(r.o.run_id);
  ASSERT_EQ(segs.size(), r.b.p.steps.size());
  EXPECT_EQ(r.dwell_samples(segs[0]), 2000);                           // the planned samples
  EXPECT_EQ(r.dwell_device_ns(segs[0]), 20'000'000'000LL + 300'000'000LL);  // + the gap
  EXPECT_EQ(segs[0].dwell_gap_frames, 30);
  EXPECT_TRUE(has_event(r.b.st, r.o.run_id, "gap", "extended by 300.0 ms"));
}

TEST(Runner, ShortGapInADwellWithRepeatRepeatsTheStepWithoutStoppingTheTable) {
  GapRun r("repeat");
  r.expect_one_gap_in_the_dwell("repeat", 0);
  const auto segs = r.b.st.segments(r.o.run_id);
  ASSERT_EQ(segs.size(), r.b.p.steps.size() + 1);
  EXPECT_EQ(segs[0].status, store::SegmentStatus::aborted);
  EXPECT_EQ(segs[1].step_index, 0);
  EXPECT_EQ(segs[1].status, store::SegmentStatus::complete);
  EXPECT_EQ(r.dwell_samples(segs[1]), 2000);
  EXPECT_EQ(segs[1].dwell_gaps, 0);
  EXPECT_TRUE(has_event(r.b.st, r.o.run_id, "repeat", "on_gap = repeat"));
}

// A gap as long as gap_max (here 500 frames = 5 s of device time, no stall event at all) is
// gyro_stall's, judged by the frames.
TEST(Runner, GapLongerThanGapMaxIsAGyroStall) {
  Bench b(long_dwell_plan("continue"));
  b.gyro.before_frame = [&](std::uint64_t n) {
    if (n == 1000) b.gyro.skip(500);
  };
  const auto o = b.run();
  b.expect_aborted(o, "gyro stall: 500 frames lost");
  const auto gaps = b.st.gaps(o.run_id);
  ASSERT_EQ(gaps.size(), 1u);
  EXPECT_EQ(gaps[0].action, "gyro_stall");
}

// Another connection holds the database's write lock for 6 s (longer than the 5 s busy timeout)
// from early in the run until after its end: the run completes, every sample is stored, the
// status is right, and the lock was reported. (Before: "database is locked" aborted the run,
// its status stayed `running` and the samples of the lock's time were dropped.)
TEST(Runner, ADatabaseLockedLongerThanTheBusyTimeoutLosesNothing) {
  fogrig::test::TempDir dir;
  Bench b(long_dwell_plan("continue"));
  b.st_file = std::make_unique<store::RunStore>(dir.file("run.db"));
  b.opt.speed = 10.0;
  b.gyro.realtime_speed = 10.0;  // 1000 frames a second of wall time: the run lasts ~2 s
  SQLite::Database other(dir.file("run.db"), SQLite::OPEN_READWRITE);
  std::thread release;
  boost::asio::steady_timer lock(b.io);  // the fake's real-time mode has no before_frame
  lock.expires_after(200ms);
  lock.async_wait([&](boost::system::error_code ec) {
    if (ec) return;
    other.exec("BEGIN EXCLUSIVE");
    release = std::thread([&] {
      std::this_thread::sleep_for(6s);
      other.exec("COMMIT");
    });
  });
  rig::Runner r(b.io, b.p, b.table, b.gyro, *b.st_file, b.opt);
  const auto o = r.run();
  ASSERT_TRUE(release.joinable()) << "the lock was never taken";
  release.join();
  auto& st = *b.st_file;
  ASSERT_EQ(o.status, store::RunStatus::completed) << o.reason;
  EXPECT_TRUE(o.status_written);
  const auto info = st.run(o.run_id);
  EXPECT_EQ(info.status, store::RunStatus::completed);
  EXPECT_EQ(info.sample_count, static_cast<std::int64_t>(b.gyro.sent()));
  EXPECT_EQ(o.samples_not_stored, 0u);
  EXPECT_EQ(o.rows_not_stored, 0u);
  EXPECT_EQ(info.samples_not_stored, 0);
  EXPECT_TRUE(has_event(st, o.run_id, "store", "has taken no commit for"));
  EXPECT_EQ(st.integrity_check(), "ok");
}

// Command hints (docs/plans.md "Command hints"): every rate change the runner commands is a
// "hint" event with the interval the command was given in, its change along the input axis and
// acceleration, then the AT_RATE that settled it; a cskf in the plan gets them live, so its
// transition flags cover the command, on the raw sample index (the filters start at the first
// dwell: input ordinal != sample index).
TEST(Runner, RateCommandsAreHintsForTheFiltersThatTakeThem) {
  std::string text = plan_text();
  const std::string ckf = R"([[filters]]
type = "ckf"
params = { model = "dynamic", ar_fit_samples = 100 }
)";
  text.replace(text.find(ckf), ckf.size(),
               ckf + "[[filters]]\ntype = \"cskf\"\nparams = { ar_fit_samples = 100 }\n");
  Bench b(text);
  const auto o = b.run();
  ASSERT_EQ(o.status, store::RunStatus::completed) << o.reason;
  const auto segs = b.st.segments(o.run_id);
  struct H {
    double sample, spread, delta, accel;
  };
  std::vector<H> commands;
  std::vector<double> at_rate;
  for (const auto& e : b.st.events(o.run_id)) {
    if (e.kind != "hint") continue;
    const auto j = nlohmann::json::parse(e.details_json);
    if (j["type"] == "command")
      commands.push_back({j["sample"].get<double>(), j["spread_samples"].get<double>(),
                          j["delta_dps"].get<double>(), j["accel_dps2"].get<double>()});
    else
      at_rate.push_back(j["sample"].get<double>());
  }
  // The rest at the start changes nothing; every rung of the ladder changes the rate.
  ASSERT_EQ(commands.size(), segs.size() - 1);
  ASSERT_EQ(at_rate.size(), commands.size());
  const auto cskf = b.st.filtered(o.run_id, "cskf");
  const std::int64_t first = cskf.sample_index.front();
  for (std::size_t i = 1; i < segs.size(); ++i) {
    const auto& h = commands[i - 1];
    EXPECT_NEAR(h.delta, *segs[i].input_axis_rate_dps - *segs[i - 1].input_axis_rate_dps, 1e-6);
    EXPECT_EQ(h.accel, 100.0);
    EXPECT_GE(h.spread, 0.0);
    // Sent after the last sample before the step began, acknowledged before its dwell; the
    // AT_RATE came after that.
    EXPECT_GE(h.sample, static_cast<double>(*segs[i].settle_start_index) - 2.0) << i;
    EXPECT_LE(h.sample + h.spread, static_cast<double>(*segs[i].dwell_start_index) + 1.0) << i;
    EXPECT_GE(at_rate[i - 1], h.sample + h.spread - 1.0) << i;
    // The live cskf's transition flag covers [sample, sample + spread] (raw indices).
    for (auto k = static_cast<std::int64_t>(std::ceil(h.sample));
         k <= static_cast<std::int64_t>(std::floor(h.sample + h.spread)); ++k)
      EXPECT_TRUE(cskf.flag[static_cast<std::size_t>(k - first)] & 1) << "step " << i << " " << k;
  }
  // The CKF took no hints: its flags stay 0.
  for (const auto f : b.st.filtered(o.run_id, "ckf").flag) ASSERT_EQ(f, 0);
}

TEST(Runner, ResumeContinuesAfterTheLastCompletedStep) {
  Bench b(plan_text());
  b.gyro.before_frame = [&](std::uint64_t n) {
    if (n == 520) b.table.inject_fault(1);
  };
  const auto first = b.run();
  ASSERT_EQ(first.status, store::RunStatus::aborted);
  ASSERT_TRUE(first.last_completed_step.has_value());
  const auto next = rig::resume_step(b.st, first.run_id, b.p);
  EXPECT_EQ(next, *first.last_completed_step + 1);

  b.table.clear_fault(1);
  b.gyro.before_frame = nullptr;
  b.opt.first_step = next;
  b.opt.resume_of = first.run_id;
  rig::Runner r2(b.io, b.p, b.table, b.gyro, b.st, b.opt);
  const auto second = r2.run();
  ASSERT_EQ(second.status, store::RunStatus::completed) << second.reason;
  EXPECT_EQ(b.st.run(second.run_id).resume_of, first.run_id);
  const auto segs = b.st.segments(second.run_id);
  ASSERT_EQ(segs.size(), b.p.steps.size() - next);
  EXPECT_EQ(segs.front().step_index, static_cast<std::int64_t>(next));
  EXPECT_THROW((void)rig::resume_step(b.st, second.run_id, b.p), std::invalid_argument);
}

// What the live views receive, for the tests.
struct CaptureSink : rig::LiveSink {
  rig::LiveRunInfo info;
  std::vector<rig::LiveEvent> events;
  std::vector<rig::LiveSample> samples;
  void on_run_started(const rig::LiveRunInfo& i) override { info = i; }
  void on_sample(const rig::LiveSample& s) override { samples.push_back(s); }
  void on_filtered(const rig::LiveFiltered&) override {}
  void on_table(std::span<const rig::LiveAxis>) override {}
  void on_progress(const rig::LiveProgress&) override {}
  void on_counters(const rig::LiveCounters&) override {}
  void on_event(const rig::LiveEvent& e) override { events.push_back(e); }
  void on_run_finished(const std::string&, const std::string&) override {}
};

// Issue 16: a resumption is one logical run with its origin (the calibration takes both runs'
// dwells, two runs of it are refused as "independent" ones), it expects the duration of its
// remaining steps only (it printed the whole plan's), and its messages print numbers for people
// ("device speed x50", not "x50.000000") and device time.
TEST(Runner, AResumptionIsOneLogicalRunAndExpectsOnlyItsRemainingSteps) {
  Bench b(plan_text());
  CaptureSink first_sink;
  b.opt.sinks.push_back(&first_sink);
  b.gyro.before_frame = [&](std::uint64_t n) {
    if (n == 520) b.table.inject_fault(1);
  };
  const auto first = b.run();
  ASSERT_EQ(first.status, store::RunStatus::aborted);
  const auto tl = plan::compute_timeline(b.p);
  EXPECT_DOUBLE_EQ(first_sink.info.expected_duration_s, tl.total.count());
  bool speed_said = false;
  for (const auto& e : first_sink.events) {
    if (e.kind != "start") continue;
    EXPECT_NE(e.message.find("device speed x50"), std::string::npos) << e.message;
    EXPECT_EQ(e.message.find("x50.0"), std::string::npos) << e.message;
    speed_said = true;
  }
  EXPECT_TRUE(speed_said);
  // Device time: samples count from the first one; events carry the newest sample's.
  ASSERT_FALSE(first_sink.samples.empty());
  EXPECT_EQ(first_sink.samples.front().device_t_s, 0.0);
  EXPECT_NEAR(first_sink.samples[100].device_t_s, 1.0, 1e-9);  // 100 Hz, no gap
  bool abort_timed = false;
  for (const auto& e : first_sink.events)
    if (e.kind == "abort") abort_timed = std::isfinite(e.device_t_s) && e.device_t_s > 5.0;
  EXPECT_TRUE(abort_timed);

  b.table.clear_fault(1);
  b.gyro.before_frame = nullptr;
  const auto next = rig::resume_step(b.st, first.run_id, b.p);
  CaptureSink second_sink;
  b.opt.sinks = {&second_sink};
  b.opt.first_step = next;
  b.opt.resume_of = first.run_id;
  rig::Runner r2(b.io, b.p, b.table, b.gyro, b.st, b.opt);
  const auto second = r2.run();
  ASSERT_EQ(second.status, store::RunStatus::completed) << second.reason;
  ASSERT_GT(next, 0u);
  EXPECT_DOUBLE_EQ(second_sink.info.expected_duration_s,
                   tl.total.count() - tl.steps[next].start.count());
  EXPECT_LT(second_sink.info.expected_duration_s, tl.total.count());

  const auto lr = store::logical_run(b.st.list_runs(), second.run_id);
  EXPECT_EQ(lr.root, first.run_id);
  EXPECT_EQ(lr.runs, (std::vector<store::RunId>{first.run_id, second.run_id}));
  EXPECT_EQ(lr.status, store::RunStatus::completed);
  EXPECT_EQ(store::logical_run(b.st.list_runs(), first.run_id).runs, lr.runs);
  const auto groups = store::logical_runs(b.st.list_runs(), {second.run_id, first.run_id});
  ASSERT_EQ(groups.size(), 1u);
  // The calibration of either run is that of the logical run: every complete dwell of both.
  const store::RunId ids[] = {second.run_id};
  const auto cal = rig::analysis::calibration_json(b.st, ids);
  const auto& c = cal["runs"][0];
  EXPECT_EQ(c["logical_run"]["runs"], (nlohmann::json{first.run_id, second.run_id}));
  std::size_t complete = 0;
  for (const store::RunId id : lr.runs)
    for (const auto& g : b.st.segments(id))
      complete += g.status == store::SegmentStatus::complete ? 1 : 0;
  EXPECT_EQ(c["segments"].size(), complete);
  EXPECT_EQ(complete, b.p.steps.size());  // each step's dwell once, across the two runs
  EXPECT_TRUE(cal["repeatability"].is_null());
  const store::RunId both[] = {first.run_id, second.run_id};
  try {
    (void)rig::analysis::calibration_json(b.st, both);
    ADD_FAILURE() << "two runs of one logical run were calibrated as independent runs";
  } catch (const rig::analysis::AnalysisError& e) {
    EXPECT_EQ(e.kind(), rig::analysis::AnalysisError::Kind::bad_request);
    EXPECT_NE(std::string(e.what()).find("one logical run"), std::string::npos) << e.what();
  }
}

}  // namespace

namespace {

// The terminal view on a pipe: the run id first, one line per step, warnings, the end.
TEST(ProgressSink, PlainLinesPerStepWhenNotATty) {
  char* buf = nullptr;
  std::size_t len = 0;
  std::FILE* f = open_memstream(&buf, &len);
  ASSERT_NE(f, nullptr);
  {
    Bench b(plan_text());
    rig::ProgressSink sink(f, /*tty=*/false, std::chrono::hours(1));
    b.opt.sinks.push_back(&sink);
    b.gyro.before_frame = [&](std::uint64_t n) {
      if (n == 500) b.gyro.skip(3);
    };
    const auto o = b.run();
    ASSERT_EQ(o.status, store::RunStatus::completed);
  }
  std::fclose(f);
  const std::string out(buf, len);
  std::free(buf);
  EXPECT_EQ(out.rfind("run 1: plan 'unit', 5 steps", 0), 0u) << out;
  for (int i = 1; i <= 5; ++i)
    EXPECT_NE(out.find("step " + std::to_string(i) + "/5 "), std::string::npos) << i << out;
  EXPECT_NE(out.find("warning gap: 3 frames missing"), std::string::npos) << out;
  EXPECT_NE(out.find("run 1 completed"), std::string::npos) << out;
  EXPECT_EQ(out.find('\r'), std::string::npos);  // no in-place rewriting on a pipe
}

TEST(ProgressSink, TtyLineShowsStepRatesAndTimeLeft) {
  rig::ProgressSink sink(stdout, true);
  rig::LiveProgress p;
  p.step_index = 2;
  p.step_count = 7;
  p.phase = "dwell";
  p.commanded_dps = -20.0;
  p.measured_dps = -19.99;
  p.step_left_s = 1.4;
  p.run_left_s = 125.0;
  rig::LiveCounters c;
  c.frames = 1234;
  c.samples_stored = 1200;
  c.missed = 2;
  sink.on_counters(c);
  const auto line = sink.line(p);
  EXPECT_NE(line.find("step 3/7 dwell"), std::string::npos) << line;
  EXPECT_NE(line.find("cmd   -20.000 deg/s"), std::string::npos) << line;
  EXPECT_NE(line.find("meas   -19.990 deg/s"), std::string::npos) << line;
  EXPECT_NE(line.find("step left 0:01"), std::string::npos) << line;
  EXPECT_NE(line.find("run left 2:05"), std::string::npos) << line;
  EXPECT_NE(line.find("stored 1200 lost 2"), std::string::npos) << line;
}

// ---- settle: the telemetry must show THIS command (issue 15 §1) ------------------------------

// plan_text()'s devices, limits and filter, with one position step instead of its steps.
std::string position_plan() {
  auto text = plan_text();
  return text.substr(0, text.find("[[steps]]")) + R"([[steps]]
kind = "position"
axis = 1
position_deg = 90.0
slew_dps = 30.0
accel_dps2 = 60.0
settle_timeout_s = 20.0
dwell_s = 1.0
)";
}

TEST(RunnerSettle, PositionStepSettlesAtTheTargetItCommanded) {
  Bench b(position_plan());
  b.table.hold_position(1, 0.0);  // IN_POSITION at 0 deg from an earlier move
  const auto o = b.run();
  ASSERT_EQ(o.status, store::RunStatus::completed) << o.reason;
  const auto segs = b.st.segments(o.run_id);
  ASSERT_EQ(segs.size(), 1u);
  EXPECT_TRUE(segs[0].dwell_start_index.has_value());
  EXPECT_NEAR(b.table.telemetry().axis(1).position().value, 90.0, 1e-6);
}

// A table that acknowledges the move but never applies it (a GO that was no edge) still shows
// IN_POSITION at 0 deg: that flag is not this command's, and no dwell may be recorded on it.
TEST(RunnerSettle, AStaleInPositionAtTheOldTargetIsNotTheSettle) {
  Bench b(position_plan());
  b.table.hold_position(1, 0.0);
  b.table.deaf = true;
  const auto o = b.run();
  b.expect_aborted(o, "in_position not reached");
  const auto segs = b.st.segments(o.run_id);
  ASSERT_EQ(segs.size(), 1u);
  EXPECT_FALSE(segs[0].dwell_start_index.has_value()) << "a dwell was recorded at 0 deg";
}

// The gyro sends at another rate than the plan's: the run is refused at connect, naming both,
// before the table is even connected (nothing moved, nothing recorded).
TEST(RunnerSettle, GyroAtAnotherRateIsRefusedBeforeAnythingMoves) {
  Bench b(plan_text());
  b.gyro.configure_error = make_error_code(fogrig::errc::rate_mismatch);
  b.gyro.rate.assumed_hz = 100.0;
  b.gyro.rate.measured_hz = 10.0;
  b.gyro.rate.frames = 5;
  b.gyro.rate.span = fogrig::Seconds(0.5);
  const auto o = b.run();
  EXPECT_EQ(o.status, store::RunStatus::aborted);
  EXPECT_NE(o.reason.find("10.0 Hz"), std::string::npos) << o.reason;
  EXPECT_NE(o.reason.find("rate_hz is 100 Hz"), std::string::npos) << o.reason;
  EXPECT_FALSE(o.table_connected);
  EXPECT_FALSE(b.table.has_command("configure"));
  EXPECT_TRUE(b.st.segments(o.run_id).empty());
  EXPECT_EQ(b.st.run(o.run_id).sample_count, 0);
}

}  // namespace

namespace {
// Issue 16: endpoints for people. A run whose RTU table does not answer names the link as the
// drivers describe it ("rtu:/dev/x 19200 8O2"; it said "table rtu:/dev/x", without the line).
TEST(RunnerConnect, AnRtuTableThatDoesNotAnswerIsNamedWithItsLineSettings) {
  std::string text = plan_text();
  const std::string tcp = "tcp = \"127.0.0.1:1502\"";
  const auto at = text.find(tcp);
  ASSERT_NE(at, std::string::npos);
  text.replace(at, tcp.size(),
               "rtu = \"/dev/fake-table\"\nrtu_baud = 19200\nrtu_parity = \"O\"\nrtu_stop_bits = 2");
  Bench b(text);
  b.table.configure_error = make_error_code(fogrig::errc::timeout);
  const auto o = b.run();
  EXPECT_EQ(o.status, store::RunStatus::aborted);
  EXPECT_NE(o.reason.find("table rtu:/dev/fake-table 19200 8O2"), std::string::npos) << o.reason;
  EXPECT_EQ(rig::table_endpoint(b.p.devices.table).describe(), "rtu:/dev/fake-table 19200 8O2");
}
}  // namespace
