// What a lab sees when its table map is wrong: every problem with FILE:LINE:COLUMN, a "did you
// mean" for typos, the Modbus limits and the map's own consistency checked at load.
#include <gtest/gtest.h>

#include <string>

#include "fogrig/devices/description.hpp"

namespace dev = fogrig::devices;

namespace {

// A small valid map; each test breaks one thing.
const std::string kHead = R"([device]
kind = "modbus-table"
name = "t"
summary = "test table"
axes = 2

[axis]
base = [0x100, 0x200]
)";

const std::string kAxis = R"(
[axis.registers]
CTRL   = { area = "holding", offset = 0 }
MODE   = { area = "holding", offset = 1, role = "mode" }
DEMAND = { area = "holding", offset = 2, type = "f32", role = "demand_rate", unit = "deg/s" }
STATUS = { area = "input", offset = 0 }
RATE   = { area = "input", offset = 1, type = "f32", role = "rate", unit = "deg/s" }

[axis.controls]
GO   = { register = "CTRL", bit = 1, kind = "edge" }
STOP = { register = "CTRL", bit = 2, kind = "edge" }

[axis.flags]
MOVING = { register = "STATUS", bit = 1, role = "moving" }

[[axis.blocks]]
name = "telemetry"
area = "input"
offset = 0
count = 3

[axis.modes]
OFF = 0
RATE = 3

[axis.commands]
rate = { writes = ["MODE", "DEMAND"], go = "GO" }
stop = { go = "STOP" }
)";

dev::LoadResult load(const std::string& text) { return dev::parse_description(text, "t.toml"); }

std::string text_of(const dev::LoadResult& r) {
  std::string s;
  for (const auto& d : r.diagnostics) s += dev::format_diagnostic(d) + "\n";
  return s;
}

bool has(const dev::LoadResult& r, const std::string& needle) {
  return text_of(r).find(needle) != std::string::npos;
}

}  // namespace

TEST(TableMapErrors, TheBaseMapIsValid) {
  const auto r = load(kHead + kAxis);
  EXPECT_TRUE(r.ok()) << text_of(r);
  EXPECT_TRUE(r.diagnostics.empty()) << text_of(r);
}

TEST(TableMapErrors, UnknownKeyGetsDidYouMeanWithPosition) {
  auto text = kHead + kAxis;
  text.replace(text.find("offset = 1, role"), 6, "ofset ");
  const auto r = load(text);
  EXPECT_FALSE(r.ok());
  // Line 12, where the typo is; the missing offset is reported too, and nothing else (the
  // command naming MODE does not add a second error about the same register).
  EXPECT_TRUE(has(r, "t.toml:12:30: error: axis register 'MODE': unknown key 'ofset'; did you mean 'offset'?"))
      << text_of(r);
  EXPECT_TRUE(has(r, "t.toml:12:10: error: axis register 'MODE': missing required key 'offset'")) << text_of(r);
  EXPECT_EQ(r.diagnostics.size(), 2u) << text_of(r);
}

TEST(TableMapErrors, SyntaxErrorHasLineAndColumn) {
  const auto r = load(kHead + "[axis.registers]\nX = { area = \"holding\", offset = }\n");
  ASSERT_FALSE(r.ok());
  ASSERT_EQ(r.diagnostics.size(), 1u);
  EXPECT_EQ(r.diagnostics[0].where.line, 10);
  EXPECT_GT(r.diagnostics[0].where.column, 0);
}

TEST(TableMapErrors, OverlappingRegistersNameBoth) {
  auto text = kHead + kAxis;
  const std::string from = "STATUS = { area = \"input\", offset = 0 }";
  text.replace(text.find(from), from.size(), "STATUS = { area = \"input\", offset = 2 }");
  const auto r = load(text);
  EXPECT_TRUE(has(r, "overlaps register 'RATE'") || has(r, "overlaps register 'STATUS'")) << text_of(r);
  EXPECT_TRUE(has(r, "input 0x0102 on axis 1")) << text_of(r);
}

