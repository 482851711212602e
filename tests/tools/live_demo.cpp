// fogrig-live-demo: a Monitor fed with synthetic LiveSink calls (a rate-step run of a simulated
// gyro, filters, a three-axis table, progress, counters, events) on one io_context, as the runner
// would feed it. For the browser test and the monitor's CPU benchmark before/without the real
// runner (`fogrig run --mock --monitor` serves the same page and stream).
//
// The values are NOT the real filters or table: a first-order low-pass per filter label and a
// table that jumps to the commanded rate after a short ramp; they only exercise the live path.
// Each cycle also has what the live chart marks: a `gap` event at the start of step 3 and a
// `pause` event at the start of step 5 with its `resume` half a step later (the feed does not
// stop: only the events are synthetic), and a gyro temperature of 25 + 0.3 sin(2 pi t / 20 s).
#include <utility>  // before Asio: GCC 12 + C++20

#include <CLI/CLI.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>
#include <boost/asio/steady_timer.hpp>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "fogrig/rig/monitor.hpp"

namespace rig = fogrig::rig;

namespace {

struct Options {
  std::string listen = "127.0.0.1:0";
  std::string db = "fogrig.db";
  double rate_hz = 1000.0;
  double step_s = 5.0;
  double duration_s = 0.0;  // 0: until SIGINT/SIGTERM
  std::int64_t run_id = 1;
  std::vector<std::string> filters{"ckf", "rwe-akfg"};
  unsigned seed = 1;
};

class Feed {
 public:
  Feed(boost::asio::io_context& io, rig::Monitor& m, const Options& o)
      : io_(io),
        m_(m),
        o_(o),
        timer_(io),
        rng_(o.seed),
        noise_(0.0, 0.05),
        lowpass_(o.filters.size(), 0.0) {}

  void start() {
    rig::LiveRunInfo info;
    info.run_id = o_.run_id;
    info.plan_name = "live-demo";
    info.campaign = "synthetic";
    info.filters = o_.filters;
    info.gyro_rate_hz = o_.rate_hz;
    info.step_count = kRates.size();
    info.expected_duration_s = o_.step_s * static_cast<double>(kRates.size());
    m_.on_run_started(info);
    t0_ = std::chrono::steady_clock::now();
    arm();
  }

 private:
  static constexpr std::array<double, 6> kRates{0.0, 10.0, -10.0, 50.0, -50.0, 0.0};

  void arm() {
    timer_.expires_after(std::chrono::milliseconds(10));
    timer_.async_wait([this](const boost::system::error_code& ec) {
      if (!ec) tick();
    });
  }

