// Issue 19 step B, the table side end to end: experiments/demo.toml (with benches/lab.toml, as
// the demo is) run with `fogrig run --mock --table-device NAME` against fogrig-mock serving that
// description (`fogrig-mock --table-device`): the real driver on the described codec, the
// mock's front end from the same description. fogrig-v1, the default, is what every other
// CliRun test runs. One run per shipped description at --speed 20 (about 4 s of wall time).
// And `fogrig plan check` of a plan against its table's description.
#include <gtest/gtest.h>

#include <chrono>
#include <string>
#include <vector>

#include "fogrig/rig/run_store.hpp"
#include "process.hpp"

namespace store = fogrig::rig::store;
using namespace std::chrono_literals;
using fogrig::test::bin;
using fogrig::test::run;
using fogrig::test::TempDir;

namespace {

std::string source(const std::string& rel) { return std::string(FOGRIG_SOURCE_DIR) + "/" + rel; }

// `plan` run with `extra` arguments: the demo's checks.
void plan_runs(const std::string& plan, std::vector<std::string> extra) {
  TempDir dir;
  const auto db = dir.file("run.db");
  std::vector<std::string> argv{bin("fogrig"), "run", plan, "--mock", "--speed", "20", "--db", db,
                                "-q"};
  argv.insert(argv.end(), extra.begin(), extra.end());
  const auto r = run(argv, 180s);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  store::RunStore st(db, store::RunStore::Open::existing);
  const auto runs = st.list_runs();
  ASSERT_EQ(runs.size(), 1u);
  const auto id = runs.back().run_id;
  EXPECT_EQ(st.run(id).status, store::RunStatus::completed);
  EXPECT_EQ(st.counters(id).missed_frames, 0);
  EXPECT_TRUE(st.gaps(id).empty());
  // rest, +10, -10, +20, -20, +50, -50, rest: every segment complete.
  const auto segs = st.segments(id);
  ASSERT_EQ(segs.size(), 8u);
  for (const auto& s : segs) EXPECT_EQ(s.status, store::SegmentStatus::complete) << s.segment_index;
  // No frame lost: device time advances one frame period (100 Hz) per stored sample.
  const auto s = st.samples(id);
  ASSERT_GT(s.size(), 5000u);
  for (std::size_t i = 1; i < s.size(); ++i)
    ASSERT_EQ(s.device_t_ns[i] - s.device_t_ns[i - 1], 10'000'000) << "gap at sample " << i;
}

void demo_runs_with(const std::string& table_device) {
  plan_runs(source("experiments/demo.toml"), {"--table-device", table_device});
}

}  // namespace

TEST(CliTableDevice, DemoRunsOnThePlcOneAxisTable) { demo_runs_with("plc-1axis"); }

TEST(CliTableDevice, DemoRunsOnTheDualAxisTable) { demo_runs_with("dual-axis"); }

// A description written here (a file, not a shipped name) served by the mock and driven by the
// driver: the same demo. Another one-axis layout: input registers for telemetry, the position
// as f32 degrees with no turn counter, a level RUN coil, CDAB throughout.
TEST(CliTableDevice, DemoRunsOnADescriptionWrittenInTheTest) {
  TempDir dir;
  fogrig::test::write_file(dir.file("lab-table.toml"), R"([device]
kind = "modbus-table"
name = "lab-table"
summary = "one axis: f32 telemetry in CDAB, a level RUN coil"
axes = 1

[modbus]
unit_id = 5
word_order = "cdab"
single_write = true

[axis]
base = [0x0200]

[axis.registers]
STATUS   = { area = "input", offset = 0 }
POS      = { area = "input", offset = 1, type = "f32", role = "position", unit = "deg" }
VEL      = { area = "input", offset = 3, type = "f32", role = "rate", unit = "deg/s" }
TICKS    = { area = "input", offset = 5, type = "u32", role = "counter" }
FAULT    = { area = "input", offset = 7, role = "fault_code" }
REFUSAL  = { area = "input", offset = 8, role = "refusal_code" }
MODE     = { area = "holding", offset = 0, role = "mode" }
SPEED    = { area = "holding", offset = 1, type = "f32", role = "demand_rate", unit = "deg/s" }
RAMP     = { area = "holding", offset = 3, type = "f32", role = "demand_accel", unit = "deg/s^2" }
TOL      = { area = "holding", offset = 5, type = "f32", role = "at_rate_tolerance", unit = "deg/s" }
C_RUN    = { area = "coil", offset = 0 }
C_ENABLE = { area = "coil", offset = 1 }

[axis.controls]
RUN    = { register = "C_RUN", kind = "level" }
ENABLE = { register = "C_ENABLE", kind = "level" }

[axis.flags]
ENABLED = { register = "STATUS", bit = 0, role = "enabled" }
MOVING  = { register = "STATUS", bit = 1, role = "moving" }
AT_RATE = { register = "STATUS", bit = 2, role = "at_rate" }
FAULTED = { register = "STATUS", bit = 3, role = "fault" }

[[axis.blocks]]
name = "telemetry"
area = "input"
offset = 0
count = 9

[[axis.blocks]]
name = "settings"
area = "holding"
offset = 0
count = 7
read = "connect"

[axis.modes]
STOPPED = { code = 0, role = "off" }
SPIN = { code = 7, role = "rate" }

[axis.faults]
OK = { code = 0, role = "none" }
DRIVE = 1

[axis.refusals]
OK = { code = 0, role = "ok" }
NOT_ENABLED = 4
TOO_FAST = { code = 5, role = "rate_over_limit" }

[axis.commands]
rate       = { writes = ["MODE", "SPEED"], optional = ["RAMP"], go = "RUN" }
stop       = { writes = ["MODE"], release = ["RUN"] }
enable     = { go = "ENABLE" }
tolerances = { writes = ["TOL"] }

[confirm]
counter = "TICKS"

[limits]
rate_dps = 300
accel_dps2 = 200
)");
  demo_runs_with(dir.file("lab-table.toml"));
}

