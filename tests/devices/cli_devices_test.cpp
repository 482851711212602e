// `fogrig devices list` and `fogrig devices check` as a user runs them.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "process.hpp"

using fogrig::test::bin;
using fogrig::test::run;
using fogrig::test::TempDir;

namespace {

std::string shipped(const std::string& rel) {
  return std::string(FOGRIG_SOURCE_DIR) + "/drivers/descriptions/" + rel;
}

}  // namespace

TEST(CliDevices, ListNamesEveryShippedDescription) {
  const auto r = run({bin("fogrig"), "devices", "list"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* name : {"fogrig-v1", "plc-1axis", "dual-axis", "kvh-format-a", "fog-le16", "imu-3ch"})
    EXPECT_NE(r.out.find(name), std::string::npos) << name << "\n" << r.out;
  EXPECT_NE(r.out.find("modbus-table"), std::string::npos);
  EXPECT_NE(r.out.find("gyro-frame"), std::string::npos);
  EXPECT_EQ(r.out.find("invalid"), std::string::npos) << r.out;
  const auto j = run({bin("fogrig"), "devices", "list", "--json"});
  ASSERT_EQ(j.exit_code, 0);
  const auto arr = nlohmann::json::parse(j.out);
  ASSERT_GE(arr.size(), 6u);
  for (const auto& e : arr) {
    EXPECT_TRUE(e.at("kind") == "modbus-table" || e.at("kind") == "gyro-frame") << e;
    EXPECT_FALSE(e.at("summary").get<std::string>().empty());
  }
}

TEST(CliDevices, CheckShippedFilesAndNames) {
  for (const char* rel : {"tables/fogrig-v1.toml", "tables/plc-1axis.toml", "tables/dual-axis.toml",
                          "gyros/kvh-format-a.toml", "gyros/fog-le16.toml", "gyros/imu-3ch.toml"}) {
    const auto r = run({bin("fogrig"), "devices", "check", shipped(rel)});
    EXPECT_EQ(r.exit_code, 0) << rel << "\n" << r.err;
    EXPECT_NE(r.err.find("description OK (0 warnings)"), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find(": error: "), std::string::npos) << r.err;
  }
  const auto t = run({bin("fogrig"), "devices", "check", "fogrig-v1"});
  ASSERT_EQ(t.exit_code, 0) << t.err;
  EXPECT_NE(t.out.find("table map 'fogrig-v1'"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("block telemetry: input 0x0100/0x0200/0x0300 x26, every poll"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("confirmation: counter AXIS_SAMPLE_COUNTER moved"), std::string::npos) << t.out;
  const auto g = run({bin("fogrig"), "devices", "check", "kvh-format-a"});
  ASSERT_EQ(g.exit_code, 0) << g.err;
  EXPECT_NE(g.out.find("frame: 36 bytes, sync FE 81 FF 55, crc32-mpeg2 of bytes 0..31 at 32"), std::string::npos)
      << g.out;
  EXPECT_NE(g.out.find("rad (rotfmt=delta) | deg/s (rotfmt=rate)"), std::string::npos) << g.out;
  EXPECT_NE(g.out.find("39 % of 921600 baud at 1000 Hz"), std::string::npos) << g.out;
}

TEST(CliDevices, CheckReportsProblemsWithPositionsAndExitCodes) {
  TempDir dir;
  const std::string bad = dir.file("bad.toml");
  {
    std::ofstream f(bad);
    f << "[device]\nkind = \"gyro-frame\"\nname = \"x\"\nsummary = \"y\"\n\n[rate]\ndefault_hz = 100\n\n"
         "[frame]\nsync = [0xAA]\nlength = 8\nchecksum = { type = \"sum8\", at = 7, covers = [0, 6] }\n\n"
         "[[channels]]\nname = \"z\"\noffset = 1\ntype = \"i16\"\nunit = \"deg/sec\"\n";
  }
  const auto r = run({bin("fogrig"), "devices", "check", bad});
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find(bad + ":18:8: error: channel 'z': unknown unit 'deg/sec'; did you mean 'deg/s'?"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("is not a valid description: 1 error, 0 warnings"), std::string::npos) << r.err;
  const auto missing = run({bin("fogrig"), "devices", "check", dir.file("none.toml")});
  EXPECT_EQ(missing.exit_code, 2) << missing.err;
  const auto unknown = run({bin("fogrig"), "devices", "check", "kvh-format-b"});
  EXPECT_EQ(unknown.exit_code, 2) << unknown.err;
  EXPECT_NE(unknown.err.find("did you mean 'kvh-format-a'?"), std::string::npos) << unknown.err;
  const auto syntax = dir.file("syntax.toml");
  {
    std::ofstream f(syntax);
    f << "[device\nkind = 1\n";
  }
  const auto s = run({bin("fogrig"), "devices", "check", syntax});
  EXPECT_EQ(s.exit_code, 1);
  EXPECT_NE(s.err.find(syntax + ":1:"), std::string::npos) << s.err;
}
