#include "fogrig/protocols/kvh_commands.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace kvh = fogrig::protocols::kvh;

namespace {

std::vector<std::uint8_t> bytes_of(const std::string& s) { return {s.begin(), s.end()}; }

std::vector<kvh::Reply> replies(const std::vector<std::uint8_t>& b, std::size_t chunk = 0) {
  kvh::ReplyParser p;
  std::vector<kvh::Reply> out;
  auto sink = [&out](const kvh::Reply& r) { out.push_back(r); };
  if (chunk == 0) {
    p.feed(b, sink);
  } else {
    for (std::size_t i = 0; i < b.size(); i += chunk)
      p.feed(std::span(b).subspan(i, std::min(chunk, b.size() - i)), sink);
  }
  return out;
}

}  // namespace

TEST(KvhCommands, EncodesTheCommandSet) {
  EXPECT_EQ(kvh::encode(kvh::cmd_config(true)), "=config,1\r\n");
  EXPECT_EQ(kvh::encode(kvh::cmd_config(false)), "=config,0\r\n");
  EXPECT_EQ(kvh::encode(kvh::cmd_data_rate(1000)), "=dr,1000\r\n");
  EXPECT_EQ(kvh::encode(kvh::cmd_data_rate(2.5)), "=dr,2.5\r\n");
  EXPECT_EQ(kvh::encode(kvh::cmd_rotfmt(kvh::RotFmt::rate)), "=rotfmt,rate\r\n");
  EXPECT_EQ(kvh::encode(kvh::cmd_temp_units(kvh::TempUnits::C_100)), "=tempunits,C_100\r\n");
  EXPECT_EQ(kvh::encode(kvh::cmd_query("dr")), "?dr\r\n");
  EXPECT_EQ(kvh::encode(kvh::cmd_query("bit")), "?bit\r\n");
}

TEST(KvhCommands, DeviceParsesValidLines) {
  const auto dr = kvh::parse_command_line("=dr,500");
  ASSERT_TRUE(std::holds_alternative<kvh::Command>(dr));
  EXPECT_EQ(std::get<kvh::Command>(dr), (kvh::Command{kvh::CommandKind::set, "dr", "500"}));
  const auto q = kvh::parse_command_line("?tempunits");
  ASSERT_TRUE(std::holds_alternative<kvh::Command>(q));
  EXPECT_EQ(std::get<kvh::Command>(q).kind, kvh::CommandKind::query);
  for (const char* ok : {"=config,0", "=config,1", "=rotfmt,delta", "=rotfmt,rate", "=tempunits,C",
                         "=tempunits,C_100", "?bit", "?dr", "?rotfmt", "?config", "=dr,1", "=dr,10000"})
    EXPECT_TRUE(std::holds_alternative<kvh::Command>(kvh::parse_command_line(ok))) << ok;
}

TEST(KvhCommands, DeviceRefusesBadLinesWithTheReason) {
  const auto what = [](const char* line) {
    const auto r = kvh::parse_command_line(line);
    return std::holds_alternative<kvh::CommandError>(r) ? std::get<kvh::CommandError>(r).what : "(accepted)";
  };
  EXPECT_EQ(what("=foo,1"), "unknown_command:foo");
  EXPECT_EQ(what("?foo"), "unknown_command:foo");
  EXPECT_EQ(what("=dr,abc"), "bad_value:dr");
  EXPECT_EQ(what("=dr,0"), "bad_value:dr");
  EXPECT_EQ(what("=dr,10001"), "bad_value:dr");
  EXPECT_EQ(what("=dr,nan"), "bad_value:dr");
  EXPECT_EQ(what("=config,2"), "bad_value:config");
  EXPECT_EQ(what("=rotfmt,Rate"), "bad_value:rotfmt");
  EXPECT_EQ(what("=tempunits,F"), "bad_value:tempunits");
  EXPECT_EQ(what("=bit,1"), "read_only:bit");
  EXPECT_EQ(what("dr,5"), "syntax");
  EXPECT_EQ(what("=dr"), "syntax");
  EXPECT_EQ(what("?dr,5"), "syntax");
  EXPECT_EQ(what("="), "syntax");
  EXPECT_EQ(what(std::string(65, 'x').insert(0, "=").c_str()), "line_too_long");
}

TEST(KvhCommands, LineSplitterHandlesCrLfAndChunks) {
  kvh::CommandParser p;
  std::vector<kvh::ParsedLine> got;
  const std::string text = "=config,1\r\n?dr\n\r\n=rotfmt,bogus\r\n" + std::string(100, 'a') + "\r\n=dr,250\r\n";
  for (const char c : text) {
    if (auto r = p.push(static_cast<std::uint8_t>(c))) got.push_back(*r);
  }
  ASSERT_EQ(got.size(), 5u);
  EXPECT_EQ(std::get<kvh::Command>(got[0]).name, "config");
  EXPECT_EQ(std::get<kvh::Command>(got[1]).name, "dr");
  EXPECT_EQ(std::get<kvh::CommandError>(got[2]).what, "bad_value:rotfmt");
  EXPECT_EQ(std::get<kvh::CommandError>(got[3]).what, "line_too_long");
  EXPECT_EQ(std::get<kvh::Command>(got[4]).value, "250");
}

TEST(KvhCommands, EchoAndErrorLines) {
  EXPECT_EQ(kvh::encode_echo("dr", "1000"), "dr,1000\r\n");
  EXPECT_EQ(kvh::encode_error("unknown_command:foo"), "ERROR,unknown_command:foo\r\n");
}

