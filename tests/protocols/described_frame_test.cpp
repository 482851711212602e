// The generic frame parser and encoder driven by drivers/descriptions/gyros/kvh-format-a.toml
// against the hand-written KVH codec: the worked examples of docs/protocols.md §1, every stream
// of kvh_parser_test.cpp, the frame-parser fuzz corpus, random corruption, all fed through both
// parsers and compared sample by sample and counter by counter. Then the other shipped formats.
#include "fogrig/protocols/described_frame.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <vector>

#include "fogrig/devices/description.hpp"
#include "fogrig/protocols/crc.hpp"
#include "fogrig/protocols/kvh_parser.hpp"

namespace kvh = fogrig::protocols::kvh;
namespace desc = fogrig::protocols::desc;
namespace dev = fogrig::devices;
using Clock = std::chrono::steady_clock;
using Bytes = std::vector<std::uint8_t>;

namespace {

std::shared_ptr<const dev::FrameFormat> kvh_format() { return dev::shipped_gyro("kvh-format-a"); }

desc::FrameConfig config_of(const kvh::LinkConfig& c) {
  const auto f = kvh_format();
  auto cfg = desc::FrameConfig::defaults(*f);
  cfg.rate_hz = c.rate_hz;
  EXPECT_TRUE(cfg.set(*f, "rotfmt", kvh::to_string(c.rotfmt)));
  EXPECT_TRUE(cfg.set(*f, "tempunits", kvh::to_string(c.temp_units)));
  return cfg;
}

// Both parsers fed the same chunks; every sample and counter compared.
struct Pair {
  explicit Pair(const kvh::LinkConfig& cfg = {}) : old_(cfg), new_(kvh_format(), config_of(cfg)) {}
  kvh::FrameParser old_;
  desc::FrameParser new_;
  std::vector<kvh::GyroSample> a;
  std::vector<dev::FrameSample> b;