TEST(CliTableDevice, PlanCheckNamesTheStepsTheTableCannotRun) {
  TempDir dir;
  fogrig::test::write_file(dir.file("plan.toml"), R"(name = "too much"
[devices]
profile = ")" + source("experiments/benches/lab.toml") + R"("
[devices.table]
device = "plc-1axis"
[devices.gyro]
rate_hz = 100
[mounting]
input_axis = 1
latitude_deg = 45.0
[[steps]]
kind = "rate"
axis = 1
rate_dps = 250.0
accel_dps2 = 50.0
dwell_s = 1.0
[[steps]]
kind = "rate"
axis = 2
rate_dps = 10.0
accel_dps2 = 50.0
dwell_s = 1.0
)");
  const auto r = run({bin("fogrig"), "plan", "check", dir.file("plan.toml")});
  EXPECT_EQ(r.exit_code, 1) << r.out << r.err;
  const auto all = r.out + r.err;
  // FILE:LINE:COLUMN of the step, what the table cannot do, and its limit.
  EXPECT_NE(all.find(dir.file("plan.toml") + ":11:"), std::string::npos) << all;
  EXPECT_NE(all.find("rate 250 deg/s is over the table 'plc-1axis''s limit of 200 deg/s"),
            std::string::npos)
      << all;
  EXPECT_NE(all.find("axis 2: the table 'plc-1axis' has 1 axis"), std::string::npos) << all;
}

// Review of issue 19 (M4): the plan's own `[devices.table] device` key with benches/lab.toml
// (unit_id = 1, fogrig-v1's): the description's unit id (dual-axis: 17) is used and the
// profile's ignored with a note. It used to keep unit 1 and the run failed to connect.
TEST(CliTableDevice, TheDemoRunsOnTheDualAxisTableNamedByThePlan) {
  TempDir dir;
  auto plan = fogrig::test::read_file(source("experiments/demo.toml"));
  const std::string profile = "profile = \"benches/lab.toml\"\n";
  const auto at = plan.find(profile);
  ASSERT_NE(at, std::string::npos);
  plan.replace(at, profile.size(),
               "profile = \"" + source("experiments/benches/lab.toml") +
                   "\"\n\n[devices.table]\ndevice = \"dual-axis\"\n");
  fogrig::test::write_file(dir.file("demo.toml"), plan);
  const auto check = run({bin("fogrig"), "plan", "check", dir.file("demo.toml")});
  EXPECT_EQ(check.exit_code, 0) << check.out << check.err;
  const auto all = check.out + check.err;
  EXPECT_NE(all.find("'unit_id' is ignored: the description 'dual-axis' fixes the unit id (17)"),
            std::string::npos)
      << all;
  EXPECT_NE(all.find(", unit 17,"), std::string::npos) << all;
  plan_runs(dir.file("demo.toml"), {});
}

TEST(CliTableDevice, TheDemoChecksWithEveryShippedTableAndABadNameIsAnError) {
  TempDir dir;
  for (const std::string name : {"fogrig-v1", "plc-1axis", "dual-axis"}) {
    fogrig::test::write_file(dir.file("plan.toml"),
                             "[devices]\nprofile = \"" + source("experiments/benches/lab.toml") +
                                 "\"\n[devices.table]\ndevice = \"" + name +
                                 "\"\n[devices.gyro]\nrate_hz = 100\n[mounting]\ninput_axis = 1\n"
                                 "latitude_deg = 45.0\n"
                                 "[[steps]]\nkind = \"rate\"\naxis = 1\nrate_dps = 50.0\n"
                                 "accel_dps2 = 100.0\ndwell_s = 1.0\n");
    const auto r = run({bin("fogrig"), "plan", "check", dir.file("plan.toml"), "--quiet"});
    EXPECT_EQ(r.exit_code, 0) << name << ": " << r.out << r.err;
  }
  fogrig::test::write_file(dir.file("plan.toml"),
                           "[devices]\nprofile = \"" + source("experiments/benches/lab.toml") +
                               "\"\n[devices.table]\ndevice = \"plc-1axes\"\n[devices.gyro]\n"
                               "rate_hz = 100\n[[steps]]\nkind = \"rest\"\ndwell_s = 1.0\n");
  const auto r = run({bin("fogrig"), "plan", "check", dir.file("plan.toml")});
  EXPECT_EQ(r.exit_code, 1) << r.out << r.err;
  EXPECT_NE((r.out + r.err)
                .find(dir.file("plan.toml") +
                      ":4:10: error: devices.table: 'device' = \"plc-1axes\": no shipped description "
                      "'plc-1axes'; did you mean 'plc-1axis'?"),
            std::string::npos)
      << r.out << r.err;
}
