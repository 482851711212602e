// The generic command codec driven by kvh-format-a.toml against the hand-written KVH command
// set (kvh_commands.hpp): the lines the host sends, the device's verdict on any line, its
// replies, and the host's reply stream (echoes, errors, BIT records, stray frames), on the
// command-parser fuzz corpus, the cases of kvh_commands_test.cpp and random streams.
#include "fogrig/protocols/described_commands.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "fogrig/devices/description.hpp"
#include "fogrig/protocols/kvh_commands.hpp"
#include "fogrig/protocols/kvh_frame.hpp"

namespace kvh = fogrig::protocols::kvh;
namespace desc = fogrig::protocols::desc;
namespace dev = fogrig::devices;
using Bytes = std::vector<std::uint8_t>;

namespace {

std::shared_ptr<const dev::FrameFormat> kvh_format() { return dev::shipped_gyro("kvh-format-a"); }

void expect_same(const kvh::ParsedLine& a, const desc::ParsedCommand& b, const std::string& what) {
  ASSERT_EQ(a.index(), b.index()) << what;
  if (const auto* c = std::get_if<kvh::Command>(&a)) {
    const auto& d = std::get<desc::TextCommand>(b);
    EXPECT_EQ(c->kind == kvh::CommandKind::set, d.set) << what;
    EXPECT_EQ(c->name, d.name) << what;
    EXPECT_EQ(c->value, d.value) << what;
  } else {
    EXPECT_EQ(std::get<kvh::CommandError>(a).what, std::get<desc::CommandError>(b).what) << what;
  }
}

void expect_same(const kvh::Reply& a, const desc::Reply& b) {
  if (const auto* e = std::get_if<kvh::EchoReply>(&a)) {
    ASSERT_TRUE(std::holds_alternative<desc::Echo>(b));
    EXPECT_EQ(e->name, std::get<desc::Echo>(b).name);
    EXPECT_EQ(e->value, std::get<desc::Echo>(b).value);
  } else if (const auto* r = std::get_if<kvh::ErrorReply>(&a)) {
    ASSERT_TRUE(std::holds_alternative<desc::ErrorReply>(b));
    EXPECT_EQ(r->what, std::get<desc::ErrorReply>(b).what);
  } else {
    const auto& bit = std::get<kvh::BitReply>(a);
    ASSERT_TRUE(std::holds_alternative<desc::BinaryRecord>(b));
    const auto& rec = std::get<desc::BinaryRecord>(b);
    EXPECT_EQ(rec.name, "bit");
    EXPECT_EQ(rec.checksum_ok, bit.checksum_ok);
    EXPECT_TRUE(std::equal(bit.status.begin(), bit.status.end(), rec.bytes.begin() + 4));
  }
}

// Both device-side line parsers and both host-side reply parsers over the same bytes.
void compare_streams(const Bytes& bytes, std::size_t chunk, const std::string& what) {
  const desc::CommandCodec codec(kvh_format());
  kvh::CommandParser kc;
  desc::CommandLineParser dc(codec);
  std::vector<kvh::ParsedLine> la;
  std::vector<desc::ParsedCommand> lb;
  kvh::ReplyParser kr;
  desc::ReplyParser dr(kvh_format());
  std::vector<kvh::Reply> ra;
  std::vector<desc::Reply> rb;
  for (std::size_t pos = 0; pos < bytes.size(); pos += chunk) {
    const auto part = std::span(bytes).subspan(pos, std::min(chunk, bytes.size() - pos));
    kc.feed(part, [&](const kvh::ParsedLine& l) { la.push_back(l); });
    dc.feed(part, [&](const desc::ParsedCommand& l) { lb.push_back(l); });
    kr.feed(part, [&](const kvh::Reply& r) { ra.push_back(r); });
    dr.feed(part, [&](const desc::Reply& r) { rb.push_back(r); });
  }
  ASSERT_EQ(la.size(), lb.size()) << what;
  for (std::size_t i = 0; i < la.size(); ++i) expect_same(la[i], lb[i], what + " line " + std::to_string(i));
  ASSERT_EQ(ra.size(), rb.size()) << what;
  for (std::size_t i = 0; i < ra.size(); ++i) expect_same(ra[i], rb[i]);
  EXPECT_EQ(kr.frames_skipped(), dr.frames_skipped()) << what;
  EXPECT_EQ(kr.garbage_bytes(), dr.garbage_bytes()) << what;
}

Bytes text(const std::string& s) { return Bytes(s.begin(), s.end()); }

}  // namespace