  void feed(std::span<const std::uint8_t> chunk, Clock::time_point t = {}) {
    old_.feed(chunk, t, a);
    new_.feed(chunk, t, b);
  }
  void set_config(const kvh::LinkConfig& cfg) {
    old_.set_config(cfg);
    new_.set_config(config_of(cfg));
  }
  void restart() {
    old_.restart_stream();
    new_.restart_stream();
  }
  void reset() {
    old_.reset();
    new_.reset();
  }
  void expect_same(const std::string& what) const {
    const auto& ca = old_.counters();
    const auto& cb = new_.counters();
    EXPECT_EQ(ca.bytes, cb.bytes) << what;
    EXPECT_EQ(ca.frames, cb.frames) << what;
    EXPECT_EQ(ca.crc_errors, cb.crc_errors) << what;
    EXPECT_EQ(ca.resync_bytes, cb.resync_bytes) << what;
    EXPECT_EQ(ca.seq_gaps, cb.seq_gaps) << what;
    EXPECT_EQ(ca.missed, cb.missed) << what;
    EXPECT_EQ(ca.invalid, cb.invalid) << what;
    EXPECT_EQ(ca.suspect, cb.suspect) << what;
    EXPECT_EQ(old_.pending(), new_.pending()) << what;
    EXPECT_EQ(kvh::format_summary(ca), dev::format_summary(cb)) << what;
    ASSERT_EQ(a.size(), b.size()) << what;
    for (std::size_t i = 0; i < a.size(); ++i) {
      const auto& x = a[i];
      const auto& y = b[i];
      ASSERT_EQ(y.channels, 1u);
      EXPECT_EQ(x.arrival, y.arrival) << what << " #" << i;
      EXPECT_EQ(x.index, y.index) << what << " #" << i;
      EXPECT_EQ(x.device_index, y.device_index) << what << " #" << i;
      EXPECT_EQ(x.sequence, y.sequence) << what << " #" << i;
      EXPECT_EQ(x.status, y.status) << what << " #" << i;
      EXPECT_EQ(x.valid, y.valid) << what << " #" << i;
      EXPECT_EQ(x.valid, y.channel_valid[0]) << what << " #" << i;
      EXPECT_EQ(x.suspect, y.suspect) << what << " #" << i;
      EXPECT_EQ(x.missed_before, y.missed_before) << what << " #" << i;
      EXPECT_EQ(std::bit_cast<std::uint32_t>(x.raw_z), y.raw_bits[0]) << what << " #" << i;
      // Bit-identical values (NaN compares as NaN).
      if (std::isnan(x.rate_dps)) {
        EXPECT_TRUE(std::isnan(y.rate_dps[0])) << what << " #" << i;
      } else {
        EXPECT_EQ(std::bit_cast<std::uint64_t>(x.rate_dps), std::bit_cast<std::uint64_t>(y.rate_dps[0]))
            << what << " #" << i << " " << x.rate_dps << " vs " << y.rate_dps[0];
      }
      ASSERT_TRUE(y.temperature_c.has_value());
      EXPECT_EQ(std::bit_cast<std::uint64_t>(x.temperature_c), std::bit_cast<std::uint64_t>(*y.temperature_c))
          << what << " #" << i;
      EXPECT_FALSE(y.device_time_s.has_value());
    }
  }
};

Bytes stream(std::size_t n, std::uint8_t first_seq = 0, double rate_dps = 1.0,
             const kvh::LinkConfig& cfg = {}) {
  Bytes out;
  for (std::size_t i = 0; i < n; ++i) {
    kvh::Frame f;
    f.sequence = static_cast<std::uint8_t>((first_seq + i) % 128);
    f.z = kvh::dps_to_rotation(rate_dps + 0.001 * static_cast<double>(i), cfg);
    f.temperature = kvh::c_to_temperature(20.0 + 0.01 * static_cast<double>(i), cfg.temp_units);
    const auto b = kvh::encode(f);
    out.insert(out.end(), b.begin(), b.end());
  }
  return out;
}

// docs/protocols.md §1, worked examples.
const kvh::FrameBytes kExample1{0xFE, 0x81, 0xFF, 0x55, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
                                0x39, 0x37, 0x02, 0xD3, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
                                0x00, 0x00, 0x00, 0x00, 0x04, 0x2A, 0x0B, 0xB8, 0x95, 0x34, 0xFE, 0x88};
const kvh::FrameBytes kExample2{0xFE, 0x81, 0xFF, 0x55, 0x37, 0xA9, 0x6A, 0x6E, 0x38, 0x58, 0x6C, 0x1F,
                                0xB7, 0x5B, 0xF8, 0x62, 0xBF, 0x80, 0x3E, 0x78, 0xBB, 0x65, 0x0D, 0x28,
                                0x3B, 0x0A, 0x37, 0xAC, 0x77, 0x3D, 0x00, 0x28, 0x4B, 0xFA, 0x34, 0xD8};

const std::vector<kvh::LinkConfig> kConfigs{
    {kvh::RotFmt::delta, 1000.0, kvh::TempUnits::C_100},
    {kvh::RotFmt::rate, 1000.0, kvh::TempUnits::C_100},
    {kvh::RotFmt::delta, 100.0, kvh::TempUnits::C},
    {kvh::RotFmt::rate, 5000.0, kvh::TempUnits::C},
    {kvh::RotFmt::delta, 3600.0, kvh::TempUnits::C_100},
};

}  // namespace

TEST(DescribedFrameKvh, WorkedExamplesDecodeAsTheHandWrittenParser) {
  for (const auto& cfg : kConfigs) {
    Pair p(cfg);
    p.feed(kExample1);
    p.feed(kExample2);
    p.expect_same("examples");
    ASSERT_EQ(p.b.size(), 2u);
  }
  Pair p;
  p.feed(kExample1);
  ASSERT_EQ(p.b.size(), 1u);
  EXPECT_EQ(p.b[0].sequence, 42u);
  EXPECT_NEAR(p.b[0].rate_dps[0], 10.0, 1e-5);
  EXPECT_DOUBLE_EQ(*p.b[0].temperature_c, 30.0);
  EXPECT_TRUE(p.b[0].valid);
}

