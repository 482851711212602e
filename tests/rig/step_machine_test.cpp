// The runner's step machine (rig/run/step_machine.hpp) on its own: events in, commands out, in
// device time, no sockets, no threads, no clock. Every step kind (rate, position, sine, rest,
// dwell, wait until time / at_rate / temperature; ladders and repeats expand into these), every
// interlock (table fault, link loss, gyro stall, gyro unplug, temperature) under both policies
// (abort, pause), gaps under every on_gap policy and beyond gap_max, timeouts, and the
// operator's stop.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "fogrig/rig/plan_loader.hpp"
#include "run/interlock_supervisor.hpp"
#include "run/sample_gate.hpp"
#include "run/step_machine.hpp"
#include "fake_bench_plan.hpp"

namespace {

namespace rig = fogrig::rig;
namespace plan = fogrig::rig::plan;
namespace store = fogrig::rig::store;
using rig::Cause;
using rig::Command;
using rig::Commands;
using rig::GapAction;
using rig::RunState;
using rig::StepMachine;
using rig::TableView;
using K = Command::Kind;

/// A plan at 100 Hz with axes 1 and 2 configured, `interlocks` and `steps` as given.
plan::Plan load(const std::string& steps, const std::string& interlocks = "") {
  const std::string text = R"(name = "machine"
)" + fogrig::test::fake_bench_toml() + R"([limits.axis2]
max_rate_dps = 100.0
max_accel_dps2 = 100.0
[interlocks]
)" + interlocks + R"(
[defaults]
axis = 1
accel_dps2 = 100.0
)" + steps;
  auto r = plan::parse_plan(text, "machine.toml");
  for (const auto& d : r.diagnostics)
    if (d.severity == plan::Severity::error) ADD_FAILURE() << plan::format(d);
  EXPECT_TRUE(r.ok());
  return r.ok() ? *r.plan : plan::Plan{};
}

std::vector<K> kinds(const Commands& cs) {
  std::vector<K> k;
  for (const auto& c : cs) k.push_back(c.kind);
  return k;
}

const Command* find(const Commands& cs, K k) {
  for (const auto& c : cs)
    if (c.kind == k) return &c;
  return nullptr;
}

const Command* find_event(const Commands& cs, const std::string& kind) {
  for (const auto& c : cs)
    if (c.kind == K::event && c.event_kind == kind) return &c;
  return nullptr;
}

/// The table with every axis in `axes` confirming this run's command, at poll `poll`.
TableView view(std::uint64_t poll, std::initializer_list<int> axes = {}) {
  TableView v;
  v.poll = poll;
  for (const int a : axes) v.confirmed[static_cast<std::size_t>(a)] = true;
  return v;
}

/// Drives a machine: connects it, feeds samples (each recorded then seen, as the runner does)
/// and keeps the sample index.
struct Drive {
  plan::Plan p;
  StepMachine m;
  std::int64_t next = 0;
  explicit Drive(plan::Plan plan_) : p(std::move(plan_)), m(p) {}

  /// One sample; all commands it caused.
  Commands sample(double temperature_c = 25.0, bool before_gate = false, bool link_up = true) {
    Commands out = m.sample_recorded(next, before_gate);
    const auto more = m.sample_seen(next, before_gate, temperature_c, link_up);
    out.insert(out.end(), more.begin(), more.end());
    ++next;
    return out;
  }
  /// `n` samples; the commands of all of them.
  Commands samples(int n, double temperature_c = 25.0) {
    Commands out;
    for (int i = 0; i < n; ++i) {
      const auto c = sample(temperature_c);
      out.insert(out.end(), c.begin(), c.end());
    }
    return out;
  }
  /// Samples until a command of kind `k` comes out; how many it took (-1: not within `limit`).
  int samples_until(K k, Commands* got = nullptr, int limit = 100000) {
    for (int i = 1; i <= limit; ++i) {
      const auto c = sample();
      if (find(c, k)) {
        if (got) *got = c;
        return i;
      }
    }
    return -1;
  }
  /// connect, then the first step's command acknowledged with the table showing `t`.
  Commands start(const TableView& t = view(0)) {
    const auto c = m.connected();
    EXPECT_TRUE(find(c, K::move));
    return m.command_done(t);
  }
};

// ---- step kinds -------------------------------------------------------------------------------