TEST(TableMapErrors, BlockLimitsAndCuts) {
  auto text = kHead + kAxis;
  text.replace(text.find("count = 3"), 9, "count = 126");
  auto r = load(text);
  EXPECT_TRUE(has(r, "reads 126 registers; one Modbus read takes 1 to 125")) << text_of(r);
  text = kHead + kAxis;
  text.replace(text.find("count = 3"), 9, "count = 2");  // cuts RATE (offsets 1..2) in half
  r = load(text);
  EXPECT_TRUE(has(r, "cuts register 'RATE'")) << text_of(r);
}

TEST(TableMapErrors, CommandWriteLimit) {
  std::string regs;
  // 62 f32 registers = 124 contiguous registers in one command.
  std::string writes;
  for (int i = 0; i < 62; ++i) {
    // append, not "R" + std::to_string(i): GCC 12's -O3 -Wrestrict false positive (PR105329)
    regs.append("R").append(std::to_string(i)).append(" = { area = \"holding\", offset = ");
    regs.append(std::to_string(0x10 + 2 * i)).append(", type = \"f32\" }\n");
    writes.append(i ? ", " : "").append("\"R").append(std::to_string(i)).append("\"");
  }
  auto text = kHead + kAxis;
  text.insert(text.find("[axis.controls]"), regs + "\n");
  text.replace(text.find("stop = { go = \"STOP\" }"), 22,
               "stop = { go = \"STOP\", writes = [" + writes + "] }");
  const auto r = load(text);
  EXPECT_TRUE(has(r, "writes 124 contiguous registers in one request; Modbus takes at most 123"))
      << text_of(r);
}

TEST(TableMapErrors, RolesAreChecked) {
  auto text = kHead + kAxis;
  text.replace(text.find("role = \"rate\", unit = \"deg/s\""), 29, "role = \"rate\", unit = \"deg\"");
  auto r = load(text);
  EXPECT_TRUE(has(r, "role 'rate' needs a unit of rate")) << text_of(r);
  text = kHead + kAxis;
  text.replace(text.find("role = \"rate\""), 13, "role = \"rat\"");
  r = load(text);
  EXPECT_TRUE(has(r, "unknown role 'rat'; did you mean 'rate'?")) << text_of(r);
  text = kHead + "[registers]\nR = { area = \"input\", address = 0, type = \"f32\", role = \"rate\", unit = \"deg/s\" }\n" + kAxis;
  r = load(text);
  EXPECT_TRUE(has(r, "role 'rate' is an axis role")) << text_of(r);
}

TEST(TableMapErrors, ReferencesAreChecked) {
  auto text = kHead + kAxis;
  text.replace(text.find("go = \"GO\""), 9, "go = \"G0\"");
  auto r = load(text);
  EXPECT_TRUE(has(r, "names no axis control; did you mean 'GO'?")) << text_of(r);
  text = kHead + kAxis;
  text.replace(text.find("register = \"STATUS\""), 19, "register = \"STATS\"");
  r = load(text);
  EXPECT_TRUE(has(r, "names no axis register; did you mean 'STATUS'?")) << text_of(r);
  // A control must be writable.
  text = kHead + kAxis;
  text.replace(text.find("GO   = { register = \"CTRL\""), 26, "GO   = { register = \"STATUS\"");
  r = load(text);
  EXPECT_TRUE(has(r, "'STATUS' cannot be written")) << text_of(r);
}

TEST(TableMapErrors, CommandsAreChecked) {
  auto text = kHead + kAxis;
  text.replace(text.find("stop = { go = \"STOP\" }"), 22, "");
  auto r = load(text);
  EXPECT_TRUE(has(r, "must say how to stop an axis")) << text_of(r);
  text = kHead + kAxis;
  text.replace(text.find("writes = [\"MODE\", \"DEMAND\"]"), 27, "writes = [\"MODE\"]");
  r = load(text);
  EXPECT_TRUE(has(r, "rate must write the register with role 'demand_rate'")) << text_of(r);
  text = kHead + kAxis;
  text.replace(text.find("RATE = 3"), 8, "VEL = 3");
  r = load(text);
  EXPECT_TRUE(has(r, "has no code for mode rate")) << text_of(r);
  text = kHead + kAxis;
  text.replace(text.find("rate = { writes"), 4, "rat ");
  r = load(text);
  EXPECT_TRUE(has(r, "unknown command 'rat'; did you mean 'rate'?")) << text_of(r);
}