TEST(DescribedFrameKvh, EncoderWritesWorkedExample1ByteForByte) {
  desc::FrameEncoder enc(kvh_format(), config_of({kvh::RotFmt::delta, 1000.0, kvh::TempUnits::C_100}));
  desc::FrameValues v;
  v.rate_dps[0] = 10.0;
  v.sequence = 42;
  v.temperature_c = 30.0;
  const auto b = enc.encode(v);
  EXPECT_EQ(b, Bytes(kExample1.begin(), kExample1.end()));
  EXPECT_EQ(fogrig::protocols::crc32_mpeg2(b), 0u);
}

TEST(DescribedFrameKvh, EncoderMatchesTheHandWrittenEncoder) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> rate(-2000.0, 2000.0);
  std::uniform_real_distribution<double> temp(-60.0, 400.0);
  for (const auto& cfg : kConfigs) {
    desc::FrameEncoder enc(kvh_format(), config_of(cfg));
    for (int i = 0; i < 500; ++i) {
      kvh::Frame f;
      const double r = i == 0 ? std::nan("") : rate(rng);
      const double t = i == 1 ? 1e9 : (i == 2 ? std::nan("") : temp(rng));
      f.z = kvh::dps_to_rotation(r, cfg);
      f.temperature = kvh::c_to_temperature(t, cfg.temp_units);
      f.sequence = static_cast<std::uint8_t>(rng() % 128);
      f.status = (rng() & 1) ? kvh::kStatusZValid : 0;
      desc::FrameValues v;
      v.rate_dps[0] = r;
      v.temperature_c = t;
      v.sequence = f.sequence;
      v.valid = f.status != 0;
      const auto want = kvh::encode(f);
      const auto got = enc.encode(v);
      ASSERT_EQ(got, Bytes(want.begin(), want.end())) << "rate " << r << " temp " << t;
      // Raw status given verbatim.
      v.status = 0x77;
      f.status = 0x77;
      const auto want2 = kvh::encode(f);
      ASSERT_EQ(enc.encode(v), Bytes(want2.begin(), want2.end()));
    }
  }
}

TEST(DescribedFrameKvh, ParserTestStreamsGiveIdenticalResults) {
  {  // clean, with the 127 -> 0 wrap twice
    Pair p;
    p.feed(stream(300));
    p.expect_same("clean");
  }
  {  // corruption split across random chunks
    auto bytes = stream(500);
    bytes[36 * 10 + 14] ^= 0x40;
    bytes.insert(bytes.begin() + 36 * 20, {0xFE, 0x81, 0x00});
    bytes.erase(bytes.begin() + 36 * 100, bytes.begin() + 36 * 103);
    std::mt19937 rng(7);
    for (int trial = 0; trial < 20; ++trial) {
      Pair p;
      std::size_t pos = 0;
      while (pos < bytes.size()) {
        const std::size_t n = std::min<std::size_t>(1 + rng() % 80, bytes.size() - pos);
        p.feed(std::span(bytes).subspan(pos, n), Clock::time_point{std::chrono::milliseconds(pos)});
        pos += n;
      }
      p.expect_same("chunked corruption");
    }
  }
  {  // byte by byte, garbage first
    Bytes bytes{0x01, 0x02, 0xFE, 0x03, 0xFE, 0x81, 0xFF};
    const auto s = stream(3);
    bytes.insert(bytes.end(), s.begin(), s.end());
    Pair p;
    for (std::size_t i = 0; i < bytes.size(); ++i) p.feed(std::span(bytes).subspan(i, 1));
    p.expect_same("byte by byte");
  }
  {  // a false header inside the payload, starting mid-frame
    kvh::Frame f;
    f.z = std::bit_cast<float>(0xFE81FF55u);
    f.sequence = 5;
    const auto b = kvh::encode(f);
    Bytes bytes(b.begin() + 1, b.end());
    const auto more = stream(2, 6);
    bytes.insert(bytes.end(), more.begin(), more.end());
    Pair p;
    p.feed(bytes);
    p.expect_same("false header");
    EXPECT_EQ(p.new_.counters().crc_errors, 1u);
  }
  {  // gaps and the wrap
    auto bytes = stream(20, 120);
    bytes.erase(bytes.begin() + 36 * 11, bytes.begin() + 36 * 12);
    bytes.erase(bytes.begin() + 36 * 5, bytes.begin() + 36 * 7);
    const auto across = stream(1, 126);
    bytes.insert(bytes.end(), across.begin(), across.end());
    const auto after = stream(1, 1);
    bytes.insert(bytes.end(), after.begin(), after.end());
    Pair p;
    p.feed(bytes);
    p.expect_same("gaps");
    EXPECT_EQ(p.new_.counters().seq_gaps, 4u);
  }
  {  // invalid status, configuration change and suspect frames, restart, reset
    Pair p;
    for (int i = 0; i < 4; ++i) {
      kvh::Frame f;
      f.sequence = static_cast<std::uint8_t>(i);
      f.status = i == 2 ? 0x00 : 0x04;
      p.feed(kvh::encode(f));
    }
    const kvh::LinkConfig c2{kvh::RotFmt::rate, 500.0, kvh::TempUnits::C};
    p.set_config(c2);
    p.feed(stream(4, 4, 7.5, c2));
    auto partial = stream(3, 8, 7.5, c2);
    partial.resize(partial.size() - 10);
    p.feed(partial);
    p.restart();
    p.feed(stream(3, 90, 7.5, c2));
    p.expect_same("status, config, restart");
    EXPECT_EQ(p.new_.counters().suspect, 2u);
    p.reset();
    p.a.clear();
    p.b.clear();
    p.feed(stream(2, 40));
    p.expect_same("after reset");
  }
}

