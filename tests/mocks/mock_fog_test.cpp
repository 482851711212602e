// fogrig-mock's FOG, read over its pty with the protocols/ parser: frames and pacing, the ASCII
// command set, the IEEE Std 952 noise terms recovered from the Allan deviation, scale factor and
// bias recovered at constant table rates, parser counters equal to the injected faults, and the
// pty vanishing and coming back.
#include <gtest/gtest.h>

#include <poll.h>
#include <sys/stat.h>

#include <cmath>
#include <fstream>
#include <numeric>
#include <sstream>

#include "fogrig/filters/analysis/allan.hpp"
#include "mock_client.hpp"

namespace {

using namespace fogrig::test;
namespace kvh = fogrig::protocols::kvh;
namespace tt = fogrig::protocols::turntable;
namespace an = fogrig::filters::analysis;
using Clock = std::chrono::steady_clock;

constexpr double kEarthDps = 7.292115e-5 * 180.0 / 3.14159265358979323846;

struct Fog {
  Fog(const std::string& toml, std::vector<std::string> extra = {}) {
    write_file(dir.file("bench.toml"), toml);
    std::vector<std::string> args{"--fog-pty", dir.file("fog"), "--config", dir.file("bench.toml")};
    args.insert(args.end(), extra.begin(), extra.end());
    mock.emplace(args, dir);
  }
  TempDir dir;
  std::optional<MockProcess> mock;
};

double mean(const std::vector<double>& v) {
  return std::accumulate(v.begin(), v.end(), 0.0) / v.size();
}

// Drift of the stream against an ideal clock: a frame cannot arrive before its deadline, and it
// arrives right at it whenever nothing delays it, so the lower envelope of arrival - index *
// period is the schedule itself. Returns how far that envelope moved between the first and the
// last quarter of [from, to) [s]: ~0 for absolute deadlines, index * overhead for a scheduler
// that sleeps a period per frame. The reader's own delays only lift points, not the envelope.
double schedule_drift_s(const std::vector<kvh::GyroSample>& s, std::size_t from, std::size_t to,
                        double period_s) {
  const auto t0 = s[from].arrival;
  const auto lag = [&](std::size_t i) {
    return std::chrono::duration<double>(s[i].arrival - t0).count() -
           static_cast<double>(s[i].device_index - s[from].device_index) * period_s;
  };
  const std::size_t q = (to - from) / 4;
  double first = 1e9, last = 1e9;
  for (std::size_t i = from; i < from + q; ++i) first = std::min(first, lag(i));
  for (std::size_t i = to - q; i < to; ++i) last = std::min(last, lag(i));
  return last - first;
}

bool link_exists(const std::string& path) {
  struct stat st {};
  return lstat(path.c_str(), &st) == 0;
}

TEST(MockFog, StreamsDecodableFramesOnASteadySchedule) {
  Fog f("[fog]\npreset = \"ideal\"\ndata_rate_hz = 1000\nlatitude_deg = 30\n");
  ASSERT_TRUE(f.mock->ready()) << f.mock->log();
  EXPECT_EQ(f.mock->fog(), f.dir.file("fog"));
  FogReader r(f.mock->fog(), {kvh::RotFmt::delta, 1000.0, kvh::TempUnits::C_100});
  ASSERT_TRUE(r.open());
  ASSERT_TRUE(r.wait_samples(3100, 15s));
  const auto s = r.samples();
  const auto c = r.counters();
  EXPECT_EQ(c.crc_errors, 0u);
  EXPECT_EQ(c.seq_gaps, 0u);
  EXPECT_EQ(c.resync_bytes, 0u);
  // A static table: the FOG senses Earth's rate along the vertical, 15.041 sin(30) deg/h.
  EXPECT_NEAR(s[100].rate_dps, kEarthDps * 0.5, 1e-7);
  EXPECT_NEAR(s[100].temperature_c, 25.0, 0.01);
  EXPECT_TRUE(s[100].valid);
  // Paced on absolute deadlines: over 3 s the schedule moves by less than 50 ms (sleeping a
  // period per frame would add at least the 50 us timer slack a frame: 150 ms).
  EXPECT_NEAR(schedule_drift_s(s, 100, 3100, 1e-3), 0.0, 0.05);
}

TEST(MockFog, CommandSetEchoesAndConfigModeStopsTheStream) {
  Fog f("[fog]\npreset = \"ideal\"\ndata_rate_hz = 500\n");
  ASSERT_TRUE(f.mock->ready()) << f.mock->log();
  FogReader r(f.mock->fog(), {kvh::RotFmt::delta, 500.0, kvh::TempUnits::C_100});
  ASSERT_TRUE(r.wait_samples(10, 5s));
  r.send("=config,1\r\n");
  ASSERT_EQ(r.wait_reply("config", 5s), "1");
  const std::size_t n = r.sample_count();
  EXPECT_FALSE(r.wait_samples(n + 1, 300ms));  // no frames in configuration mode
  r.send("?dr\r\n");
  EXPECT_EQ(r.wait_reply("dr", 5s), "500");
  r.send("=dr,10000\r\n");  // 3.6 Mbit/s: more than 921600 baud carries
  EXPECT_EQ(r.wait_reply("ERROR", 5s), "bad_value:dr");
  r.send("=dr,fast\r\n=foo,1\r\n");
  EXPECT_EQ(r.wait_reply("ERROR", 5s), "bad_value:dr");
  EXPECT_EQ(r.wait_reply("ERROR", 5s), "unknown_command:foo");
  r.send("?bit\r\n");
  kvh::BitReply bit;
  ASSERT_TRUE(r.wait_bit(5s, &bit));
  EXPECT_TRUE(bit.checksum_ok);
  EXPECT_TRUE(kvh::bit_all_good(bit.status));
  r.send("=dr,200\r\n=rotfmt,rate\r\n=tempunits,C\r\n");
  EXPECT_EQ(r.wait_reply("dr", 5s), "200");
  EXPECT_EQ(r.wait_reply("rotfmt", 5s), "rate");
  EXPECT_EQ(r.wait_reply("tempunits", 5s), "C");
  r.set_config({kvh::RotFmt::rate, 200.0, kvh::TempUnits::C});
  r.clear_samples();
  r.send("=config,0\r\n");
  EXPECT_EQ(r.wait_reply("config", 5s), "0");
  ASSERT_TRUE(r.wait_samples(50, 5s));
  const auto s = r.samples();
  EXPECT_NEAR(s[10].rate_dps, kEarthDps * std::sin(45.0 * M_PI / 180.0), 1e-6);  // now in deg/s
  EXPECT_EQ(s[10].temperature_c, 25.0);                                          // whole degrees
  EXPECT_TRUE(s[0].suspect);                                                     // after set_config
  EXPECT_EQ(r.counters().seq_gaps, 0u);  // the sequence resumes where it stopped
}

// IEEE Std 952 read-off by weighted least squares on the Allan variance (docs/algorithms.md §9,
// "alternative"): sigma^2 = N^2/tau + (2 ln2/pi) B^2 + K^2 tau/3, weights ~ sqrt(clusters)/sigma^2.
struct Terms {
  double n_deg_per_sqrt_h, b_deg_per_h, k_deg_per_h_per_sqrt_h;
};
Terms fit_terms(const std::vector<an::AllanPoint>& pts) {
  double ata[3][3] = {}, atb[3] = {};
  for (const auto& p : pts) {
    const double y = p.adev * p.adev;
    const double w = std::sqrt(static_cast<double>(p.terms) / static_cast<double>(p.m)) / y;
    const double row[3] = {1.0 / p.tau_s, 2.0 * std::log(2.0) / M_PI, p.tau_s / 3.0};
    for (int i = 0; i < 3; ++i) {
      atb[i] += w * w * row[i] * y;
      for (int j = 0; j < 3; ++j) ata[i][j] += w * w * row[i] * row[j];
    }
  }
  // 3x3 solve (Cramer).
  const auto det = [](double m[3][3]) {
    return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
           m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
           m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
  };
  const double d = det(ata);
  double c[3];
  for (int k = 0; k < 3; ++k) {
    double m[3][3];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) m[i][j] = j == k ? atb[i] : ata[i][j];
    c[k] = det(m) / d;
  }
  return {std::sqrt(std::max(c[0], 0.0)) * 60.0, std::sqrt(std::max(c[1], 0.0)) * 3600.0,
          std::sqrt(std::max(c[2], 0.0)) * 3600.0 * 60.0};
}