TEST(DescribedCommandsKvh, HostLinesAreTodays) {
  const desc::CommandCodec c(kvh_format());
  EXPECT_EQ(c.set("config", "1"), kvh::encode(kvh::cmd_config(true)));
  EXPECT_EQ(c.set("config", "0"), kvh::encode(kvh::cmd_config(false)));
  for (const double hz : {1.0, 2.5, 100.0, 1000.0, 3600.0, 10000.0})
    EXPECT_EQ(c.set("dr", desc::CommandCodec::number(hz)), kvh::encode(kvh::cmd_data_rate(hz)));
  EXPECT_EQ(c.set("rotfmt", "rate"), kvh::encode(kvh::cmd_rotfmt(kvh::RotFmt::rate)));
  EXPECT_EQ(c.set("tempunits", "C"), kvh::encode(kvh::cmd_temp_units(kvh::TempUnits::C)));
  EXPECT_EQ(c.query("bit"), kvh::encode(kvh::cmd_query("bit")));
  EXPECT_EQ(c.echo("dr", "500"), kvh::encode_echo("dr", "500"));
  EXPECT_EQ(c.error("bad_value:dr"), kvh::encode_error("bad_value:dr"));
  // The configuration sequence of the driver (docs/drivers.md): config,1 dr rotfmt tempunits config,0.
  auto cfg = desc::FrameConfig::defaults(*kvh_format());
  cfg.rate_hz = 250.0;
  ASSERT_TRUE(cfg.set(*kvh_format(), "rotfmt", "rate"));
  const auto sets = c.configure_sets(cfg);
  const std::vector<std::pair<std::string, std::string>> want{
      {"config", "1"}, {"dr", "250"}, {"rotfmt", "rate"}, {"tempunits", "C_100"}, {"config", "0"}};
  EXPECT_EQ(sets, want);
}

TEST(DescribedCommandsKvh, BitReplyIsTodays) {
  const desc::CommandCodec c(kvh_format());
  const kvh::BitStatus good{0x7F, 0x7F, 0x7F, 0x7F, 0x7F, 0x7F};
  const auto want = kvh::encode_bit_reply(good);
  EXPECT_EQ(c.binary_reply("bit", good), Bytes(want.begin(), want.end()));
  EXPECT_EQ(c.binary_reply("bit", good), (Bytes{0xFE, 0x81, 0x00, 0xAA, 0x7F, 0x7F, 0x7F, 0x7F, 0x7F, 0x7F, 0x23}));
  EXPECT_EQ(c.binary_payload_size("bit"), 6u);
  EXPECT_TRUE(c.binary_reply("bit", std::vector<std::uint8_t>{1, 2}).empty());
}