TEST(DescribedFrameKvh, RandomCorruptionGivesIdenticalResults) {
  std::mt19937 rng(19);
  for (int trial = 0; trial < 200; ++trial) {
    const auto& cfg = kConfigs[static_cast<std::size_t>(trial) % kConfigs.size()];
    auto bytes = stream(60, static_cast<std::uint8_t>(rng() % 128), 3.0, cfg);
    const int edits = static_cast<int>(rng() % 12);
    for (int e = 0; e < edits && !bytes.empty(); ++e) {
      const std::size_t at = rng() % bytes.size();
      switch (rng() % 4) {
        case 0: bytes[at] ^= static_cast<std::uint8_t>(1u << (rng() % 8)); break;
        case 1: bytes.erase(bytes.begin() + static_cast<std::ptrdiff_t>(at)); break;
        case 2: bytes.insert(bytes.begin() + static_cast<std::ptrdiff_t>(at), static_cast<std::uint8_t>(rng())); break;
        default: bytes.erase(bytes.begin() + static_cast<std::ptrdiff_t>(at),
                             bytes.begin() + static_cast<std::ptrdiff_t>(std::min(bytes.size(), at + 36)));
      }
    }
    Pair p(cfg);
    std::size_t pos = 0;
    while (pos < bytes.size()) {
      const std::size_t n = std::min<std::size_t>(1 + rng() % 100, bytes.size() - pos);
      p.feed(std::span(bytes).subspan(pos, n));
      pos += n;
    }
    p.expect_same("trial " + std::to_string(trial));
    if (HasFailure()) break;
  }
  // Pure noise with sprinkled headers (every CRC check runs).
  Bytes noise(100000);
  for (auto& b : noise) b = static_cast<std::uint8_t>(rng());
  for (std::size_t i = 0; i + 4 < noise.size(); i += 997) {
    noise[i] = 0xFE; noise[i + 1] = 0x81; noise[i + 2] = 0xFF; noise[i + 3] = 0x55;
  }
  Pair p;
  p.feed(noise);
  p.expect_same("noise");
  EXPECT_GT(p.new_.counters().crc_errors, 90u);
}