TEST(MockFog, AllanDeviationRecoversTheConfiguredNBK) {
  // Terms chosen so each dominates a stretch of a 50000 s record at 10 Hz: N meets the B floor
  // near 1 s, B meets K near 25 s. Run in process over seeds 1-10 (the same model), this
  // read-off gave N -0.6 % +/- 0.1 %, B -2.3 % +/- 0.5 %, K +2.5 % +/- 2.2 % (worst +5.8 %).
  Fog f(R"(speed = 5000
[table]
update_hz = 10
[fog]
preset = "ideal"
data_rate_hz = 10
arw_deg_per_sqrt_h = 0.11
bias_instability_deg_per_h = 10.0
rrw_deg_per_h_per_sqrt_h = 200.0
flicker_tau_min_s = 0.1
flicker_tau_max_s = 1e5
output_buffer_s = 60  # the whole record: a slow reader on a loaded machine loses nothing
)",
        {"--seed", "11"});
  ASSERT_TRUE(f.mock->ready()) << f.mock->log();
  FogReader r(f.mock->fog(), {kvh::RotFmt::delta, 10.0, kvh::TempUnits::C_100});
  constexpr std::size_t kN = 500000;
  ASSERT_TRUE(r.wait_samples(kN, 90s)) << r.sample_count() << " samples\n" << f.mock->log();
  EXPECT_EQ(r.counters().missed, 0u) << f.mock->control("stats");
  const auto s = r.samples();
  std::vector<double> rate(kN);
  for (std::size_t i = 0; i < kN; ++i) rate[i] = s[i].rate_dps;
  std::vector<std::size_t> ms;
  for (std::size_t m = 1; m <= kN / 80; m *= 2) ms.push_back(m);  // tau up to T/8
  const auto pts = an::overlapping_adev(rate, 10.0, ms);
  const Terms t = fit_terms(pts);
  EXPECT_NEAR(t.n_deg_per_sqrt_h / 0.11, 1.0, 0.10);
  EXPECT_NEAR(t.b_deg_per_h / 10.0, 1.0, 0.10);
  EXPECT_NEAR(t.k_deg_per_h_per_sqrt_h / 200.0, 1.0, 0.10);
  RecordProperty("N", std::to_string(t.n_deg_per_sqrt_h));
  RecordProperty("B", std::to_string(t.b_deg_per_h));
  RecordProperty("K", std::to_string(t.k_deg_per_h_per_sqrt_h));
  std::printf(
      "recovered N %.4f deg/sqrt(h) (0.11), B %.3f deg/h (10), K %.2f deg/h/sqrt(h) (200)\n",
      t.n_deg_per_sqrt_h, t.b_deg_per_h, t.k_deg_per_h_per_sqrt_h);
}

