// What a lab sees when its frame format is wrong.
#include <gtest/gtest.h>

#include <string>

#include "fogrig/devices/description.hpp"

namespace dev = fogrig::devices;

namespace {

const std::string kFrame = R"([device]
kind = "gyro-frame"
name = "g"
summary = "test frame"

[rate]
default_hz = 100

[frame]
sync = [0xAA, 0x55]
length = 12
checksum = { type = "xor8", at = 11, covers = [0, 10] }

[[channels]]
name = "z"
offset = 2
type = "i32"
scale = 0.001
unit = "deg/s"

[sequence]
offset = 6
type = "u8"

[status]
offset = 7
type = "u8"
bits = { OK = { bit = 0, good = "set" } }
)";

dev::LoadResult load(const std::string& text) { return dev::parse_description(text, "g.toml"); }

std::string text_of(const dev::LoadResult& r) {
  std::string s;
  for (const auto& d : r.diagnostics) s += dev::format_diagnostic(d) + "\n";
  return s;
}

bool has(const dev::LoadResult& r, const std::string& needle) {
  return text_of(r).find(needle) != std::string::npos;
}

std::string with(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  text.replace(at, from.size(), to);
  return text;
}

}  // namespace

TEST(FrameFormatErrors, TheBaseFormatIsValid) {
  const auto r = load(kFrame);
  EXPECT_TRUE(r.ok()) << text_of(r);
  EXPECT_TRUE(r.diagnostics.empty()) << text_of(r);
  EXPECT_EQ(r.description->gyro->sequence->modulo, 256u);
}

TEST(FrameFormatErrors, FieldsOverlapOrLeaveTheFrame) {
  auto r = load(with(kFrame, "offset = 6", "offset = 5"));
  EXPECT_TRUE(has(r, "[sequence] (bytes 5..5) overlaps channel 'z' (bytes 2..5)")) << text_of(r);
  r = load(with(kFrame, "offset = 7", "offset = 12"));
  EXPECT_TRUE(has(r, "runs past the 12-byte frame")) << text_of(r);
  r = load(with(kFrame, "offset = 7", "offset = 11"));
  EXPECT_TRUE(has(r, "overlaps the checksum")) << text_of(r);
  r = load(with(kFrame, "offset = 2\n", "offset = 1\n"));
  EXPECT_TRUE(has(r, "overlaps the sync bytes")) << text_of(r);
}

TEST(FrameFormatErrors, ChecksumCoverage) {
  auto r = load(with(kFrame, "covers = [0, 10]", "covers = [0, 11]"));
  EXPECT_TRUE(has(r, "cannot cover itself")) << text_of(r);
  r = load(with(kFrame, "type = \"xor8\", at = 11", "type = \"crc16-modbus\", at = 11"));
  EXPECT_TRUE(has(r, "a 2-byte checksum at 11 runs past the 12-byte frame")) << text_of(r);
  r = load(with(kFrame, "type = \"xor8\"", "type = \"crc32-mpeg\""));
  EXPECT_TRUE(has(r, "did you mean 'crc32-mpeg2'?")) << text_of(r);
}

TEST(FrameFormatErrors, UnitsAndSettings) {
  auto r = load(with(kFrame, "unit = \"deg/s\"", "unit = \"deg/sec\""));
  EXPECT_TRUE(has(r, "unknown unit 'deg/sec'; did you mean 'deg/s'?")) << text_of(r);
  r = load(with(kFrame, "unit = \"deg/s\"", "unit = \"degC\""));
  EXPECT_TRUE(has(r, "needs a rate unit")) << text_of(r);
  r = load(with(kFrame, "unit = \"deg/s\"", "unit = { setting = \"fmt\", a = \"deg/s\" }"));
  EXPECT_TRUE(has(r, "no setting 'fmt'")) << text_of(r);
  r = load(with(kFrame, "[rate]",
                "[settings.fmt]\nvalues = [\"a\", \"b\"]\n\n[rate]") );
  EXPECT_TRUE(r.ok()) << text_of(r);
  r = load(with(with(kFrame, "[rate]", "[settings.fmt]\nvalues = [\"a\", \"b\"]\n\n[rate]"),
                "unit = \"deg/s\"", "unit = { setting = \"fmt\", a = \"deg/s\" }"));
  EXPECT_TRUE(has(r, "missing the value for fmt = \"b\"")) << text_of(r);
}

TEST(FrameFormatErrors, SequenceAndStatus) {
  auto r = load(with(kFrame, "type = \"u8\"\n\n[status]", "type = \"u8\"\nmodulo = 300\n\n[status]"));
  EXPECT_TRUE(has(r, "'modulo' 300 must be 2 .. 2^8")) << text_of(r);
  r = load(with(kFrame, "bit = 0, good", "bit = 8, good"));
  EXPECT_TRUE(has(r, "bit 8 is outside the 8-bit status field")) << text_of(r);
  r = load(with(kFrame, "good = \"set\"", "good = \"set\", channel = \"y\""));
  EXPECT_TRUE(has(r, "no channel 'y'; did you mean 'z'?")) << text_of(r);
}

TEST(FrameFormatErrors, CommandsNeedTheirPlaceholders) {
  auto text = kFrame + "\n[commands]\nset = \"SET {name}\"\n";
  auto r = load(text);
  EXPECT_TRUE(has(r, "'set' = \"SET {name}\" must contain {value}")) << text_of(r);
  text = with(kFrame, "default_hz = 100", "default_hz = 100\ncommand = \"rate\"");
  r = load(text);
  EXPECT_TRUE(has(r, "[rate] has a command, but there is no [commands]")) << text_of(r);
}

TEST(FrameFormatErrors, LinkBudgetIsAWarning) {
  const auto r = load(with(kFrame, "[rate]", "[link]\nbaud = 9600\n\n[rate]"));
  EXPECT_TRUE(r.ok()) << text_of(r);
  EXPECT_TRUE(has(r, "warning: [rate]: 12-byte frames at 100 Hz need more than the 9600 baud")) << text_of(r);
}