TEST(DescribedFrameKvh, FuzzCorpusGivesIdenticalCounters) {
  // The inputs of protocols/fuzz/corpus/kvh_frame_parser, fed as the fuzz target feeds them
  // (first byte: the chunking seed; whole and chunked).
  const std::filesystem::path dir = std::string(FOGRIG_SOURCE_DIR) + "/protocols/fuzz/corpus/kvh_frame_parser";
  std::size_t files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    std::ifstream in(e.path(), std::ios::binary);
    const Bytes data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (data.empty()) continue;
    ++files;
    const std::uint8_t seed = data[0];
    const std::span<const std::uint8_t> bytes(data.data() + 1, data.size() - 1);
    Pair whole;
    whole.feed(bytes);
    whole.expect_same(e.path().filename().string() + " whole");
    Pair chunked(kvh::LinkConfig{seed & 1 ? kvh::RotFmt::rate : kvh::RotFmt::delta, 1000.0, kvh::TempUnits::C_100});
    chunked.set_config(kvh::LinkConfig{});
    std::size_t pos = 0, step = 1 + seed % 41;
    while (pos < bytes.size()) {
      const std::size_t n = std::min(step, bytes.size() - pos);
      chunked.feed(bytes.subspan(pos, n));
      pos += n;
      step = 1 + (step * 7 + 3) % 53;
    }
    chunked.expect_same(e.path().filename().string() + " chunked");
  }
  EXPECT_GE(files, 2u);
}

TEST(DescribedFrameKvh, LinkBudgetMatches) {
  const auto f = kvh_format();
  for (const double hz : {1.0, 25.0, 100.0, 1000.0, 2560.0, 2561.0, 5000.0, 0.5, 20000.0})
    for (const unsigned baud : {9600u, 115200u, 921600u, 0u}) {
      const auto a = kvh::link_budget(hz, baud);
      const auto b = desc::link_budget(*f, hz, baud);
      EXPECT_EQ(a.feasible, b.feasible) << hz << " " << baud;
      EXPECT_EQ(a.bits_per_s, b.bits_per_s);
      EXPECT_EQ(a.utilisation, b.utilisation);
    }
}

// ---- the other shipped formats -------------------------------------------------------------

TEST(DescribedFrame, EveryShippedFormatRoundTripsThroughItsEncoder) {
  for (const char* name : {"kvh-format-a", "fog-le16", "imu-3ch"}) {
    const auto f = dev::shipped_gyro(name);
    auto cfg = desc::FrameConfig::defaults(*f);
    desc::FrameEncoder enc(f, cfg);
    desc::FrameParser parser(f, cfg);
    std::vector<dev::FrameSample> out;
    const std::uint64_t mod = f->sequence ? f->sequence->modulo : 1;
    Bytes all;
    for (std::uint64_t i = 0; i < 3 * mod + 5 && i < 400; ++i) {
      desc::FrameValues v;
      for (std::size_t c = 0; c < f->channels.size(); ++c) v.rate_dps[c] = 10.0 * static_cast<double>(c + 1) + 0.5;
      v.temperature_c = 31.25;
      v.sequence = i;
      v.device_time_s = 1.0 + static_cast<double>(i) / cfg.rate_hz;
      v.valid = i % 7 != 3;
      const auto b = enc.encode(v);
      ASSERT_EQ(b.size(), f->length);
      all.insert(all.end(), b.begin(), b.end());
    }
    parser.feed(all, Clock::time_point{}, out);
    const auto& c = parser.counters();
    EXPECT_EQ(c.crc_errors, 0u) << name;
    EXPECT_EQ(c.resync_bytes, 0u) << name;
    EXPECT_EQ(c.seq_gaps, 0u) << name;
    EXPECT_EQ(c.bytes, f->length * c.frames + c.resync_bytes + parser.pending()) << name;
    ASSERT_EQ(out.size(), all.size() / f->length) << name;
    for (std::size_t i = 0; i < out.size(); ++i) {
      EXPECT_EQ(out[i].valid, i % 7 != 3) << name << " #" << i;
      for (std::size_t ch = 0; ch < f->channels.size(); ++ch)
        EXPECT_NEAR(out[i].rate_dps[ch], 10.0 * static_cast<double>(ch + 1) + 0.5, 1e-4) << name;
      EXPECT_NEAR(*out[i].temperature_c, 31.25, 0.1) << name;
      if (f->time) {
        ASSERT_TRUE(out[i].device_time_s.has_value()) << name;
        EXPECT_NEAR(*out[i].device_time_s, 1.0 + static_cast<double>(i) / cfg.rate_hz, 1e-5) << name;
      }
    }
  }
}