TEST(DescribedCommandsKvh, DeviceVerdictOnEveryLineIsTodays) {
  const desc::CommandCodec c(kvh_format());
  const std::vector<std::string> lines{
      "=config,1", "=config,0", "=config,2", "?config", "=dr,1000", "=dr,0.5", "=dr,10001",
      "=dr,1e3", "=dr,abc", "=dr,", "=dr", "?dr", "?dr,5", "=rotfmt,delta", "=rotfmt,Rate",
      "?rotfmt", "=tempunits,C_100", "=tempunits,F", "?tempunits", "?bit", "=bit,1", "?foo",
      "=foo,1", "=", "?", "x", "", "=,1", "?a b", "=dr,1000\x01", std::string(64, '?'),
      std::string(65, '?'), "==dr,1", "?=dr", "=dr,nan", "=dr,inf", "=dr,5000 ", " =dr,5"};
  for (const auto& l : lines) expect_same(kvh::parse_command_line(l), c.parse_line(l), "'" + l + "'");
  std::mt19937 rng(23);
  const std::string alphabet = "=?,drotfmpaugcbi01259.eC_ \x7F";
  for (int i = 0; i < 5000; ++i) {
    std::string l;
    const auto n = rng() % 20;
    for (std::size_t k = 0; k < n; ++k) l += alphabet[rng() % alphabet.size()];
    expect_same(kvh::parse_command_line(l), c.parse_line(l), "'" + l + "'");
    if (HasFailure()) return;
  }
}

TEST(DescribedCommandsKvh, FuzzCorpusStreamsGiveIdenticalResults) {
  const std::filesystem::path dir = std::string(FOGRIG_SOURCE_DIR) + "/protocols/fuzz/corpus/kvh_command_parser";
  std::size_t files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    std::ifstream in(e.path(), std::ios::binary);
    const Bytes data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ++files;
    for (const std::size_t chunk : {std::size_t{1}, std::size_t{5}, data.size() + 1})
      compare_streams(data, chunk, e.path().filename().string());
  }
  EXPECT_GE(files, 3u);
}

TEST(DescribedCommandsKvh, ReplyStreamsWithFramesAndBitRecordsGiveIdenticalResults) {
  std::mt19937 rng(29);
  for (int trial = 0; trial < 300; ++trial) {
    Bytes b;
    const int parts = 1 + static_cast<int>(rng() % 12);
    for (int k = 0; k < parts; ++k) {
      switch (rng() % 7) {
        case 0: { auto f = kvh::encode(kvh::Frame{}); b.insert(b.end(), f.begin(), f.end()); break; }
        case 1: { auto s = kvh::encode_echo("dr", "1000"); b.insert(b.end(), s.begin(), s.end()); break; }
        case 2: { auto s = kvh::encode_error("syntax"); b.insert(b.end(), s.begin(), s.end()); break; }
        case 3: { auto r = kvh::encode_bit_reply({0x7F, 1, 2, 3, 4, 5}); b.insert(b.end(), r.begin(), r.end()); break; }
        case 4: { auto s = text("=dr,100\r\n?bit\r\n"); b.insert(b.end(), s.begin(), s.end()); break; }
        case 5: for (int j = 0; j < 5; ++j) b.push_back(static_cast<std::uint8_t>(rng())); break;
        default: { auto s = text("no comma here\r\n\n"); b.insert(b.end(), s.begin(), s.end()); }
      }
    }
    if (!b.empty() && rng() % 2) b[rng() % b.size()] ^= static_cast<std::uint8_t>(1u << (rng() % 8));
    compare_streams(b, 1 + rng() % 40, "trial " + std::to_string(trial));
    if (HasFailure()) return;
  }
  Bytes noise(20000);
  for (auto& x : noise) x = static_cast<std::uint8_t>(rng());
  compare_streams(noise, 333, "noise");
}

TEST(DescribedCommandsKvh, FeedUntilHandsTheRestToTheFrameParser) {
  desc::ReplyParser rp(kvh_format());
  auto bytes = text(kvh::encode_echo("config", "0"));
  const auto frame = kvh::encode(kvh::Frame{});
  bytes.insert(bytes.end(), frame.begin(), frame.end());
  std::vector<std::uint8_t> rest;
  EXPECT_TRUE(rp.feed_until(
      bytes, [](const desc::Reply& r) { return std::holds_alternative<desc::Echo>(r); }, rest));
  EXPECT_EQ(rest, Bytes(frame.begin(), frame.end()));
}

