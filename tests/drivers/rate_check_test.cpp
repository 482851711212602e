// The gyro's data rate measured from arrival times (issue 15 §2; docs/drivers.md, "Checking the
// data rate"): the estimator on synthetic arrivals, steady and bursty (a starved reader, a late
// first read, a producer catching up), and SerialGyroscope's rate check on a pty fed at a known
// pace: refused, adopted, accepted, scaled by the device speed, and a silent device.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <memory>
#include <random>
#include <thread>
#include <vector>

#include "async_test_util.hpp"
#include "fogrig/drivers/serial_gyroscope.hpp"
#include "pty_pair.hpp"
#include "rate_meter.hpp"

namespace {

using namespace std::chrono_literals;
using fogrig::errc;
using fogrig::drivers::RateMeter;
namespace drv = fogrig::drivers;
namespace kvh = fogrig::protocols::kvh;
using Clock = std::chrono::steady_clock;

Clock::time_point at(double s) {
  return Clock::time_point{} +
         std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1000.0 + s));
}

// A reader that reads at the times `reads` (seconds) a stream of `rate_hz` frames produced from
// t = 0 (frame k made at k / rate + produce_lag(k)): each read takes every frame made by then,
// and the meter gets the read's last frame. Returns the estimate.
template <class Lag>
double measure(double rate_hz, const std::vector<double>& reads, Lag produce_lag) {
  RateMeter m;
  std::uint64_t next = 0;
  for (const double t : reads) {
    std::optional<std::uint64_t> last;
    while (static_cast<double>(next) / rate_hz + produce_lag(next) <= t) last = next++;
    if (last) m.add(*last, at(t));
  }
  return m.rate_hz().value_or(0.0);
}

TEST(RateMeter, SteadyArrivalsGiveTheRate) {
  std::vector<double> reads;
  for (int i = 0; i < 50; ++i) reads.push_back(i * 0.01 + 0.0004);  // read right after each frame
  EXPECT_NEAR(measure(100.0, reads, [](std::uint64_t) { return 0.0; }), 100.0, 0.1);
  RateMeter m;
  EXPECT_FALSE(m.rate_hz());
  m.add(10, at(0.0));
  EXPECT_FALSE(m.rate_hz()) << "one point is no rate";
  m.add(10, at(0.1));  // the same frame again (a read that ended inside the next one)
  EXPECT_EQ(m.points(), 1u);
  m.add(20, at(0.1));
  EXPECT_NEAR(*m.rate_hz(), 100.0, 1e-9);
  EXPECT_EQ(m.frames(), 10u);
}

// A loaded host: the reader is prompt (each frame read 0..1 ms after it was made) except for
// stalls of 0..200 ms that strike at random (10 % of the reads are followed by one; the first
// read too, 30 % of the time: the host was busy when the port opened), and each read's arrival
// is late by another 0..2 ms. The check's window (0.5 s, 10 reads) gives the rate within 2 %
// (1.4 % worst of these 200: a few ms of lag noise over half a second), where a count of frames
// over the span of their arrival times is off by up to 135 %.
TEST(RateMeter, BurstyReadsOnAStarvedHostStillGiveTheRate) {
  std::mt19937 rng(952);
  std::uniform_real_distribution<double> stall(0.0, 0.2);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double worst = 0.0;
  double worst_naive = 0.0;
  for (int trial = 0; trial < 200; ++trial) {
    const double rate = trial % 2 ? 100.0 : 1000.0;
    // The first read may itself come after a stall (the host was busy when the port opened).
    double t = u(rng) < 0.3 ? stall(rng) : 0.0;
    RateMeter m;
    std::uint64_t next = 0;
    double first_arrival = -1.0, last_arrival = 0.0;
    std::uint64_t count = 0;
    while (t < 0.5 || m.points() < 10) {
      std::optional<std::uint64_t> last;
      while (static_cast<double>(next) / rate <= t) last = next++;
      if (last) {
        const double arrival = t + 0.002 * u(rng);
        m.add(*last, at(arrival));
        if (first_arrival < 0) first_arrival = arrival;
        last_arrival = arrival;
        count = *last + 1;
      }
      // The next read: after the next frame, or after a stall.
      t = u(rng) < 0.1 ? t + stall(rng) : static_cast<double>(next) / rate + 0.001 * u(rng);
    }
    worst = std::max(worst, std::abs(*m.rate_hz() / rate - 1.0));
    // The naive estimate: every frame received over the span of the arrivals.
    worst_naive = std::max(
        worst_naive,
        std::abs(static_cast<double>(count - 1) / (last_arrival - first_arrival) / rate - 1.0));
  }
  EXPECT_LT(worst, 0.02);
  EXPECT_GT(worst_naive, 0.2) << "the case is not hard enough to show anything";
  std::printf("worst of 200: %.3f %% (count over the span: %.1f %%)\n", 100 * worst,
              100 * worst_naive);
}

