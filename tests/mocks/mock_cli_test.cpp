// fogrig-mock as a user starts it: the READY line, clean stops that remove the links, option and
// configuration errors, the control language's answers, and the truth log without a FOG.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <regex>
#include <sstream>

#include "mock_client.hpp"

namespace {

using namespace fogrig::test;
namespace tt = fogrig::protocols::turntable;

bool is_symlink_to_pts(const std::string& path) {
  struct stat st {};
  if (lstat(path.c_str(), &st) != 0 || !S_ISLNK(st.st_mode)) return false;
  char target[256];
  const ssize_t n = readlink(path.c_str(), target, sizeof target - 1);
  return n > 0 && std::string(target, static_cast<std::size_t>(n)).rfind("/dev/pts/", 0) == 0;
}
bool exists(const std::string& path) {
  struct stat st {};
  return lstat(path.c_str(), &st) == 0;
}

TEST(MockCli, ReadyLineNamesTheLinksAndSigtermRemovesThem) {
  TempDir dir;
  MockProcess mock(
      {"--tcp", "127.0.0.1:0", "--rtu-pty", dir.file("rtu"), "--fog-pty", dir.file("fog")}, dir);
  ASSERT_TRUE(mock.ready()) << mock.log();
  const std::regex ready("^READY tcp=127\\.0\\.0\\.1:[0-9]+ rtu=" + dir.file("rtu") +
                         " fog=" + dir.file("fog") + "$");
  EXPECT_TRUE(std::regex_match(mock.ready_line(), ready)) << mock.ready_line();
  EXPECT_GT(mock.port(), 0);
  EXPECT_TRUE(is_symlink_to_pts(dir.file("rtu")));
  EXPECT_TRUE(is_symlink_to_pts(dir.file("fog")));
  EXPECT_EQ(mock.terminate(SIGTERM), 0);
  EXPECT_FALSE(exists(dir.file("rtu")));
  EXPECT_FALSE(exists(dir.file("fog")));
  EXPECT_NE(mock.log().find("STATS"), std::string::npos);           // the final counters, on stderr
  EXPECT_EQ(mock.child().stdout_text(), mock.ready_line() + "\n");  // exactly one stdout line
}

TEST(MockCli, OnlyTheLinksStartedAppearAndSigintStopsToo) {
  TempDir dir;
  MockProcess fog({"--fog-pty", dir.file("gyro")}, dir);
  ASSERT_TRUE(fog.ready()) << fog.log();
  EXPECT_EQ(fog.ready_line(), "READY fog=" + dir.file("gyro"));
  EXPECT_EQ(fog.terminate(SIGINT), 0);
  EXPECT_FALSE(exists(dir.file("gyro")));
  TempDir dir2;
  MockProcess tcp({"--tcp", "127.0.0.1:0"}, dir2);
  ASSERT_TRUE(tcp.ready());
  EXPECT_TRUE(std::regex_match(tcp.ready_line(), std::regex("^READY tcp=127\\.0\\.0\\.1:[0-9]+$")));
}

TEST(MockCli, ReplacesAStaleLinkButNothingElse) {
  TempDir dir;
  ASSERT_EQ(symlink("/dev/pts/nonexistent", dir.file("fog").c_str()), 0);  // left by a killed run
  MockProcess mock({"--fog-pty", dir.file("fog")}, dir);
  ASSERT_TRUE(mock.ready()) << mock.log();
  EXPECT_TRUE(is_symlink_to_pts(dir.file("fog")));
  write_file(dir.file("data.bin"), "keep me");
  const auto r =
      run({bin("fogrig-mock"), "--fog-pty", dir.file("data.bin")}, std::chrono::seconds(20));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("data.bin exists and is not a symlink"), std::string::npos) << r.err;
  EXPECT_EQ(read_file(dir.file("data.bin")), "keep me");
}