TEST(DescribedCommands, AnotherCommandShape) {
  // imu-3ch: "SET rate 200\n" answered by "OK rate 200\n"; "GET output"; "ERR ...".
  const auto f = dev::shipped_gyro("imu-3ch");
  const desc::CommandCodec c(f);
  EXPECT_EQ(c.set("rate", "200"), "SET rate 200\n");
  EXPECT_EQ(c.query("output"), "GET output\n");
  auto cfg = desc::FrameConfig::defaults(*f);
  ASSERT_TRUE(cfg.set(*f, "output", "deg"));
  EXPECT_EQ(c.configure_sets(cfg), (std::vector<std::pair<std::string, std::string>>{
                                       {"stream", "off"}, {"rate", "200"}, {"output", "deg"}, {"stream", "on"}}));
  auto line = [&](const std::string& l) { return c.parse_line(l); };
  EXPECT_EQ(std::get<desc::TextCommand>(line("SET rate 500")), (desc::TextCommand{true, "rate", "500"}));
  EXPECT_EQ(std::get<desc::CommandError>(line("SET rate 5000")).what, "bad_value:rate");
  EXPECT_EQ(std::get<desc::CommandError>(line("SET output mrad")).what, "bad_value:output");
  EXPECT_EQ(std::get<desc::CommandError>(line("SET stream maybe")).what, "bad_value:stream");
  EXPECT_EQ(std::get<desc::TextCommand>(line("GET output")), (desc::TextCommand{false, "output", ""}));
  EXPECT_EQ(std::get<desc::CommandError>(line("GET output now")).what, "syntax");
  EXPECT_EQ(std::get<desc::CommandError>(line("SET gain 2")).what, "unknown_command:gain");
  EXPECT_EQ(std::get<desc::CommandError>(line("set rate 5")).what, "syntax");
  EXPECT_EQ(c.echo("rate", "200"), "OK rate 200\n");
  EXPECT_EQ(c.error("syntax"), "ERR syntax\n");
  desc::ReplyParser rp(f);
  std::vector<desc::Reply> got;
  // A stray frame, an echo, an error.
  desc::FrameEncoder enc(f);
  auto b = enc.encode(desc::FrameValues{});
  const auto s = text("OK rate 200\nERR bad_value:rate\n");
  b.insert(b.end(), s.begin(), s.end());
  rp.feed(b, [&](const desc::Reply& r) { got.push_back(r); });
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(std::get<desc::Echo>(got[0]), (desc::Echo{"rate", "200"}));
  EXPECT_EQ(std::get<desc::ErrorReply>(got[1]).what, "bad_value:rate");
  EXPECT_EQ(rp.frames_skipped(), 1u);
  // A format without commands has no codec.
  EXPECT_THROW(desc::CommandCodec(dev::shipped_gyro("fog-le16")), std::invalid_argument);
}

