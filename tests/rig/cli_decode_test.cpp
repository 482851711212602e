// `fogrig decode` as a user runs it: a capture made by fogrig-make-capture (which knows what it
// corrupted), decoded to CSV; the summary line and the rows must match the construction.
#include <gtest/gtest.h>

#include <sstream>
#include <string>
#include <vector>

#include "fogrig/devices/description.hpp"
#include "fogrig/protocols/described_frame.hpp"
#include "process.hpp"

using fogrig::test::bin;
using fogrig::test::run;
using fogrig::test::TempDir;

namespace {

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

std::string trim(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
  return s;
}

}  // namespace

TEST(CliDecode, CountersMatchTheInjectedCorruption) {
  TempDir dir;
  const auto cap = dir.file("cap.bin");
  const auto made = run({bin("fogrig-make-capture"), cap, "--frames", "5000", "--flip", "7",
                         "--drop", "5", "--garbage", "4", "--invalid", "3", "--seed", "3"});
  ASSERT_EQ(made.exit_code, 0) << made.err;
  const auto csv = dir.file("out.csv");
  const auto r = run({bin("fogrig"), "decode", cap, "--csv", csv});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(trim(r.err), trim(made.out));
  // 5000 sent - 5 dropped - 7 corrupted = 4988 good frames, one row each.
  const auto rows = lines(fogrig::test::read_file(csv));
  ASSERT_EQ(rows.size(), 4989u);
  EXPECT_EQ(rows[0], "seq,status,temperature_c,rate_dps");
  EXPECT_NE(r.err.find("frames=4988 crc_errors=7 resync_bytes=280 seq_gaps=12 missed=12 invalid=3"),
            std::string::npos)
      << r.err;
}

TEST(CliDecode, RowsCarryTheConvertedValues) {
  TempDir dir;
  const auto cap = dir.file("cap.bin");
  ASSERT_EQ(run({bin("fogrig-make-capture"), cap, "--frames", "10", "--rate-dps", "-12.5",
                 "--noise-dps", "0", "--rotfmt", "rate", "--rate-hz", "100"})
                .exit_code,
            0);
  const auto r = run({bin("fogrig"), "decode", cap, "--rotfmt", "rate", "--rate-hz", "100"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto rows = lines(r.out);  // CSV on stdout without --csv
  ASSERT_EQ(rows.size(), 11u);
  EXPECT_EQ(rows[1], "0,4,25.00,-12.5");
  EXPECT_EQ(rows[10], "9,4,25.01,-12.5");
}

TEST(CliDecode, DeltaFormatUsesTheDataRate) {
  TempDir dir;
  const auto cap = dir.file("cap.bin");
  ASSERT_EQ(run({bin("fogrig-make-capture"), cap, "--frames", "10", "--rate-dps", "10",
                 "--noise-dps", "0", "--rate-hz", "1000"})
                .exit_code,
            0);
  // Told the wrong rate, the converted value scales with it: the unit is device state.
  const auto right = lines(run({bin("fogrig"), "decode", cap, "--rate-hz", "1000"}).out);
  const auto wrong = lines(run({bin("fogrig"), "decode", cap, "--rate-hz", "100"}).out);
  ASSERT_EQ(right.size(), 11u);
  ASSERT_EQ(wrong.size(), 11u);
  const double r = std::stod(right[1].substr(right[1].rfind(',') + 1));
  const double w = std::stod(wrong[1].substr(wrong[1].rfind(',') + 1));
  EXPECT_NEAR(r, 10.0, 1e-5);
  EXPECT_NEAR(w, 1.0, 1e-6);
}

TEST(CliDecode, UnreadableFileIsExit2NamingTheFile) {
  const auto r = run({bin("fogrig"), "decode", "/nonexistent/capture.bin"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("/nonexistent/capture.bin"), std::string::npos) << r.err;
}

TEST(CliDecode, BadArgumentsAreExit2) {
  TempDir dir;
  const auto cap = dir.file("cap.bin");
  fogrig::test::write_file(cap, "");
  EXPECT_EQ(run({bin("fogrig"), "decode", cap, "--rotfmt", "radians"}).exit_code, 2);
  EXPECT_EQ(run({bin("fogrig"), "decode", cap, "--rate-hz", "0"}).exit_code, 2);
  EXPECT_EQ(run({bin("fogrig"), "decode", cap, "--temp-units", "F"}).exit_code, 2);
  EXPECT_EQ(run({bin("fogrig"), "decode"}).exit_code, 2);
  EXPECT_EQ(run({bin("fogrig"), "decode", cap, "--csv", "/nonexistent/dir/out.csv"}).exit_code, 2);
}

TEST(CliDecode, EmptyAndGarbageFilesAreReadWithCounters) {
  TempDir dir;
  const auto cap = dir.file("junk.bin");
  fogrig::test::write_file(cap, std::string(1000, '\x11'));
  const auto r = run({bin("fogrig"), "decode", cap});
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.err.find("frames=0 crc_errors=0 resync_bytes=1000"), std::string::npos) << r.err;
}

// Issue 19: `fogrig decode --gyro-device` decodes a described frame (fog-le16: little-endian,
// a 16-bit sequence, delta-angle counts, CRC-16/CCITT-FALSE) with the drivers' decoder; the
// capture is written here by the description's encoder, one frame damaged.
TEST(CliDecode, ADescribedFrameDecodesWithGyroDevice) {
  namespace desc = fogrig::protocols::desc;
  const auto fmt = fogrig::devices::shipped_gyro("fog-le16");
  desc::FrameConfig cfg = desc::FrameConfig::defaults(*fmt);
  cfg.rate_hz = 400;
  const desc::FrameEncoder enc(fmt, cfg);
  std::vector<std::uint8_t> cap;
  for (unsigned i = 0; i < 20; ++i) {
    desc::FrameValues v;
    v.rate_dps[0] = 5.0;
    v.temperature_c = 27.0;
    v.sequence = 65530 + i;  // wraps 65535 -> 0 inside
    auto f = enc.encode(v);
    if (i == 7) f[5] ^= 0x10;  // a payload bit: the checksum fails
    cap.insert(cap.end(), f.begin(), f.end());
  }
  TempDir dir;
  fogrig::test::write_file(dir.file("cap.bin"), std::string(cap.begin(), cap.end()));
  const auto r =
      run({bin("fogrig"), "decode", dir.file("cap.bin"), "--gyro-device", "fog-le16", "--rate-hz",
           "400"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("frames=19 crc_errors=1 resync_bytes=18 seq_gaps=1 missed=1 invalid=0"),
            std::string::npos)
      << r.err;
  const auto rows = lines(r.out);
  ASSERT_EQ(rows.size(), 20u);
  EXPECT_EQ(rows[1].rfind("65530,1,27.00,4.99", 0), 0u) << rows[1];  // GYRO_OK: status bit 0
  EXPECT_EQ(rows[7].rfind("0,1,27.00,", 0), 0u) << rows[7];          // 65535 -> 0
}