// Review of issue 19 (M3): the driver pulses estop, stop_all and fault_reset and sends no writes
// for estop and fault_reset; a level e-stop would have been latched and released at once.
TEST(TableMapErrors, PulsedCommandsNeedAnEdgeControl) {
  const std::string global = R"(
[registers]
SYS = { area = "holding", address = 0 }
AUX = { area = "holding", address = 1 }

[controls]
ESTOP = { register = "SYS", bit = 1, kind = "level" }
HALT  = { register = "SYS", bit = 2, kind = "edge" }

[commands]
estop = { go = "ESTOP" }
)";
  const std::string kEstop = "estop = { go = \"ESTOP\" }";
  auto r = load(kHead + global + kAxis);
  EXPECT_FALSE(r.ok());
  EXPECT_TRUE(has(r, "t.toml:19:9: error: [commands] estop: 'go' = \"ESTOP\" must be an edge control (it is pulsed)"))
      << text_of(r);
  auto text = kHead + global + kAxis;
  text.replace(text.find(kEstop), kEstop.size(), "estop = { go = \"HALT\", writes = [\"AUX\"] }");
  r = load(text);
  EXPECT_TRUE(has(r, "t.toml:19:9: error: [commands] estop takes no 'writes' (only its 'go' is sent)"))
      << text_of(r);
  text = kHead + global + kAxis;
  text.replace(text.find(kEstop), kEstop.size(), "stop_all = { go = \"ESTOP\" }");
  r = load(text);
  EXPECT_TRUE(has(r, "[commands] stop_all: 'go' = \"ESTOP\" must be an edge control")) << text_of(r);
  text = kHead + global + kAxis;
  text.replace(text.find(kEstop), kEstop.size(),
               "stop_all = { go = \"HALT\", writes = [\"AUX\"] }");
  r = load(text);
  EXPECT_TRUE(r.ok()) << text_of(r);
}

// Review of issue 19 (later, 3): a watchdog the driver cannot feed would trip during every run.
TEST(TableMapErrors, AWatchdogNeedsAHeartbeat) {
  const std::string global = R"(
[registers]
WD   = { area = "holding", address = 0, role = "watchdog", scale = 0.001, unit = "s" }
LIFE = { area = "holding", address = 1, role = "heartbeat" }

[commands]
watchdog = { writes = ["WD"] }
)";
  auto r = load(kHead + global + kAxis);
  EXPECT_TRUE(has(r, "t.toml:15:12: error: [commands] watchdog needs a [commands] heartbeat"))
      << text_of(r);
  r = load(kHead + global + "heartbeat = { writes = [\"LIFE\"] }\n" + kAxis);
  EXPECT_TRUE(r.ok()) << text_of(r);
}

TEST(TableMapErrors, AxesAndBases) {
  auto text = kHead + kAxis;
  text.replace(text.find("base = [0x100, 0x200]"), 21, "base = [0x100]");
  auto r = load(text);
  EXPECT_TRUE(has(r, "lists 1 addresses for 2 axes")) << text_of(r);
  text = kHead + kAxis;
  text.replace(text.find("axes = 2"), 8, "axes = 4");
  r = load(text);
  EXPECT_TRUE(has(r, "'axes' = 4 is outside 1..3")) << text_of(r);
}

TEST(TableMapErrors, KindIsRequired) {
  auto r = load("[device]\nname = \"x\"\n");
  EXPECT_TRUE(has(r, "t.toml:1:1: error: [device]: missing required key 'kind'")) << text_of(r);
  r = load("[device]\nkind = \"modbus-tabel\"\n");
  EXPECT_TRUE(has(r, "did you mean 'modbus-table'?")) << text_of(r);
}
