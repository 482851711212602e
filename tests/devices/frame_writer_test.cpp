// "A new frame format needs a TOML file and no code": a format fogrig has never seen, described
// here in the test, written by an independent Python program (struct + its own CRC code,
// tests/devices/frame_writer.py), decoded by the generic parser. Every frame the writer meant to
// deliver comes out with its values; the dropped, corrupted and noisy parts show in the counters.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "fogrig/devices/description.hpp"
#include "fogrig/protocols/described_frame.hpp"
#include "process.hpp"

namespace dev = fogrig::devices;
namespace desc = fogrig::protocols::desc;

namespace {

const char* kDescription = R"(# written by the test, from the writer's layout only
[device]
kind = "gyro-frame"
name = "acme-test"
summary = "a 28-byte little-endian IMU frame fogrig has no code for"

[link]
baud = 460800

[rate]
default_hz = 400

[frame]
sync = [0x55, 0xAA, 0x10]
length = 28
byte_order = "little"
checksum = { type = "crc16-ccitt-false", at = 26, covers = [3, 25], byte_order = "big" }

[sequence]
offset = 3
type = "u16"
byte_order = "big"
modulo = 10000

[[channels]]
name = "x"
offset = 5
type = "i32"
unit = "udeg/s"

[[channels]]
name = "y"
offset = 9
type = "i16"
scale = 0.01
unit = "deg/s"

[[channels]]
name = "z"
offset = 11
type = "f32"
unit = "urad"          # an angle increment per sample

[temperature]
offset = 15
type = "u8"
add = -40
unit = "degC"

[status]
offset = 17
type = "u8"

[status.bits]
X_GOOD = { bit = 0, good = "set", channel = "x" }
Y_GOOD = { bit = 1, good = "set", channel = "y" }
Z_GOOD = { bit = 2, good = "set", channel = "z" }
ALARM = { bit = 4, good = "clear" }

[time]
offset = 18
type = "u32"
scale = 100
unit = "us"
)";

struct Truth {
  std::uint64_t seq;
  double x, y, z_urad;
  int temp;
  bool valid;
  double time_s;
};

}  // namespace

TEST(FrameWriter, AnIndependentWriterIsDecodedFromTheDescriptionAlone) {
  fogrig::test::TempDir dir;
  {
    std::ofstream f(dir.file("acme.toml"));
    f << kDescription;
  }
  const auto loaded = dev::load_description_file(dir.file("acme.toml"));
  ASSERT_TRUE(loaded.ok());
  ASSERT_TRUE(loaded.description->gyro);
  const auto fmt = loaded.description->gyro;

  const auto r = fogrig::test::run({"/usr/bin/python3", std::string(FOGRIG_SOURCE_DIR) + "/tests/devices/frame_writer.py",
                                    "--frames", "1000", "--rate", "400", "--out", dir.file("stream.bin"),
                                    "--truth", dir.file("truth.csv")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ifstream in(dir.file("stream.bin"), std::ios::binary);
  const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::vector<Truth> truth;
  std::ifstream t(dir.file("truth.csv"));
  std::string line;
  std::getline(t, line);
  while (std::getline(t, line)) {
    std::istringstream ss(line);
    Truth x{};
    char c;
    int valid = 0;
    ss >> x.seq >> c >> x.x >> c >> x.y >> c >> x.z_urad >> c >> x.temp >> c >> valid >> c >> x.time_s;
    x.valid = valid != 0;
    truth.push_back(x);
  }
  ASSERT_EQ(truth.size(), 993u);

  desc::FrameParser p(fmt);
  std::vector<dev::FrameSample> got;
  for (std::size_t pos = 0; pos < bytes.size(); pos += 57)
    p.feed(std::span(bytes).subspan(pos, std::min<std::size_t>(57, bytes.size() - pos)), {}, got);
  ASSERT_EQ(got.size(), truth.size());
  std::size_t invalid = 0;
  for (std::size_t i = 0; i < got.size(); ++i) {
    const auto& s = got[i];
    const auto& w = truth[i];
    ASSERT_EQ(s.channels, 3u);
    EXPECT_EQ(s.sequence, w.seq) << i;
    EXPECT_DOUBLE_EQ(s.rate_dps[0], w.x) << i;
    EXPECT_DOUBLE_EQ(s.rate_dps[1], w.y) << i;
    EXPECT_NEAR(s.rate_dps[2], w.z_urad * 1e-6 * 400.0 * 180.0 / 3.14159265358979323846, 1e-9) << i;
    EXPECT_DOUBLE_EQ(*s.temperature_c, w.temp) << i;
    EXPECT_EQ(s.valid, w.valid) << i;
    EXPECT_NEAR(*s.device_time_s, w.time_s, 1e-6) << i;  // unwrapped across 2^32 ticks
    invalid += !w.valid;
  }
  const auto& c = p.counters();
  EXPECT_EQ(c.frames, 993u);
  EXPECT_EQ(c.crc_errors, 1u);     // the flipped bit
  EXPECT_EQ(c.resync_bytes, 60u);  // 8 x 4 bytes of noise, and the corrupted frame
  EXPECT_EQ(c.seq_gaps, 7u);       // 6 frames never sent, 1 corrupted (across the 9999 -> 0 wrap)
  EXPECT_EQ(c.missed, 7u);
  EXPECT_EQ(c.invalid, invalid);
  EXPECT_GT(invalid, 5u);
  EXPECT_EQ(c.bytes, 28 * c.frames + c.resync_bytes + p.pending());
}