  void tick() {
    const double now =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    if (o_.duration_s > 0.0 && now >= o_.duration_s) {
      m_.on_run_finished("completed", "");
      done_ = true;
      return;
    }
    const double total = o_.step_s * static_cast<double>(kRates.size());
    const auto due = static_cast<std::uint64_t>(now * o_.rate_hz);
    while (index_ < due) {
      const double t = static_cast<double>(index_) / o_.rate_hz;
      const double cyc = std::fmod(t, total);
      const std::size_t step =
          std::min(kRates.size() - 1, static_cast<std::size_t>(cyc / o_.step_s));
      const double cmd = kRates[step];
      table_rate_ += std::clamp(cmd - table_rate_, -50.0 / o_.rate_hz, 50.0 / o_.rate_hz);
      const double temp_c = 25.0 + 0.3 * std::sin(2.0 * std::numbers::pi * t / 20.0);
      rig::LiveSample s{index_, t, 1.0001 * table_rate_ + 0.01 + noise_(rng_), temp_c, true, cmd, t};
      m_.on_sample(s);
      for (std::size_t f = 0; f < o_.filters.size(); ++f) {
        lowpass_[f] += (f + 1) * 0.01 * (s.rate_dps - lowpass_[f]);
        m_.on_filtered(
            {index_, o_.filters[f], lowpass_[f], std::abs(s.rate_dps - lowpass_[f]) > 2.0});
      }
      if (step != step_) {
        step_ = step;
        m_.on_event({t, "STEP", "info",
                     "step " + std::to_string(step + 1) + ": rate " +
                         std::to_string(static_cast<int>(cmd)) + " deg/s"});
        if (step == 2)
          m_.on_event({t, "gap", "warning",
                       "12 frames missing before sample " + std::to_string(index_)});
        if (step == 4) {
          m_.on_event({t, "pause", "warning", "run paused at step 5 (synthetic)"});
          resume_at_ = t + 0.5 * o_.step_s;
        }
      }
      if (resume_at_ >= 0.0 && t >= resume_at_) {
        m_.on_event({t, "resume", "info", "resuming at step 5 (synthetic)"});
        resume_at_ = -1.0;
      }
      ++index_;
      counters_.frames++;
      counters_.samples_stored++;
      if (index_ % 100000 == 0) {
        counters_.crc_errors++;
        m_.on_event({t, "CRC", "warning", "frame with a bad CRC dropped"});
      }
      if (index_ % static_cast<std::uint64_t>(std::max(1.0, o_.rate_hz / 20.0)) == 0) {
        const bool at_rate = std::abs(table_rate_ - cmd) < 0.01;
        std::vector<rig::LiveAxis> axes{
            {1, "RATE", table_rate_, std::fmod(t * table_rate_, 360.0),
             static_cast<std::uint16_t>(0x0001 | (at_rate ? 0x0004 : 0x0002)),
             at_rate ? "ENABLED|AT_RATE" : "ENABLED|MOVING", "NONE"},
            {2, "POSITION", 0.0, 0.0, 0x0009, "ENABLED|IN_POSITION", "NONE"},
            {3, "POSITION", 0.0, 90.0, 0x0009, "ENABLED|IN_POSITION", "NONE"}};
        m_.on_table(axes);
        rig::LiveProgress p;
        p.step_index = step;
        p.step_count = kRates.size();
        p.step = "rate axis 1 " + std::to_string(static_cast<int>(cmd)) + " deg/s";
        p.phase = at_rate ? "dwell" : "settle";
        p.axis = 1;
        p.commanded_dps = cmd;
        p.measured_dps = lowpass_.empty() ? s.rate_dps : lowpass_[0];
        p.step_left_s = o_.step_s * static_cast<double>(step + 1) - cyc;
        p.run_left_s = total - cyc;
        p.run_elapsed_s = cyc;
        m_.on_progress(p);
        counters_.table_polls++;
        m_.on_counters(counters_);
      }
    }
    arm();
  }

  boost::asio::io_context& io_;
  rig::Monitor& m_;
  const Options& o_;
  boost::asio::steady_timer timer_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> noise_;
  std::vector<double> lowpass_;
  std::chrono::steady_clock::time_point t0_;
  std::uint64_t index_ = 0;
  std::size_t step_ = SIZE_MAX;
  double table_rate_ = 0.0;
  double resume_at_ = -1.0;  ///< when the synthetic pause ends [s]; < 0: none open
  rig::LiveCounters counters_;
  bool done_ = false;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"A web monitor fed by a synthetic live run (browser test, CPU benchmark)",
               "fogrig-live-demo"};
  Options o;
  app.add_option("--listen", o.listen, "HOST:PORT (port 0: a free one)")->capture_default_str();
  app.add_option("--db", o.db, "Run database the API reads")->capture_default_str();
  app.add_option("--rate-hz", o.rate_hz, "Synthetic gyro rate")->capture_default_str();
  app.add_option("--step-s", o.step_s, "Seconds per rate step")->capture_default_str();
  app.add_option("--duration", o.duration_s, "Seconds until the run finishes (0: never)");
  app.add_option("--run-id", o.run_id, "Run id announced")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  try {
    boost::asio::io_context io;
    rig::MonitorOptions mo;
    mo.listen = o.listen;
    mo.db_path = o.db;
    rig::Monitor monitor(io, mo);
    monitor.start();
    Feed feed(io, monitor, o);
    feed.start();
    boost::asio::signal_set signals(io, SIGINT, SIGTERM);
    signals.async_wait([&](const boost::system::error_code& ec, int) {
      if (!ec) {
        monitor.stop();
        io.stop();
      }
    });
    std::printf("READY %s\n", monitor.url().c_str());
    std::fflush(stdout);
    io.run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fogrig-live-demo: %s\n", e.what());
    return 1;
  }
  return 0;
}