TEST(KvhCommands, BitReplyAllGoodMatchesTheSpec) {
  // docs/protocols.md: all good = FE 81 00 AA 7F 7F 7F 7F 7F 7F 23
  const kvh::BitReplyBytes expected{0xFE, 0x81, 0x00, 0xAA, 0x7F, 0x7F, 0x7F, 0x7F, 0x7F, 0x7F, 0x23};
  EXPECT_EQ(kvh::encode_bit_reply({0x7F, 0x7F, 0x7F, 0x7F, 0x7F, 0x7F}), expected);
  EXPECT_TRUE(kvh::bit_all_good({0x7F, 0x7F, 0x7F, 0x7F, 0x7F, 0x7F}));
  EXPECT_FALSE(kvh::bit_all_good({0x7F, 0x7F, 0x7E, 0x7F, 0x7F, 0x7F}));
  // The checksum covers the header too.
  const auto b = kvh::encode_bit_reply({0, 0, 0, 0, 0, 0});
  EXPECT_EQ(b[10], (0xFE + 0x81 + 0x00 + 0xAA) & 0xFF);
}

TEST(KvhCommands, ReplyParserReadsEchoesErrorsAndBit) {
  auto b = bytes_of("config,1\r\ndr,1000\r\nERROR,bad_value:dr\r\n");
  const auto bit = kvh::encode_bit_reply({0x7F, 0x7F, 0x7F, 0x7F, 0x7F, 0x3F});
  b.insert(b.end(), bit.begin(), bit.end());
  const auto tail = bytes_of("rotfmt,rate\r\n");
  b.insert(b.end(), tail.begin(), tail.end());
  for (std::size_t chunk : {0u, 1u, 3u, 7u}) {
    const auto r = replies(b, chunk);
    ASSERT_EQ(r.size(), 5u) << "chunk " << chunk;
    EXPECT_EQ(std::get<kvh::EchoReply>(r[0]), (kvh::EchoReply{"config", "1"}));
    EXPECT_EQ(std::get<kvh::EchoReply>(r[1]), (kvh::EchoReply{"dr", "1000"}));
    EXPECT_EQ(std::get<kvh::ErrorReply>(r[2]).what, "bad_value:dr");
    const auto& br = std::get<kvh::BitReply>(r[3]);
    EXPECT_TRUE(br.checksum_ok);
    EXPECT_EQ(br.status[5], 0x3F);
    EXPECT_EQ(std::get<kvh::EchoReply>(r[4]), (kvh::EchoReply{"rotfmt", "rate"}));
  }
}

TEST(KvhCommands, ReplyParserSkipsDataFramesStillStreaming) {
  // After "=config,1" a device may still send frames before its echo; they are skipped.
  std::vector<std::uint8_t> b;
  for (int i = 0; i < 3; ++i) {
    kvh::Frame f;
    f.sequence = static_cast<std::uint8_t>(i);
    f.z = 1e-4f;
    const auto fb = kvh::encode(f);
    b.insert(b.end(), fb.begin(), fb.end());
  }
  const auto echo = bytes_of("config,1\r\n");
  b.insert(b.end(), echo.begin(), echo.end());
  kvh::ReplyParser p;
  std::vector<kvh::Reply> out;
  p.feed(b, [&](const kvh::Reply& r) { out.push_back(r); });
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(std::get<kvh::EchoReply>(out[0]).name, "config");
  EXPECT_EQ(p.frames_skipped(), 3u);
}

TEST(KvhCommands, ReplyParserDetectsBadBitChecksum) {
  auto bit = kvh::encode_bit_reply({0x7F, 0x7F, 0x7F, 0x7F, 0x7F, 0x7F});
  bit[10] ^= 1;
  const auto r = replies({bit.begin(), bit.end()});
  ASSERT_EQ(r.size(), 1u);
  EXPECT_FALSE(std::get<kvh::BitReply>(r[0]).checksum_ok);
}

TEST(KvhCommands, ReplyParserFeedUntilHandsBackTheStreamAfterTheEcho) {
  // "=config,0" resumes streaming: the frames after its echo, in the same chunk, are not replies.
  auto b = bytes_of("dr,1000\r\nconfig,0\r\n");
  kvh::Frame f;
  f.sequence = 7;
  const auto fb = kvh::encode(f);
  b.insert(b.end(), fb.begin(), fb.end());
  b.push_back(0xFE);  // the start of the next frame
  kvh::ReplyParser p;
  std::vector<kvh::Reply> seen;
  std::vector<std::uint8_t> rest;
  const bool stopped = p.feed_until(
      b,
      [&](const kvh::Reply& r) {
        seen.push_back(r);
        const auto* e = std::get_if<kvh::EchoReply>(&r);
        return e && e->name == "config";
      },
      rest);
  EXPECT_TRUE(stopped);
  ASSERT_EQ(seen.size(), 2u);
  EXPECT_EQ(std::get<kvh::EchoReply>(seen[1]), (kvh::EchoReply{"config", "0"}));
  ASSERT_EQ(rest.size(), fb.size() + 1);
  EXPECT_TRUE(std::equal(fb.begin(), fb.end(), rest.begin()));
  EXPECT_EQ(p.frames_skipped(), 0u);

  // Without a stop, everything is consumed as feed() does, and a split line waits.
  kvh::ReplyParser q;
  rest.clear();
  EXPECT_FALSE(q.feed_until(bytes_of("dr,10"), [](const kvh::Reply&) { return true; }, rest));
  EXPECT_TRUE(q.feed_until(bytes_of("00\r\n"), [](const kvh::Reply&) { return true; }, rest));
  EXPECT_TRUE(rest.empty());
}