TEST(MockFog, MeanAtConstantTableRatesRecoversScaleFactorAndBias) {
  TempDir dir;
  write_file(dir.file("bench.toml"), R"(speed = 20
[fog]
preset = "ideal"
data_rate_hz = 100
latitude_deg = 45
scale_factor_ppm = 500
scale_factor_asymmetry_ppm = 100
bias_deg_per_h = 36
arw_deg_per_sqrt_h = 0.01
)");
  MockProcess mock(
      {"--tcp", "127.0.0.1:0", "--fog-pty", dir.file("fog"), "--config", dir.file("bench.toml")},
      dir);
  ASSERT_TRUE(mock.ready()) << mock.log();
  FogReader r(mock.fog(), {kvh::RotFmt::delta, 100.0, kvh::TempUnits::C_100});
  ASSERT_TRUE(r.wait_samples(10, 5s));
  auto c = MbClient::tcp(mock.host(), mock.port());
  c.remote_enable(1);
  const auto plateau = [&](double rate) {
    c.must_write(tt::rate_demand(1, rate, 200.0, tt::WordOrder::abcd));
    c.go(1);
    EXPECT_TRUE(c.wait_axis(
        1, [](const auto& x) { return x.has(tt::axis_status::AT_RATE); }, 10s));
    // Frames reach the reader a little after the table state they sense: through the mock's
    // queue and the pty, up to seconds of simulated time here on a loaded machine. So count by
    // what the mock had sent when the table was seen at rate (the reader's sample i is the
    // mock's frame i: nothing is lost here), plus 1 s of margin.
    const auto sent = mock.stats();
    if (!sent.count("fog_sent_frames")) {
      ADD_FAILURE() << "no stats from the mock";
      return 0.0;
    }
    const std::size_t from = static_cast<std::size_t>(sent.at("fog_sent_frames")) + 100;
    if (!r.wait_samples(from + 2000, 20s)) {  // 20 s at the rate
      ADD_FAILURE() << "the FOG stream stopped";
      return 0.0;
    }
    const auto s = r.samples();
    std::vector<double> v;
    for (std::size_t i = from; i < from + 2000; ++i) v.push_back(s[i].rate_dps);
    return mean(v);
  };
  const double up = plateau(50.0);
  const double down = plateau(-50.0);
  const double zero = plateau(0.0);
  const double earth = kEarthDps * std::sin(45.0 * M_PI / 180.0);
  // Input = table rate + Earth's rate along the vertical input axis; SF = 1 + (500 +/- 50) ppm.
  const double sf_pos = (up - zero) / 50.0;
  const double sf_neg = (zero - down) / 50.0;
  EXPECT_NEAR((sf_pos - 1.0) * 1e6, 550.0, 10.0);
  EXPECT_NEAR((sf_neg - 1.0) * 1e6, 450.0, 10.0);
  const double bias_dph = (zero - sf_pos * earth) * 3600.0;
  EXPECT_NEAR(bias_dph, 36.0, 0.5);
  std::printf("recovered SF+ %.1f ppm (550), SF- %.1f ppm (450), bias %.3f deg/h (36)\n",
              (sf_pos - 1) * 1e6, (sf_neg - 1) * 1e6, bias_dph);
}