// Every vector of kvh_commands_test.cpp, through both codecs: the host's lines, the device's
// verdict on each line of those tests, the line splitter's stream, and each reply stream (in the
// chunkings that test uses), with feed_until's hand-back.
TEST(DescribedCommandsKvh, EveryVectorOfTheKvhCommandTestsGivesTheSameResult) {
  const desc::CommandCodec c(kvh_format());
  EXPECT_EQ(c.set("dr", desc::CommandCodec::number(2.5)), "=dr,2.5\r\n");
  EXPECT_EQ(c.set("tempunits", "C_100"), kvh::encode(kvh::cmd_temp_units(kvh::TempUnits::C_100)));
  EXPECT_EQ(c.query("dr"), kvh::encode(kvh::cmd_query("dr")));
  EXPECT_EQ(c.echo("dr", "1000"), kvh::encode_echo("dr", "1000"));
  EXPECT_EQ(c.error("unknown_command:foo"), kvh::encode_error("unknown_command:foo"));
  const std::vector<std::string> lines{
      "=dr,500", "?tempunits", "=config,0", "=config,1", "=rotfmt,delta", "=rotfmt,rate",
      "=tempunits,C", "=tempunits,C_100", "?bit", "?dr", "?rotfmt", "?config", "=dr,1", "=dr,10000",
      "=foo,1", "?foo", "=dr,abc", "=dr,0", "=dr,10001", "=dr,nan", "=config,2", "=rotfmt,Rate",
      "=tempunits,F", "=bit,1", "dr,5", "=dr", "?dr,5", "=", "=" + std::string(65, 'x')};
  for (const auto& l : lines) expect_same(kvh::parse_command_line(l), c.parse_line(l), "'" + l + "'");

  // The line splitter's stream, byte by byte and whole.
  const std::string splitter =
      "=config,1\r\n?dr\n\r\n=rotfmt,bogus\r\n" + std::string(100, 'a') + "\r\n=dr,250\r\n";
  compare_streams(text(splitter), 1, "splitter");
  compare_streams(text(splitter), splitter.size(), "splitter whole");

  // Echoes, an error and a BIT record with a failed bit, in the chunkings of that test.
  auto replies = text("config,1\r\ndr,1000\r\nERROR,bad_value:dr\r\n");
  const auto bit = kvh::encode_bit_reply({0x7F, 0x7F, 0x7F, 0x7F, 0x7F, 0x3F});
  replies.insert(replies.end(), bit.begin(), bit.end());
  const auto tail = text("rotfmt,rate\r\n");
  replies.insert(replies.end(), tail.begin(), tail.end());
  for (const std::size_t chunk : {replies.size(), std::size_t{1}, std::size_t{3}, std::size_t{7}})
    compare_streams(replies, chunk, "replies, chunk " + std::to_string(chunk));

  // Frames still streaming before the echo.
  Bytes streaming;
  for (int i = 0; i < 3; ++i) {
    kvh::Frame f;
    f.sequence = static_cast<std::uint8_t>(i);
    f.z = 1e-4f;
    const auto fb = kvh::encode(f);
    streaming.insert(streaming.end(), fb.begin(), fb.end());
  }
  const auto echo = text("config,1\r\n");
  streaming.insert(streaming.end(), echo.begin(), echo.end());
  compare_streams(streaming, streaming.size(), "frames before the echo");

  // A BIT record whose checksum fails.
  auto bad_bit = kvh::encode_bit_reply({0x7F, 0x7F, 0x7F, 0x7F, 0x7F, 0x7F});
  bad_bit[10] ^= 1;
  compare_streams(Bytes(bad_bit.begin(), bad_bit.end()), bad_bit.size(), "bad BIT checksum");

  // feed_until: the frames after "config,0" are handed back, the same bytes from both.
  auto resume = text("dr,1000\r\nconfig,0\r\n");
  kvh::Frame f;
  f.sequence = 7;
  const auto fb = kvh::encode(f);
  resume.insert(resume.end(), fb.begin(), fb.end());
  resume.push_back(0xFE);
  kvh::ReplyParser kp;
  desc::ReplyParser dp(kvh_format());
  std::vector<kvh::Reply> ka;
  std::vector<desc::Reply> da;
  Bytes krest, drest;
  const bool kstop = kp.feed_until(
      resume,
      [&](const kvh::Reply& r) {
        ka.push_back(r);
        const auto* e = std::get_if<kvh::EchoReply>(&r);
        return e && e->name == "config";
      },
      krest);
  const bool dstop = dp.feed_until(
      resume,
      [&](const desc::Reply& r) {
        da.push_back(r);
        const auto* e = std::get_if<desc::Echo>(&r);
        return e && e->name == "config";
      },
      drest);
  EXPECT_TRUE(kstop);
  EXPECT_EQ(kstop, dstop);
  ASSERT_EQ(ka.size(), da.size());
  for (std::size_t i = 0; i < ka.size(); ++i) expect_same(ka[i], da[i]);
  EXPECT_EQ(krest, drest);
}