// Worse: the reader only ever wakes every 0..200 ms (a host starved throughout). Few points;
// still well inside the 10 % the check refuses at.
TEST(RateMeter, AReaderThatOnlyWakesEvery200MsStaysWithinTheTolerance) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> gap(0.0, 0.2);
  std::uniform_real_distribution<double> late(0.0, 0.002);
  double worst = 0.0;
  for (int trial = 0; trial < 200; ++trial) {
    const double rate = trial % 2 ? 100.0 : 1000.0;
    RateMeter m;
    std::uint64_t next = 0;
    // The check's own rule: half a second and at least 10 reads.
    for (double t = gap(rng); t < 0.5 || m.points() < 10; t += gap(rng)) {
      std::optional<std::uint64_t> last;
      while (static_cast<double>(next) / rate <= t) last = next++;
      if (last) m.add(*last, at(t + late(rng)));
    }
    worst = std::max(worst, std::abs(*m.rate_hz() / rate - 1.0));
  }
  EXPECT_LT(worst, 0.05);
  std::printf("worst of 200: %.3f %%\n", 100 * worst);
}

// The first read comes 300 ms late (the host was busy when the port opened): 30 frames arrive at
// once. The read-end points ignore it.
TEST(RateMeter, ALateFirstReadDoesNotInflateTheRate) {
  std::vector<double> reads{0.3};
  for (int i = 31; i < 80; ++i) reads.push_back(i * 0.01 + 0.001);
  EXPECT_NEAR(measure(100.0, reads, [](std::uint64_t) { return 0.0; }), 100.0, 0.5);
}

// The producer (fogrig-mock on a loaded host) wakes late, by up to 150 ms at random, and then
// writes every frame that is due at once (absolute deadlines: it catches up); the reader is
// prompt.
TEST(RateMeter, AProducerCatchingUpInBurstsStillGivesTheRate) {
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> late(0.0, 0.15);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double rate = 1000.0;
  RateMeter m;
  std::uint64_t next = 0;
  for (double wake = 0.0; wake < 0.6;) {
    std::optional<std::uint64_t> last;
    while (static_cast<double>(next) / rate <= wake) last = next++;
    if (last) m.add(*last, at(wake + 0.0002 + 0.0005 * u(rng)));  // read right after the write
    const double due = static_cast<double>(next) / rate;
    wake = u(rng) < 0.2 ? due + late(rng) : due;
  }
  EXPECT_NEAR(*m.rate_hz(), rate, 0.01 * rate);
}

// ---- SerialGyroscope's rate check on a pty --------------------------------------------------

// A device on the pty's master: `rate_hz` frames of `dps` (encoded at `encode_hz`, so a delta
// stream carries rad per frame at its own rate), paced on the wall clock at rate_hz x speed,
// written at each frame's time or, with `burst_max_s`, in bursts after random pauses (a device
// behind a starved host). Runs until destroyed.
class PacedDevice {
 public:
  PacedDevice(double rate_hz, double dps, double speed = 1.0, double burst_max_s = 0.0) {
    kvh::LinkConfig cfg;
    cfg.rate_hz = rate_hz;
    cfg.rotfmt = kvh::RotFmt::delta;
    writer_ = std::thread([this, cfg, dps, speed, burst_max_s] {
      std::mt19937 rng(7);
      std::uniform_real_distribution<double> pause(0.0, burst_max_s);
      const auto t0 = Clock::now();
      std::uint64_t k = 0;
      while (!stop_) {
        const auto due = [&](std::uint64_t n) {
          return t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(
                          static_cast<double>(n) / (cfg.rate_hz * speed)));
        };
        if (burst_max_s > 0.0)
          std::this_thread::sleep_for(std::chrono::duration<double>(pause(rng)));
        else
          std::this_thread::sleep_until(due(k));
        std::vector<std::uint8_t> out;
        const auto now = Clock::now();
        while (due(k) <= now) {
          const auto f = fogrig::test::kvh_frames(static_cast<unsigned>(k % 128), 1, dps, cfg);
          out.insert(out.end(), f.begin(), f.end());
          ++k;
        }
        if (!out.empty() && !pty.write(out, [this] { return stop_.load(); })) return;
      }
    });
  }
  ~PacedDevice() {
    stop_ = true;
    writer_.join();
  }
  fogrig::test::Pty pty;

 private:
  std::atomic<bool> stop_{false};
  std::thread writer_;
};