TEST(MockFog, ParserCountersMatchWhatWasInjected) {
  Fog f("[fog]\npreset = \"ideal\"\ndata_rate_hz = 1000\n");
  ASSERT_TRUE(f.mock->ready()) << f.mock->log();
  FogReader r(f.mock->fog());
  ASSERT_TRUE(r.wait_samples(200, 5s));
  EXPECT_EQ(f.mock->control("fault fog_ber 2e-4"), "OK fault fog_ber 2e-4");
  EXPECT_EQ(f.mock->control("fault fog_drop_byte_rate 0.01"), "OK fault fog_drop_byte_rate 0.01");
  EXPECT_EQ(f.mock->control("fault fog_invalid_rate 0.01"), "OK fault fog_invalid_rate 0.01");
  EXPECT_EQ(f.mock->control("fault fog_seq_jump_rate 0.002"), "OK fault fog_seq_jump_rate 0.002");
  ASSERT_TRUE(r.wait_samples(3000, 10s));
  EXPECT_EQ(f.mock->control("clear all"), "OK clear all");
  EXPECT_EQ(f.mock->control("fault fog_invalid 3"), "OK fault fog_invalid 3");
  EXPECT_EQ(f.mock->control("fault fog_seq_jump 5"), "OK fault fog_seq_jump 5");
  EXPECT_EQ(f.mock->control("fault fog_drop_bytes 4"), "OK fault fog_drop_bytes 4");
  ASSERT_TRUE(r.wait_samples(3500, 10s));
  // Stop the output, then read exactly what the device says it put on the wire.
  EXPECT_EQ(f.mock->control("fault fog_stall 600000"), "OK fault fog_stall 600000");
  const auto st = f.mock->stats();
  ASSERT_TRUE(r.wait_bytes(static_cast<std::uint64_t>(st.at("fog_link_bytes")), 10s));
  const auto c = r.counters();
  EXPECT_GT(st.at("fog_link_crc"), 10);
  EXPECT_GT(st.at("fog_seq_jumps"), 1);
  EXPECT_EQ(c.bytes, st.at("fog_link_bytes"));
  EXPECT_EQ(c.frames, st.at("fog_link_good"));
  EXPECT_EQ(c.crc_errors, st.at("fog_link_crc"));
  EXPECT_EQ(c.invalid, st.at("fog_link_invalid"));
  EXPECT_EQ(c.seq_gaps, st.at("fog_link_seq_gaps"));
  EXPECT_EQ(c.missed, st.at("fog_link_missed"));
  EXPECT_EQ(c.resync_bytes, st.at("fog_link_damaged_bytes"));
}