TEST(DescribedFrame, LittleEndianFrameByteForByte) {
  // fog-le16: A5 5A | seq u16 LE | z i32 LE (50 nrad) | temp i16 LE (1/16 degC + 25) |
  // time u32 LE (us) | status | reserved | CRC-16/CCITT-FALSE of bytes 2..15, low byte first.
  const auto f = dev::shipped_gyro("fog-le16");
  auto cfg = desc::FrameConfig::defaults(*f);
  ASSERT_EQ(cfg.rate_hz, 400.0);
  Bytes b{0xA5, 0x5A, 0x34, 0x12, 0x00, 0x00, 0x00, 0x00, 0x20, 0x00, 0x40, 0x42, 0x0F, 0x00, 0x01, 0x00, 0, 0};
  // z = 10 deg/s at 400 Hz: 0.025 deg = 436332.3 nrad = 8726.6 counts -> 8727 = 0x00002217.
  b[4] = 0x17; b[5] = 0x22;
  const std::uint16_t crc = fogrig::protocols::crc16_ccitt_false(std::span(b).subspan(2, 14));
  b[16] = static_cast<std::uint8_t>(crc & 0xFF);
  b[17] = static_cast<std::uint8_t>(crc >> 8);
  desc::FrameParser p(f, cfg);
  std::vector<dev::FrameSample> out;
  p.feed(b, Clock::time_point{}, out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].sequence, 0x1234u);
  EXPECT_NEAR(out[0].rate_dps[0], 8727 * 50e-9 * 400.0 * 180.0 / 3.141592653589793, 1e-12);
  EXPECT_NEAR(out[0].rate_dps[0], 10.0, 0.002);
  EXPECT_DOUBLE_EQ(*out[0].temperature_c, 25.0 + 32.0 / 16.0);
  EXPECT_DOUBLE_EQ(*out[0].device_time_s, 1.0);  // 0x000F4240 us
  EXPECT_TRUE(out[0].valid);
  // The encoder writes the same bytes.
  desc::FrameEncoder enc(f, cfg);
  desc::FrameValues v;
  v.rate_dps[0] = 8727 * 50e-9 * 400.0 * 180.0 / 3.141592653589793;
  v.temperature_c = 27.0;
  v.sequence = 0x1234;
  v.device_time_s = 1.0;
  EXPECT_EQ(enc.encode(v), b);
  // BIT_FAIL (bit 7) set: invalid; the CRC's byte order matters.
  b[14] = 0x81;
  auto crc2 = fogrig::protocols::crc16_ccitt_false(std::span(b).subspan(2, 14));
  b[16] = static_cast<std::uint8_t>(crc2 >> 8);  // big-endian: wrong for this format
  b[17] = static_cast<std::uint8_t>(crc2 & 0xFF);
  p.feed(b, Clock::time_point{}, out);
  EXPECT_EQ(out.size(), 1u);
  EXPECT_EQ(p.counters().crc_errors, 1u);
  std::swap(b[16], b[17]);
  p.feed(b, Clock::time_point{}, out);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_FALSE(out[1].valid);
  EXPECT_EQ(p.counters().invalid, 1u);
}

TEST(DescribedFrame, SixteenBitSequenceWrapsWithoutAGap) {
  const auto f = dev::shipped_gyro("fog-le16");
  desc::FrameEncoder enc(f);
  desc::FrameParser p(f);
  std::vector<dev::FrameSample> out;
  for (const std::uint64_t s : {65533u, 65534u, 65535u, 0u, 1u, 4u}) {
    desc::FrameValues v;
    v.sequence = s;
    p.feed(enc.encode(v), Clock::time_point{}, out);
  }
  EXPECT_EQ(p.counters().seq_gaps, 1u);
  EXPECT_EQ(p.counters().missed, 2u);
  EXPECT_EQ(out.back().device_index, 7u);
}