TEST(MockCli, BadOptionsAndConfigurationsExitWithTwo) {
  TempDir dir;
  auto r = run({bin("fogrig-mock"), "--tcp", "nowhere"}, std::chrono::seconds(20));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--tcp: expected HOST:PORT"), std::string::npos) << r.err;
  r = run({bin("fogrig-mock"), "--speed", "0"}, std::chrono::seconds(20));
  EXPECT_EQ(r.exit_code, 2);
  write_file(dir.file("bad.toml"), "[fog]\npreset = \"tactical\"\nnoise = 3\n");
  r = run({bin("fogrig-mock"), "--config", dir.file("bad.toml")}, std::chrono::seconds(20));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(dir.file("bad.toml") + ":3:1: fog.noise: unknown key"), std::string::npos)
      << r.err;
  // Issue 14: numbers are checked (NaN passed CLI11's range check), the configuration is a
  // regular file of bounded size (a FIFO hung the start, /dev/zero filled the memory).
  for (const std::vector<std::string>& bad :
       {std::vector<std::string>{"--speed", "nan"}, {"--speed", "1e400"}, {"--idle-timeout", "nan"},
        {"--idle-timeout", "-1"}}) {
    r = run({bin("fogrig-mock"), bad[0], bad[1]}, std::chrono::seconds(20));
    EXPECT_EQ(r.exit_code, 2) << bad[0] << " " << bad[1];
    EXPECT_NE(r.err.find(bad[0]), std::string::npos) << r.err;
  }
  ASSERT_EQ(mkfifo(dir.file("fifo.toml").c_str(), 0600), 0);
  r = run({bin("fogrig-mock"), "--config", dir.file("fifo.toml")}, std::chrono::seconds(20));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(dir.file("fifo.toml") + ": not a regular file (a FIFO)"), std::string::npos)
      << r.err;
  r = run({bin("fogrig-mock"), "--config", "/dev/zero"}, std::chrono::seconds(20));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("/dev/zero: not a regular file (a character device)"), std::string::npos)
      << r.err;
  // A port someone already listens on: the link cannot open, exit 1.
  MockProcess first({"--tcp", "127.0.0.1:0"}, dir);
  ASSERT_TRUE(first.ready());
  const std::string taken = "127.0.0.1:" + std::to_string(first.port());
  r = run({bin("fogrig-mock"), "--tcp", taken}, std::chrono::seconds(20));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("cannot listen on " + taken), std::string::npos) << r.err;
}

TEST(MockCli, ControlAnswersEveryLine) {
  TempDir dir;
  MockProcess mock({"--tcp", "127.0.0.1:0"}, dir);
  ASSERT_TRUE(mock.ready());
  EXPECT_EQ(mock.control("fault warp"), "ERROR unknown fault: warp");
  EXPECT_EQ(mock.control("fault fog_ber 0.1"), "ERROR fog_ber: no FOG link (start with --fog-pty)");
  EXPECT_EQ(mock.control("fault rtu_disconnect 100"),
            "ERROR rtu_disconnect: no RTU link (start with --rtu-pty)");
  EXPECT_EQ(mock.control("fault guard"), "OK fault guard");
  EXPECT_EQ(mock.control("help").rfind("OK help drive overspeed estop", 0), 0u);
  const auto st = mock.stats();
  EXPECT_EQ(st.count("mb_requests"), 1u);
  EXPECT_EQ(st.count("fog_link_bytes"), 0u);  // no FOG, no FOG counters
  auto c = MbClient::tcp(mock.host(), mock.port());
  EXPECT_TRUE(c.system().has(tt::sys_status::GUARD_OPEN));
}

TEST(MockCli, TruthLogRecordsTheTableWithoutAFog) {
  TempDir dir;
  write_file(dir.file("bench.toml"), "speed = 10\n[table]\nupdate_hz = 100\n");
  MockProcess mock({"--tcp", "127.0.0.1:0", "--config", dir.file("bench.toml"), "--truth",
                    dir.file("truth.csv")},
                   dir);
  ASSERT_TRUE(mock.ready()) << mock.log();
  auto c = MbClient::tcp(mock.host(), mock.port());
  c.remote_enable(2);
  c.must_write(tt::rate_demand(2, -20.0, 100.0, tt::WordOrder::abcd));
  c.go(2);
  ASSERT_TRUE(c.wait_axis(
      2, [](const auto& x) { return x.has(tt::axis_status::AT_RATE); }, 10s));
  const double angle = c.axis(2).total_angle_deg();
  EXPECT_EQ(mock.terminate(), 0);
  std::ifstream in(dir.file("truth.csv"));
  std::string line, last;
  std::getline(in, line);
  EXPECT_EQ(line,
            "t_s,sample,seq,axis1_deg,axis1_dps,axis2_deg,axis2_dps,axis3_deg,axis3_dps,fog_input_"
            "dps,earth_dps");
  std::size_t rows = 0;
  while (std::getline(in, line)) {
    last = line;
    ++rows;
  }
  std::vector<std::string> col;
  std::istringstream row(last);
  for (std::string x; std::getline(row, x, ',');) col.push_back(x);
  ASSERT_EQ(col.size(), 11u);
  EXPECT_EQ(static_cast<long>(rows),
            std::lround(std::stod(col[0]) * 100.0));  // a row per 10 ms update
  EXPECT_TRUE(col[2].empty());                        // no FOG, no sequence
  EXPECT_NEAR(std::stod(col[6]), -20.0, 0.01);
  EXPECT_LE(std::stod(col[5]), angle + 1e-6);  // the log runs at least to the last read
}

}  // namespace