struct RateCheck : ::testing::Test {
  std::unique_ptr<drv::Gyroscope> open(const std::string& port, double assumed_hz,
                                       drv::GyroOptions::RateCheck check, double speed = 1.0) {
    drv::GyroOptions o;
    o.link.rate_hz = assumed_hz;
    o.link.rotfmt = kvh::RotFmt::delta;
    o.rate_check = check;
    o.device_speed = speed;
    auto g = drv::make_serial_gyroscope(io, drv::GyroEndpoint{port, kvh::kDefaultBaud, 'N'}, o);
    g->subscribe_samples([this](const drv::GyroReading& r) { samples.push_back(r); });
    return g;
  }
  // As `fogrig gyro stream` does: activate right behind configure (samples flow once the rate
  // is known).
  std::error_code configure(drv::Gyroscope& g) {
    return fogrig::test::wait(
        io,
        [&](auto d) {
          g.async_configure(d);
          g.async_activate([](std::error_code) {});
        },
        20s);
  }
  boost::asio::io_context io;
  std::vector<drv::GyroReading> samples;
};

TEST_F(RateCheck, AGyroAtAnotherRateIsRefusedNamingTheMeasuredRate) {
  PacedDevice dev(100.0, 10.0);
  auto g = open(dev.pty.slave_name(), 1000.0, drv::GyroOptions::RateCheck::refuse);
  EXPECT_EQ(configure(*g), errc::rate_mismatch);
  const auto m = g->counters().rate;
  EXPECT_NEAR(m.measured_hz, 100.0, 2.0) << m.describe();
  EXPECT_DOUBLE_EQ(m.assumed_hz, 1000.0);
  EXPECT_GE(m.span.count(), 0.5);
  EXPECT_EQ(g->state(), drv::Gyroscope::State::unconfigured);
  EXPECT_TRUE(samples.empty()) << "a sample scaled at the wrong rate was delivered";
}

TEST_F(RateCheck, AutoAdoptsTheMeasuredRateAndScalesDeltasByIt) {
  PacedDevice dev(100.0, 10.0);
  auto g = open(dev.pty.slave_name(), 1000.0, drv::GyroOptions::RateCheck::adopt);
  ASSERT_FALSE(configure(*g));
  EXPECT_DOUBLE_EQ(g->link_config().rate_hz, 100.0);
  EXPECT_TRUE(g->counters().rate.adopted);
  ASSERT_TRUE(fogrig::test::run_until(
      io, [&] { return samples.size() >= 20; }, 20s));
  for (const auto& s : samples) {
    EXPECT_NEAR(s.rate().value, 10.0, 1e-4);  // 100.0 at the assumed 1000 Hz
    EXPECT_FALSE(s.suspect());
  }
  // The measurement's frames were timed, not delivered; device time counts them.
  EXPECT_GT(samples.front().device_index, 0u);
  EXPECT_NEAR(samples.front().device_time.count(),
              static_cast<double>(samples.front().device_index) / 100.0, 1e-9);
}

TEST_F(RateCheck, TheRightRateIsAcceptedAndSamplesFlow) {
  PacedDevice dev(200.0, -4.0);
  auto g = open(dev.pty.slave_name(), 200.0, drv::GyroOptions::RateCheck::refuse);
  ASSERT_FALSE(configure(*g));
  EXPECT_NEAR(g->counters().rate.measured_hz, 200.0, 4.0);
  ASSERT_TRUE(fogrig::test::run_until(
      io, [&] { return samples.size() >= 20; }, 20s));
  EXPECT_NEAR(samples.back().rate().value, -4.0, 1e-4);
}

// A device behind a host so loaded that its frames come in bursts after pauses of up to 250 ms.
TEST_F(RateCheck, BurstyArrivalsOnALoadedHostStillMeasureTheRate) {
  PacedDevice dev(100.0, 10.0, 1.0, 0.25);
  auto g = open(dev.pty.slave_name(), 1000.0, drv::GyroOptions::RateCheck::adopt);
  ASSERT_FALSE(configure(*g));
  EXPECT_NEAR(g->counters().rate.measured_hz, 100.0, 3.0) << g->counters().rate.describe();
  EXPECT_DOUBLE_EQ(g->link_config().rate_hz, 100.0);
}

// fogrig-mock at --speed 10: a 100 Hz device sends 1000 frames a wall second. Divided by the
// speed it is 100 Hz; taken as it is, it would pass for the default 1000 Hz.
TEST_F(RateCheck, TheDeviceSpeedDividesTheArrivalRate) {
  PacedDevice dev(100.0, 10.0, 10.0);
  auto g = open(dev.pty.slave_name(), 1000.0, drv::GyroOptions::RateCheck::refuse, 10.0);
  EXPECT_EQ(configure(*g), errc::rate_mismatch);
  EXPECT_NEAR(g->counters().rate.measured_hz, 100.0, 2.0);
  EXPECT_DOUBLE_EQ(g->counters().rate.speed, 10.0);
}

TEST_F(RateCheck, ASilentDeviceIsATimeoutNotAPass) {
  fogrig::test::Pty pty;
  auto g = open(pty.slave_name(), 1000.0, drv::GyroOptions::RateCheck::refuse);
  EXPECT_EQ(configure(*g), errc::timeout);
  EXPECT_FALSE(g->counters().rate.measured());
  EXPECT_EQ(g->state(), drv::Gyroscope::State::unconfigured);
}

}  // namespace