TEST(DescribedFrame, ImuChannelsSettingsAndMaskedCounter) {
  const auto f = dev::shipped_gyro("imu-3ch");
  ASSERT_EQ(f->channels.size(), 3u);
  auto cfg = desc::FrameConfig::defaults(*f);  // output = rad: rad/s on the wire
  desc::FrameEncoder enc(f, cfg);
  desc::FrameValues v;
  v.rate_dps = {1.0, -2.0, 45.0};
  v.sequence = 63;
  v.channel_valid = {true, false, true};
  const auto b = enc.encode(v);
  // x = 1 deg/s in rad/s as float32, big-endian at offset 4.
  EXPECT_EQ((std::uint32_t{b[4]} << 24) | (std::uint32_t{b[5]} << 16) | (std::uint32_t{b[6]} << 8) | b[7],
            std::bit_cast<std::uint32_t>(static_cast<float>(3.141592653589793 / 180.0)));
  EXPECT_EQ(b[2] & 0x3F, 63);
  EXPECT_EQ(b[3], 0x05);  // X_OK, Z_OK; Y not ok; SELFTEST_FAIL clear
  // CRC-16/MODBUS over 2..21, low byte first.
  const auto crc = fogrig::protocols::crc16_modbus(std::span(b).subspan(2, 20));
  EXPECT_EQ(b[22], crc & 0xFF);
  EXPECT_EQ(b[23], crc >> 8);
  desc::FrameParser p(f, cfg);
  std::vector<dev::FrameSample> out;
  p.feed(b, Clock::time_point{}, out);
  desc::FrameValues w;
  w.sequence = 64;  // wraps to 0: no gap after 63
  p.feed(enc.encode(w), Clock::time_point{}, out);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_FALSE(out[0].valid);
  EXPECT_TRUE(out[0].channel_valid[0]);
  EXPECT_FALSE(out[0].channel_valid[1]);
  EXPECT_NEAR(out[0].rate_dps[2], 45.0, 1e-5);
  EXPECT_EQ(out[1].sequence, 0u);
  EXPECT_EQ(p.counters().seq_gaps, 0u);
  EXPECT_EQ(p.counters().invalid, 1u);
  // The device told to send deg/s: the parser reads the same field as deg/s, and flags suspect.
  ASSERT_TRUE(cfg.set(*f, "output", "deg"));
  p.set_config(cfg);
  desc::FrameEncoder deg(f, cfg);
  desc::FrameValues d;
  d.rate_dps = {5.0, 6.0, 7.0};
  d.sequence = 1;
  const auto bd = deg.encode(d);
  EXPECT_EQ((std::uint32_t{bd[4]} << 24) | (std::uint32_t{bd[5]} << 16) | (std::uint32_t{bd[6]} << 8) | bd[7],
            std::bit_cast<std::uint32_t>(5.0f));
  p.feed(bd, Clock::time_point{}, out);
  EXPECT_DOUBLE_EQ(out.back().rate_dps[0], 5.0);
  EXPECT_TRUE(out.back().suspect);
  EXPECT_EQ(p.counters().suspect, 1u);
}

TEST(DescribedFrame, ChecksumCheckValues) {
  const std::string s = "123456789";
  const std::span<const std::uint8_t> b(reinterpret_cast<const std::uint8_t*>(s.data()), s.size());
  EXPECT_EQ(desc::checksum(dev::ChecksumKind::crc32_mpeg2, b), 0x0376E6E7u);
  EXPECT_EQ(desc::checksum(dev::ChecksumKind::crc16_ccitt_false, b), 0x29B1u);
  EXPECT_EQ(desc::checksum(dev::ChecksumKind::crc16_modbus, b), 0x4B37u);
  EXPECT_EQ(desc::checksum(dev::ChecksumKind::xor8, b), 0x31u);  // '1'^...^'9'
  EXPECT_EQ(desc::checksum(dev::ChecksumKind::sum8, b), 0xDDu);  // 477 mod 256
}