TEST(MockFog, PtyVanishesAndComesBack) {
  Fog f("[fog]\npreset = \"ideal\"\ndata_rate_hz = 200\n");
  ASSERT_TRUE(f.mock->ready()) << f.mock->log();
  const std::string link = f.mock->fog();
  {
    FogReader r(link, {kvh::RotFmt::delta, 200.0, kvh::TempUnits::C_100});
    ASSERT_TRUE(r.wait_samples(20, 5s));
    EXPECT_EQ(f.mock->control("fault fog_disconnect 400"), "OK fault fog_disconnect 400");
    EXPECT_TRUE(r.wait_hangup(5s));   // EIO / POLLHUP on the open port
    EXPECT_FALSE(link_exists(link));  // and the path is gone
  }
  const auto deadline = Clock::now() + 5s;
  while (!link_exists(link) && Clock::now() < deadline) {
    pollfd none{};
    poll(&none, 0, 10);  // bounded wait for the link to return
  }
  ASSERT_TRUE(link_exists(link));
  FogReader again(link, {kvh::RotFmt::delta, 200.0, kvh::TempUnits::C_100});
  ASSERT_TRUE(again.wait_samples(20, 5s));
  EXPECT_EQ(again.counters().crc_errors, 0u);
  EXPECT_GT(f.mock->stats().at("fog_disconnected"), 0);
}

TEST(MockFog, TenKilohertzOverAPtyLosesNothing) {
  Fog f("[fog]\npreset = \"tactical\"\ndata_rate_hz = 10000\nbaud = 4000000\n");
  ASSERT_TRUE(f.mock->ready()) << f.mock->log();
  FogReader r(f.mock->fog(), {kvh::RotFmt::delta, 10000.0, kvh::TempUnits::C_100});
  ASSERT_TRUE(r.wait_samples(30000, 20s));
  const auto c = r.counters();
  EXPECT_EQ(c.missed, 0u);
  EXPECT_EQ(c.crc_errors, 0u);
  EXPECT_EQ(f.mock->stats().at("fog_overrun"), 0);
  EXPECT_NEAR(schedule_drift_s(r.samples(), 5000, 30000, 1e-4), 0.0, 0.05);
}

TEST(MockFog, IdealFogOutputIsTheTruthLogInput) {
  TempDir dir;
  write_file(dir.file("bench.toml"),
             "speed = 10\n[fog]\npreset = \"ideal\"\ndata_rate_hz = 200\nrotfmt = \"rate\"\n");
  const std::string truth = dir.file("truth.csv");
  MockProcess mock({"--tcp", "127.0.0.1:0", "--fog-pty", dir.file("fog"), "--config",
                    dir.file("bench.toml"), "--truth", truth},
                   dir);
  ASSERT_TRUE(mock.ready()) << mock.log();
  FogReader r(mock.fog(), {kvh::RotFmt::rate, 200.0, kvh::TempUnits::C_100});
  ASSERT_TRUE(r.wait_samples(10, 5s));
  auto c = MbClient::tcp(mock.host(), mock.port());
  c.remote_enable(1);
  c.must_write(tt::rate_demand(1, 30.0, 60.0, tt::WordOrder::abcd));  // 0.5 s ramp: distinct rates
  c.go(1);
  ASSERT_TRUE(c.wait_axis(
      1, [](const auto& x) { return x.has(tt::axis_status::AT_RATE); }, 10s));
  ASSERT_TRUE(r.wait_samples(r.sample_count() + 100, 5s));
  EXPECT_EQ(mock.terminate(), 0);
  const auto s = r.samples();
  std::ifstream in(truth);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line,
            "t_s,sample,seq,axis1_deg,axis1_dps,axis2_deg,axis2_dps,axis3_deg,axis3_dps,fog_input_"
            "dps,earth_dps");
  // Walk both: every frame the reader got is a truth row with the same sequence byte, in order,
  // and its rate is that row's input rate (to float32).
  std::size_t i = 0, matched = 0;
  double max_rate = 0.0;
  while (std::getline(in, line) && i < s.size()) {
    std::istringstream row(line);
    std::vector<std::string> col;
    for (std::string x; std::getline(row, x, ',');) col.push_back(x);
    ASSERT_EQ(col.size(), 11u) << line;
    if (col[2].empty() || std::stoi(col[2]) != s[i].sequence) continue;
    const double input = std::stod(col[9]);
    if (std::fabs(input - s[i].rate_dps) > 1e-5 * std::max(1.0, std::fabs(input))) continue;
    max_rate = std::max(max_rate, std::stod(col[4]));
    ++matched;
    ++i;
  }
  EXPECT_EQ(matched, s.size());
  EXPECT_NEAR(max_rate, 30.0, 0.01);
}

}  // namespace