TEST(StepMachine, RateStepCommandsSettlesAtRateHoldsAndDwellsItsSamples) {
  Drive d(load(R"([[steps]]
kind = "rate"
rate_dps = 10.0
settle_s = 0.5
dwell_s = 1.0
)"));
  EXPECT_STREQ(d.m.progress_phase(), "connect");
  const auto c = d.m.connected();
  ASSERT_EQ(kinds(c), (std::vector<K>{K::event, K::begin_segment, K::event, K::move}));
  EXPECT_EQ(c[1].segment.kind, "rate");
  EXPECT_EQ(c[1].segment.commanded_rate_dps, 10.0);
  EXPECT_EQ(c[1].segment.input_axis_rate_dps, 10.0);
  EXPECT_EQ(c[2].event_kind, "step");
  EXPECT_NE(c[2].message.find("step 1/1"), std::string::npos);
  EXPECT_EQ(c[3].step, 0u);
  EXPECT_TRUE(d.m.current(c[3].generation));
  EXPECT_STREQ(d.m.progress_phase(), "command");
  EXPECT_EQ(d.m.commanded_dps(), 10.0);

  // Acknowledged at poll 3: the settle waits for AT_RATE confirmed by a later poll.
  const auto done = d.m.command_done(view(3, {1}));
  ASSERT_EQ(kinds(done), (std::vector<K>{K::arm_timeout}));
  EXPECT_DOUBLE_EQ(done[0].timeout.count(), 60.0);
  EXPECT_STREQ(d.m.progress_phase(), "settle");
  EXPECT_TRUE(d.m.telemetry(view(4)).empty()) << "not yet confirmed";
  EXPECT_TRUE(d.samples(20).empty()) << "samples do not settle a criterion";
  const auto settled = d.m.telemetry(view(5, {1}));
  EXPECT_EQ(kinds(settled), (std::vector<K>{K::cancel_timeout, K::confirm_hint, K::gate}));
  EXPECT_STREQ(d.m.progress_phase(), "settle");
  EXPECT_STREQ(d.m.gap_phase(), "hold");

  // The hold is 50 samples; the dwell starts at the sample after it and holds 100.
  Commands got;
  const auto first = d.next;
  EXPECT_EQ(d.samples_until(K::dwell_start, &got), 50);
  EXPECT_EQ(find(got, K::dwell_start)->sample, first + 50);
  EXPECT_STREQ(d.m.progress_phase(), "dwell");
  EXPECT_EQ(d.samples_until(K::dwell_end, &got), 100);
  EXPECT_EQ(find(got, K::dwell_end)->sample, first + 150);
  EXPECT_EQ(kinds(got), (std::vector<K>{K::dwell_end, K::end_segment, K::next_step}));
  EXPECT_EQ(find(got, K::end_segment)->segment_status, store::SegmentStatus::complete);
  EXPECT_EQ(d.m.steps_completed(), 1u);
  EXPECT_EQ(d.m.last_completed_step(), 0u);
  EXPECT_STREQ(d.m.progress_phase(), "dwell") << "between steps: the phase that ended";
  EXPECT_STREQ(d.m.gap_phase(), "between");
  EXPECT_TRUE(d.samples(5).empty());

  const auto fin = d.m.start_step();
  ASSERT_EQ(kinds(fin), (std::vector<K>{K::event, K::finish}));
  EXPECT_EQ(fin[0].event_kind, "finish");
  EXPECT_EQ(fin[1].run_status, store::RunStatus::completed);
  EXPECT_TRUE(d.m.stopping());
  EXPECT_STREQ(d.m.progress_phase(), "stopping");
  d.m.done();
  EXPECT_STREQ(d.m.progress_phase(), "done");
}

TEST(StepMachine, AnAtRateFlagFromBeforeTheCommandIsNotTheSettle) {
  Drive d(load("[[steps]]\nkind = \"rate\"\nrate_dps = 5.0\ndwell_s = 1.0\n"));
  d.start(view(7, {1}));
  // Confirmed, but in the poll the command was acknowledged with: not after it.
  EXPECT_TRUE(d.m.telemetry(view(7, {1})).empty());
  EXPECT_TRUE(find(d.m.telemetry(view(8, {1})), K::gate));
}

TEST(StepMachine, PositionStepSettlesInPositionOnItsAxis) {
  Drive d(load(R"([[steps]]
kind = "position"
axis = 2
position_deg = 30.0
slew_dps = 10.0
dwell_s = 0.5
)"));
  const auto c = d.m.connected();
  ASSERT_TRUE(find(c, K::begin_segment));
  EXPECT_EQ(find(c, K::begin_segment)->segment.commanded_position_deg, 30.0);
  EXPECT_EQ(find(c, K::begin_segment)->segment.axis, 2);
  d.m.command_done(view(1));
  EXPECT_TRUE(d.m.telemetry(view(2, {1})).empty()) << "another axis";
  const auto s = d.m.telemetry(view(3, {2}));
  // No hint for a position; settle_s 0: the hold is empty, the dwell is begun (a gate each).
  EXPECT_EQ(kinds(s), (std::vector<K>{K::cancel_timeout, K::gate, K::gate}));
  // The dwell starts at the first sample from the gate on.
  EXPECT_EQ(kinds(d.sample(25.0, /*before_gate=*/true)), std::vector<K>{});
  const auto first = d.next;
  const auto c2 = d.sample();
  ASSERT_TRUE(find(c2, K::dwell_start));
  EXPECT_EQ(find(c2, K::dwell_start)->sample, first);
  EXPECT_EQ(d.samples_until(K::dwell_end), 49);
}

TEST(StepMachine, SineStepHoldsItsSettleCyclesThenDwellsItsRecordedCycles) {
  Drive d(load(R"([[steps]]
kind = "sine"
amplitude_deg = 2.0
frequency_hz = 0.5
cycles = 4
settle_cycles = 1
)"));
  const auto c = d.start();
  EXPECT_EQ(kinds(c), (std::vector<K>{K::gate}));
  // 1 settle cycle at 0.5 Hz: 200 samples; 4 cycles: 800 samples.
  EXPECT_EQ(d.samples_until(K::dwell_start), 200);
  Commands got;
  EXPECT_EQ(d.samples_until(K::dwell_end, &got), 800);
  EXPECT_EQ(find(got, K::dwell_end)->sample, 1000);
}

TEST(StepMachine, RestStepSettlesWhenEveryConfiguredAxisIsAtRest) {
  Drive d(load("[[steps]]\nkind = \"rest\"\ndwell_s = 0.2\n"));
  const auto c = d.m.connected();
  EXPECT_EQ(find(c, K::begin_segment)->segment.commanded_rate_dps, 0.0);
  d.m.command_done(view(1));
  EXPECT_TRUE(d.m.telemetry(view(2, {1})).empty()) << "axis 2 not confirmed";
  EXPECT_TRUE(find(d.m.telemetry(view(3, {1, 2})), K::gate));
  EXPECT_EQ(d.samples_until(K::dwell_start), 1);
  EXPECT_EQ(d.samples_until(K::dwell_end), 19);
}

TEST(StepMachine, DwellStepStartsAtTheFirstSampleProducedAfterItsGate) {
  Drive d(load(R"([[steps]]
kind = "rate"
rate_dps = 3.0
settle = "none"
dwell_s = 0.1
[[steps]]
kind = "dwell"
dwell_s = 0.3
)"));
  EXPECT_EQ(kinds(d.start()), (std::vector<K>{K::gate}));
  ASSERT_EQ(d.samples_until(K::next_step), 10);
  const auto c = d.m.start_step();
  ASSERT_TRUE(find(c, K::move));
  EXPECT_EQ(find(c, K::begin_segment)->segment.kind, "dwell");
  EXPECT_EQ(d.m.commanded_dps(), 3.0) << "a dwell keeps the rate commanded before";
  EXPECT_EQ(kinds(d.m.command_done(view(9))), (std::vector<K>{K::gate}));
  // Backlog samples (produced before the gate) do not start or count the dwell.
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(d.sample(25.0, /*before_gate=*/true).empty());
  const auto first = d.next;
  Commands got = d.sample();
  EXPECT_EQ(find(got, K::dwell_start)->sample, first);
  EXPECT_EQ(d.samples_until(K::dwell_end, &got), 29);
  EXPECT_EQ(find(got, K::dwell_end)->sample, first + 30);
}

TEST(StepMachine, WaitForATimeCountsSamplesAndMarksNoDwell) {
  Drive d(load("[[steps]]\nkind = \"wait\"\nuntil = \"time\"\nduration_s = 0.25\n"));
  EXPECT_EQ(kinds(d.start()), (std::vector<K>{K::gate}));
  EXPECT_STREQ(d.m.progress_phase(), "wait");
  Commands got;
  EXPECT_EQ(d.samples_until(K::next_step, &got), 25);
  EXPECT_EQ(kinds(got), (std::vector<K>{K::end_segment, K::next_step}));
  EXPECT_EQ(d.m.steps_completed(), 0u) << "a wait records no dwell";
}

TEST(StepMachine, WaitUntilAtRateConfirmsTheHintAndItsTimeoutAbortsOrContinues) {
  const std::string steps = R"([[steps]]
kind = "wait"
until = "at_rate"
timeout_s = 5
)";
  {
    Drive d(load(steps));
    const auto c = d.start(view(1));
    ASSERT_EQ(kinds(c), (std::vector<K>{K::arm_timeout}));
    EXPECT_DOUBLE_EQ(c[0].timeout.count(), 5.0);
    EXPECT_EQ(kinds(d.m.telemetry(view(2, {1}))),
              (std::vector<K>{K::cancel_timeout, K::confirm_hint, K::end_segment, K::next_step}));
  }
  {
    Drive d(load(steps));
    const auto gen = d.start(view(1))[0].generation;
    const auto c = d.m.step_timeout(gen);
    ASSERT_TRUE(find(c, K::finish));
    EXPECT_EQ(find(c, K::finish)->reason, "step 1: AT_RATE not reached within 5 s");
    EXPECT_EQ(find(c, K::end_segment)->segment_status, store::SegmentStatus::aborted);
  }
  {
    Drive d(load(steps + "on_timeout = \"continue\"\n"));
    const auto gen = d.start(view(1))[0].generation;
    const auto c = d.m.step_timeout(gen);
    EXPECT_FALSE(find(c, K::finish));
    ASSERT_TRUE(find_event(c, "timeout"));
    EXPECT_NE(find_event(c, "timeout")->message.find("on_timeout = continue"), std::string::npos);
    EXPECT_EQ(find(c, K::end_segment)->segment_status, store::SegmentStatus::complete);
    EXPECT_TRUE(find(c, K::next_step));
    EXPECT_TRUE(d.m.step_timeout(gen).empty()) << "a timeout of an earlier generation";
  }
}

TEST(StepMachine, WaitForATemperatureHoldsItInToleranceForItsHold) {
  Drive d(load(R"([[steps]]
kind = "wait"
until = "temperature"
temperature_c = 30.0
tolerance_c = 0.5
hold_s = 0.1
timeout_s = 100
)"));
  const auto c = d.start();
  EXPECT_EQ(kinds(c), (std::vector<K>{K::gate, K::arm_timeout}));
  EXPECT_TRUE(d.samples(50, 25.0).empty());
  EXPECT_TRUE(d.samples(9, 30.2).empty());
  EXPECT_TRUE(d.samples(1, 31.0).empty()) << "out of tolerance: the hold starts again";
  EXPECT_TRUE(d.samples(9, 29.8).empty());
  EXPECT_EQ(kinds(d.samples(1, 29.8)),
            (std::vector<K>{K::cancel_timeout, K::end_segment, K::next_step}));
}

TEST(StepMachine, ASettleTimeoutAbortsTheRun) {
  Drive d(load("[[steps]]\nkind = \"rate\"\nrate_dps = 5.0\nsettle_timeout_s = 7\ndwell_s = 1\n"));
  const auto gen = d.start(view(1))[0].generation;
  const auto c = d.m.step_timeout(gen);
  ASSERT_EQ(kinds(c), (std::vector<K>{K::end_segment, K::event, K::finish}));
  EXPECT_EQ(c[2].reason, "step 1: settle criterion at_rate not reached within 7 s");
  EXPECT_EQ(c[1].event_kind, "abort");
}

TEST(StepMachine, AFailedCommandAbortsTheRun) {
  Drive d(load("[[steps]]\nkind = \"rate\"\nrate_dps = 5.0\ndwell_s = 1\n"));
  d.m.connected();
  const auto c = d.m.command_failed("timed out");
  EXPECT_EQ(find(c, K::finish)->reason, "step 1: command failed: timed out");
}

TEST(StepMachine, FirstDwellStartsTheFiltersWithTheDwellsFirstSample) {
  Drive d(load(R"([[filters]]
type = "ckf"
params = { model = "dynamic", ar_fit_samples = 100 }
[[steps]]
kind = "rate"
rate_dps = 5.0
settle = "none"
dwell_s = 0.1
[[steps]]
kind = "rate"
rate_dps = 6.0
settle = "none"
dwell_s = 0.1
)"));
  d.start();
  Commands got = d.sample();
  EXPECT_EQ(kinds(got), (std::vector<K>{K::start_filters, K::dwell_start}));
  d.samples_until(K::next_step);
  d.m.start_step();
  d.m.command_done(view(2));
  got = d.sample();
  EXPECT_EQ(kinds(got), (std::vector<K>{K::dwell_start})) << "once";
}

// Ladders and repeats are expanded into rate (and rest) steps: a whole plan driven to its end,
// each command answered and confirmed at the next poll, gives one complete segment per step
// with the dwell each step plans, in order.
TEST(StepMachine, ALadderAndARepeatRunStepByStepToTheEnd) {
  Drive d(load(R"([[steps]]
kind = "ladder"
rates_dps = [5.0, 10.0]
mirror = true
dwell_s = 0.2
[[steps]]
kind = "repeat"
count = 2
steps = [{kind = "rest", dwell_s = 0.1}, {kind = "rate", rate_dps = 2.0, dwell_s = 0.3}]
)"));
  ASSERT_EQ(d.p.steps.size(), 8u);
  std::uint64_t poll = 0;
  std::vector<std::int64_t> dwells;
  std::vector<double> rates;
  Commands c = d.m.connected();
  while (!find(c, K::finish)) {
    ASSERT_TRUE(find(c, K::move)) << "step " << d.m.step_index();
    rates.push_back(*find(c, K::begin_segment)->segment.input_axis_rate_dps);
    d.m.command_done(view(++poll));
    ASSERT_TRUE(find(d.m.telemetry(view(++poll, {1, 2})), K::gate));
    Commands got;
    const auto before = d.next;
    const auto start = before + d.samples_until(K::dwell_start, &got) - 1;
    EXPECT_EQ(find(got, K::dwell_start)->sample, start);
    ASSERT_GT(d.samples_until(K::dwell_end, &got), 0);
    dwells.push_back(find(got, K::dwell_end)->sample - start);
    EXPECT_EQ(find(got, K::end_segment)->segment_status, store::SegmentStatus::complete);
    c = d.m.start_step();
  }
  EXPECT_EQ(find(c, K::finish)->run_status, store::RunStatus::completed);
  EXPECT_EQ(rates, (std::vector<double>{5, 10, -5, -10, 0, 2, 0, 2}));
  EXPECT_EQ(dwells, (std::vector<std::int64_t>{20, 20, 20, 20, 10, 30, 10, 30}));
  EXPECT_EQ(d.m.steps_completed(), 8u);
  EXPECT_EQ(d.m.last_completed_step(), 7u);
}

// ---- interlocks -------------------------------------------------------------------------------

struct Trip {
  Cause cause;
  std::string key;
};

class StepMachineInterlock : public ::testing::TestWithParam<Trip> {};

// Each interlock under `abort`: the interlock event names it, the segment ends aborted, the run
// finishes aborted with the message. Under `pause`: the segment ends aborted, the table stops,
// and when the cause clears the step repeats; a pause that does not clear aborts.
TEST_P(StepMachineInterlock, AbortFinishesTheRunAndPauseRepeatsTheStepWhenItClears) {
  const auto [cause, key] = GetParam();
  const std::string steps = "[[steps]]\nkind = \"rate\"\nrate_dps = 5.0\ndwell_s = 1\n";
  {
    Drive d(load(steps, key + " = \"abort\"\n"));
    d.start(view(1));
    const auto c = d.m.trip(cause, plan::Reaction::abort, "boom");
    ASSERT_EQ(kinds(c), (std::vector<K>{K::event, K::end_segment, K::event, K::finish}));
    EXPECT_EQ(c[0].event_kind, "interlock");
    EXPECT_EQ(c[0].message, std::string(rig::cause_name(cause)) + " -> abort: boom");
    const auto j = nlohmann::json::parse(c[0].details);
    EXPECT_EQ(j["interlock"], rig::cause_name(cause));
    EXPECT_EQ(j["reaction"], "abort");
    EXPECT_EQ(c[1].segment_status, store::SegmentStatus::aborted);
    EXPECT_EQ(c[3].run_status, store::RunStatus::aborted);
    EXPECT_EQ(c[3].reason, "boom");
    EXPECT_TRUE(d.m.trip(cause, plan::Reaction::abort, "again").empty()) << "stopping already";
  }
  {
    Drive d(load(steps, key + " = \"pause\"\npause_timeout_s = 30\n"));
    const auto first_gen = d.m.connected().back().generation;
    d.m.command_done(view(1));
    const auto c = d.m.trip(cause, plan::Reaction::pause, "boom");
    ASSERT_EQ(kinds(c),
              (std::vector<K>{K::event, K::cancel_timeout, K::end_segment, K::event, K::pause}));
    EXPECT_EQ(c[3].event_kind, "pause");
    EXPECT_EQ(c[4].cause, cause);
    EXPECT_DOUBLE_EQ(c[4].timeout.count(), 30.0);
    EXPECT_FALSE(d.m.current(first_gen));
    EXPECT_STREQ(d.m.progress_phase(), "paused");
    EXPECT_TRUE(d.m.paused_on(cause));
    EXPECT_TRUE(d.m.trip(cause, plan::Reaction::pause, "again").empty()) << "paused on it";
    EXPECT_TRUE(d.m.start_step().empty()) << "no step while paused";
    const auto cl = d.m.clear(cause);
    ASSERT_EQ(kinds(cl), (std::vector<K>{K::event, K::resume}));
    EXPECT_EQ(cl[0].message, std::string(rig::cause_name(cause)) + " cleared");
    const auto r = d.m.resumed("");
    ASSERT_EQ(kinds(r), (std::vector<K>{K::event, K::begin_segment, K::event, K::move}));
    EXPECT_EQ(r[0].message, "run resumed: repeating step 1");
    EXPECT_EQ(r[3].step, 0u);
  }
  {
    Drive d(load(steps, key + " = \"pause\"\npause_timeout_s = 30\n"));
    d.start(view(1));
    d.m.trip(cause, plan::Reaction::pause, "boom");
    const auto c = d.m.pause_timed_out();
    ASSERT_TRUE(find(c, K::finish));
    EXPECT_EQ(find(c, K::finish)->reason,
              "paused for longer than 30 s (" + std::string(rig::cause_name(cause)) + ")");
  }
}

INSTANTIATE_TEST_SUITE_P(EveryCause, StepMachineInterlock,
                         ::testing::Values(Trip{Cause::table_fault, "table_fault"},
                                           Trip{Cause::link_loss, "link_loss"},
                                           Trip{Cause::gyro_stall, "gyro_stall"},
                                           Trip{Cause::gyro_unplug, "gyro_unplug"},
                                           Trip{Cause::temperature, "temperature"}),
                         [](const ::testing::TestParamInfo<Trip>& p) { return p.param.key; });

TEST(StepMachine, APauseWaitsForEveryCauseAndAResumeThatFailsAborts) {
  Drive d(load("[[steps]]\nkind = \"rate\"\nrate_dps = 5.0\ndwell_s = 1\n"));
  d.start(view(1));
  d.m.trip(Cause::link_loss, plan::Reaction::pause, "link");
  const auto second = d.m.trip(Cause::gyro_unplug, plan::Reaction::pause, "unplug");
  EXPECT_EQ(kinds(second), (std::vector<K>{K::event})) << "one pause, two causes";
  EXPECT_EQ(kinds(d.m.clear(Cause::link_loss)), (std::vector<K>{K::event}));
  EXPECT_TRUE(d.m.clear(Cause::temperature).empty()) << "not a cause of this pause";
  EXPECT_EQ(kinds(d.m.clear(Cause::gyro_unplug)), (std::vector<K>{K::event, K::resume}));
  const auto r = d.m.resumed("timed out");
  EXPECT_EQ(find(r, K::finish)->reason, "resume after pause failed: timed out");
}

TEST(StepMachine, ATripWhileConnectingAbortsWithoutAnInterlockEvent) {
  Drive d(load("[[steps]]\nkind = \"rest\"\ndwell_s = 1\n"));
  const auto c = d.m.trip(Cause::temperature, plan::Reaction::pause, "too hot");
  ASSERT_EQ(kinds(c), (std::vector<K>{K::event, K::finish}));
  EXPECT_EQ(c[0].event_kind, "abort");
  EXPECT_EQ(c[1].reason, "too hot");
  EXPECT_TRUE(d.m.connected().empty()) << "stopping: the steps never begin";
}

TEST(StepMachine, TableFaultInTelemetryTripsAndClearsWhenNoAxisIsFaulted) {
  Drive d(load("[[steps]]\nkind = \"rate\"\nrate_dps = 5.0\ndwell_s = 1\n",
               "table_fault = \"pause\"\n"));
  d.start(view(1));
  TableView t = view(2);
  t.faulted[2] = true;
  t.fault[2] = "DRIVE";
  const auto c = d.m.telemetry(t);
  ASSERT_TRUE(find(c, K::pause));
  EXPECT_EQ(find_event(c, "interlock")->message, "table fault -> pause: table axis 2 FAULT DRIVE");
  EXPECT_TRUE(d.m.telemetry(t).empty()) << "still faulted";
  EXPECT_EQ(kinds(d.m.telemetry(view(3))), (std::vector<K>{K::event, K::resume}));
}

TEST(StepMachine, TemperatureTripsOnASampleAndClearsWithOneInRange) {
  Drive d(load("[[steps]]\nkind = \"rate\"\nrate_dps = 5.0\ndwell_s = 1\n",
               "temperature = \"pause\"\ntemperature_range_c = [0.0, 60.0]\n"));
  d.start(view(1));
  const auto c = d.sample(75.0);
  ASSERT_TRUE(find(c, K::pause));
  EXPECT_EQ(find_event(c, "interlock")->message,
            "temperature out of range -> pause: gyro temperature 75 degC outside [0, 60] degC");
  EXPECT_TRUE(d.sample(75.0).empty());
  EXPECT_TRUE(find(d.sample(40.0), K::resume));
}

TEST(StepMachine, AGyroStallOrUnplugPauseClearsWithTheNextSample) {
  Drive d(load("[[steps]]\nkind = \"rate\"\nrate_dps = 5.0\ndwell_s = 1\n"));
  d.start(view(1));
  d.m.trip(Cause::gyro_unplug, plan::Reaction::pause, "unplugged");
  EXPECT_TRUE(d.sample(25.0, false, /*link_up=*/false).empty()) << "the link is still down";
  EXPECT_TRUE(find(d.sample(25.0, false, /*link_up=*/true), K::resume));
  Drive s(load("[[steps]]\nkind = \"rate\"\nrate_dps = 5.0\ndwell_s = 1\n"));
  s.start(view(1));
  s.m.trip(Cause::gyro_stall, plan::Reaction::pause, "stall");
  EXPECT_TRUE(find(s.sample(), K::resume));
}

TEST(StepMachine, TheOperatorsStopEndsTheRunAndLaterInputsDoNothing) {
  Drive d(load("[[steps]]\nkind = \"rate\"\nrate_dps = 5.0\nsettle = \"none\"\ndwell_s = 1\n"));
  d.start();
  d.samples(10);
  const auto c = d.m.finish(store::RunStatus::aborted, "interrupted by SIGINT (Ctrl-C)");
  ASSERT_EQ(kinds(c), (std::vector<K>{K::end_segment, K::event, K::finish}));
  EXPECT_EQ(c[1].message, "run aborted: interrupted by SIGINT (Ctrl-C); stopping the table");
  EXPECT_TRUE(d.samples(200).empty());
  EXPECT_TRUE(d.m.finish(store::RunStatus::aborted, "again").empty());
  EXPECT_TRUE(d.m.trip(Cause::table_fault, plan::Reaction::abort, "x").empty());
  EXPECT_TRUE(d.m.start_step().empty());
}

// ---- gaps -------------------------------------------------------------------------------------

std::string dwell_steps() {
  return "[[steps]]\nkind = \"rate\"\nrate_dps = 5.0\nsettle = \"none\"\ndwell_s = 1\n";
}

TEST(StepMachine, AGapInADwellContinuesByDefaultCountingItsFramesAsTimePassed) {
  Drive d(load(dwell_steps()));
  d.start();
  d.samples(50);  // the dwell starts with the first and counts all 50
  EXPECT_STREQ(d.m.gap_phase(), "dwell");
  ASSERT_EQ(d.m.gap_action(30), GapAction::continue_);
  EXPECT_STREQ(rig::to_string(GapAction::continue_), "continue");
  // 30 frames lost, all after the gate: they count; the sample that ended the gap counts next.
  EXPECT_TRUE(d.m.gap(GapAction::continue_, 30, 30, d.next).empty());
  // 100 - 50 - 30 = 20 more samples end the dwell.
  EXPECT_EQ(d.samples_until(K::dwell_end), 20);
}

TEST(StepMachine, AGapThatEndsTheDwellEndsItAtTheSampleAfterTheGap) {
  Drive d(load(dwell_steps()));
  d.start();
  d.samples(90);
  const auto c = d.m.gap(GapAction::continue_, 40, 40, 95);
  ASSERT_TRUE(find(c, K::dwell_end));
  EXPECT_EQ(find(c, K::dwell_end)->sample, 95);
}

TEST(StepMachine, OnGapExtendAndRepeat) {
  {
    Drive d(load(dwell_steps(), "on_gap = \"extend\"\n"));
    d.start();
    d.samples(50);
    ASSERT_EQ(d.m.gap_action(30), GapAction::extend);
    const auto c = d.m.gap(GapAction::extend, 30, 30, d.next);
    ASSERT_EQ(kinds(c), (std::vector<K>{K::event}));
    EXPECT_EQ(c[0].message, "step 1: the dwell is extended by 300.0 ms (on_gap = extend)");
    EXPECT_EQ(d.samples_until(K::dwell_end), 50) << "the dwell keeps its number of samples";
  }
  {
    Drive d(load(dwell_steps(), "on_gap = \"repeat\"\n"));
    d.start();
    d.samples(50);
    ASSERT_EQ(d.m.gap_action(30), GapAction::repeat);
    const auto c = d.m.gap(GapAction::repeat, 30, 30, d.next);
    ASSERT_EQ(kinds(c),
              (std::vector<K>{K::event, K::cancel_timeout, K::end_segment, K::next_step}));
    EXPECT_EQ(c[0].event_kind, "repeat");
    EXPECT_EQ(c[2].segment_status, store::SegmentStatus::aborted);
    EXPECT_EQ(d.m.repeats(), 1u);
    const auto again = d.m.start_step();
    EXPECT_EQ(find(again, K::move)->step, 0u) << "the same step again";
  }
}

TEST(StepMachine, AGapLongerThanGapMaxIsAGyroStallUnderItsPolicy) {
  Drive d(load(dwell_steps(), "gap_max_ms = 500\ngyro_stall = \"abort\"\n"));
  d.start();
  d.samples(10);
  EXPECT_EQ(d.m.gap_action(49), GapAction::continue_);
  ASSERT_EQ(d.m.gap_action(50), GapAction::gyro_stall);
  const auto c = d.m.gap(GapAction::gyro_stall, 50, 50, d.next);
  ASSERT_TRUE(find(c, K::finish));
  EXPECT_EQ(find(c, K::finish)->reason,
            "gyro stall: 50 frames lost (500.0 ms of device time, gap_max_ms = 500)");
}

TEST(StepMachine, AGapInAHoldOrATimedWaitCountsAsTimeAndElsewhereDoesNothing) {
  Drive d(load(R"([[steps]]
kind = "rate"
rate_dps = 5.0
settle = "time"
settle_s = 1.0
dwell_s = 1
)"));
  d.m.connected();
  EXPECT_STREQ(d.m.gap_phase(), "command");
  EXPECT_EQ(d.m.gap_action(10), GapAction::none);
  d.m.command_done(view(1));
  EXPECT_STREQ(d.m.gap_phase(), "hold");
  ASSERT_EQ(d.m.gap_action(10), GapAction::continue_);
  const auto c = d.m.gap(GapAction::continue_, 120, 120, 7);
  ASSERT_TRUE(find(c, K::dwell_start)) << "the hold ended inside the gap";
  EXPECT_EQ(find(c, K::dwell_start)->sample, 7);

  Drive w(load("[[steps]]\nkind = \"wait\"\nuntil = \"time\"\nduration_s = 1\n"));
  w.start();
  EXPECT_EQ(w.m.gap_action(10), GapAction::continue_);
  EXPECT_TRUE(find(w.m.gap(GapAction::continue_, 200, 200, 3), K::next_step));

  Drive p(load(dwell_steps()));
  p.start();
  p.m.trip(Cause::link_loss, plan::Reaction::pause, "link");
  EXPECT_STREQ(p.m.gap_phase(), "paused");
  EXPECT_EQ(p.m.gap_action(10), GapAction::none);
  EXPECT_EQ(p.m.gap_action(1000), GapAction::none) << "paused: no stall on top";
}

// ---- the backlog gate ---------------------------------------------------------------------------

TEST(SampleGate, CountsOnlySamplesProducedAfterTheTableEvent) {
  rig::SampleGate g(100.0, 1.0);
  // 1 s of samples arriving 5 ms after they were produced.
  for (int i = 0; i < 100; ++i) g.track(10.005 + i * 0.01, i * 0.01);
  EXPECT_FALSE(g.gate(11.0).has_value()) << "no backlog: nothing to report";
  EXPECT_FALSE(g.before(0.996));
  // The host is 200 ms behind: the gate is at device time 1.195, 19 samples not yet here.
  const auto b = g.gate(11.2);
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(b->samples, 19);
  EXPECT_NEAR(b->wall_ms, 195.0, 1e-6);
  EXPECT_TRUE(g.before(1.0));
  EXPECT_FALSE(g.before(1.2));
  ASSERT_TRUE(g.position(11.2, 100).has_value());
  EXPECT_NEAR(*g.position(11.2, 100), 99.0 + 20.5, 1e-6);
  // A gap of frames 120..139 ended by frame 140: those from the gate (device 1.195 -> 120) on.
  EXPECT_EQ(g.counted_in_gap(119, 140), 20);
  EXPECT_EQ(g.counted_in_gap(79, 140), 20) << "frames before the gate do not count";
}

TEST(InterlockSupervisor, VerdictsByState) {
  rig::InterlockSupervisor s;
  using V = rig::InterlockSupervisor::Verdict;
  EXPECT_EQ(s.judge(Cause::gyro_stall, plan::Reaction::pause, RunState::connecting),
            V::abort_connect);
  EXPECT_EQ(s.judge(Cause::gyro_stall, plan::Reaction::pause, RunState::running), V::pause);
  EXPECT_EQ(s.judge(Cause::gyro_stall, plan::Reaction::abort, RunState::running), V::abort);
  EXPECT_EQ(s.judge(Cause::gyro_stall, plan::Reaction::abort, RunState::stopping), V::ignore);
  s.hold(Cause::gyro_unplug);
  s.hold(Cause::table_fault);
  EXPECT_EQ(s.judge(Cause::gyro_unplug, plan::Reaction::abort, RunState::paused),
            V::already_paused);
  EXPECT_EQ(s.judge(Cause::link_loss, plan::Reaction::abort, RunState::paused), V::abort);
  EXPECT_EQ(s.held_names(), "table fault, gyro unplug");
  EXPECT_TRUE(s.clear(Cause::table_fault));
  EXPECT_FALSE(s.clear(Cause::table_fault));
  EXPECT_FALSE(s.clear_of_all());
}

}  // namespace
