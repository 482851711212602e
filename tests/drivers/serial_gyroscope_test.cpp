#include "fogrig/drivers/serial_gyroscope.hpp"

#include <fcntl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <boost/asio/buffer.hpp>
#include <boost/asio/posix/stream_descriptor.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/write.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>
#include <string>
#include <variant>
#include <vector>

#include "async_test_util.hpp"
#include "fogrig/devices/description.hpp"
#include "fogrig/protocols/described_frame.hpp"
#include "fogrig/protocols/kvh_commands.hpp"
#include "process.hpp"
#include "pty_pair.hpp"

namespace {

using namespace std::chrono_literals;
namespace drv = fogrig::drivers;
namespace kvh = fogrig::protocols::kvh;
using drv::GyroEvent;
using drv::GyroReading;
using drv::Gyroscope;
using fogrig::errc;
using fogrig::test::run_until;
using fogrig::test::wait;
using Kind = GyroEvent::Kind;
using Bytes = std::vector<std::uint8_t>;

using fogrig::test::Pty;

kvh::LinkConfig link_1k() {
  kvh::LinkConfig c;
  c.rate_hz = 1000;
  c.rotfmt = kvh::RotFmt::delta;
  c.temp_units = kvh::TempUnits::C_100;
  return c;
}

Bytes frames(unsigned first_seq, unsigned count, double rate_dps = 10.0,
             const kvh::LinkConfig& cfg = link_1k()) {
  return fogrig::test::kvh_frames(first_seq, count, rate_dps, cfg);
}

struct Gyro : ::testing::Test {
  std::unique_ptr<Gyroscope> by_name(const std::string& port, drv::GyroOptions o = {}) {
    if (o.link == kvh::LinkConfig{}) o.link = link_1k();
    auto g = drv::make_serial_gyroscope(io, drv::GyroEndpoint{port, 921600, 'N'}, o);
    hook(*g);
    return g;
  }
  void hook(Gyroscope& g) {
    g.subscribe_samples([this](const GyroReading& r) { samples.push_back(r); });
    g.subscribe_events([this](const GyroEvent& e) { events.push_back(e); });
  }
  bool saw(Kind k) const {
    for (const auto& e : events)
      if (e.kind == k) return true;
    return false;
  }
  const GyroEvent* find(Kind k) const {
    for (const auto& e : events)
      if (e.kind == k) return &e;
    return nullptr;
  }
  std::error_code up(Gyroscope& g) {
    if (auto ec = wait(io, [&](auto d) { g.async_configure(d); })) return ec;
    return wait(io, [&](auto d) { g.async_activate(d); });
  }

  boost::asio::io_context io;
  std::vector<GyroReading> samples;
  std::vector<GyroEvent> events;
};

TEST_F(Gyro, StreamsFramesFromAPtyOpenedByName) {
  Pty pty;
  auto g = by_name(pty.slave_name());
  ASSERT_FALSE(up(*g));
  pty.write(frames(120, 50));  // the sequence wraps 127 -> 0 inside
  ASSERT_TRUE(run_until(io, [&] { return samples.size() >= 50; }));
  ASSERT_EQ(samples.size(), 50u);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const auto& s = samples[i];
    EXPECT_EQ(s.sequence, (120 + i) % 128);
    EXPECT_NEAR(s.rate().value, 10.0, 1e-4);
    EXPECT_NEAR(*s.temperature_c, 30.0, 1e-9);
    EXPECT_TRUE(s.valid());
    EXPECT_FALSE(s.suspect());
    EXPECT_EQ(s.device_index, i);
    EXPECT_DOUBLE_EQ(s.device_time.count(), static_cast<double>(i) / 1000.0);
    if (i > 0) {
      EXPECT_GE(s.host_arrival(), samples[i - 1].host_arrival());
    }
  }
  const auto c = g->counters();
  EXPECT_EQ(c.parser.frames, 50u);
  EXPECT_EQ(c.parser.seq_gaps, 0u);
  EXPECT_EQ(c.delivered, 50u);
  EXPECT_GE(c.read_calls, 1u);
}

TEST_F(Gyro, CountsCorruptionGapsAndResyncOverASocketpair) {
  int sv[2];
  ASSERT_EQ(::socketpair(AF_UNIX, SOCK_STREAM, 0, sv), 0);
  drv::GyroOptions o;
  o.link = link_1k();
  auto g = drv::make_fd_gyroscope(io, sv[0], o);
  hook(*g);
  ASSERT_FALSE(up(*g));
  Bytes b = {0x00, 0x11, 0xFE};  // 3 bytes of garbage
  auto good = frames(0, 10);
  good[5 * 36 + 12] ^= 0x40;  // frame 5: CRC fails
  b.insert(b.end(), good.begin(), good.end());
  const auto after_gap = frames(13, 5);  // 10, 11, 12 never sent
  b.insert(b.end(), after_gap.begin(), after_gap.end());
  ASSERT_EQ(::write(sv[1], b.data(), b.size()), static_cast<ssize_t>(b.size()));
  ASSERT_TRUE(run_until(io, [&] { return samples.size() >= 14; }));
  const auto c = g->counters().parser;
  EXPECT_EQ(fogrig::devices::format_summary(c),
            "frames=14 crc_errors=1 resync_bytes=39 seq_gaps=2 missed=4 invalid=0");
  // The device time counts the missed frames: sample after the gap is device frame 13.
  EXPECT_EQ(samples.back().device_index, 17u);
  ::close(sv[1]);
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::link_down); }));
  EXPECT_EQ(find(Kind::link_down)->error, make_error_code(errc::disconnected));
}

TEST_F(Gyro, InactiveCountsButDoesNotDeliver) {
  Pty pty;
  auto g = by_name(pty.slave_name());
  ASSERT_FALSE(wait(io, [&](auto d) { g->async_configure(d); }));
  EXPECT_EQ(g->state(), Gyroscope::State::inactive);
  pty.write(frames(0, 20));
  ASSERT_TRUE(run_until(io, [&] { return g->counters().parser.frames >= 20; }));
  EXPECT_TRUE(samples.empty());
  ASSERT_FALSE(wait(io, [&](auto d) { g->async_activate(d); }));
  pty.write(frames(20, 5));
  ASSERT_TRUE(run_until(io, [&] { return samples.size() >= 5; }));
  EXPECT_EQ(samples.front().sequence, 20);
  EXPECT_EQ(samples.front().device_index, 20u);
}

// The device side of the ASCII protocol on the pty master, on the same io_context: answers every
// command with its echo (or an error), optionally streaming frames.
class FakeDevice {
 public:
  FakeDevice(boost::asio::io_context& io, int master) : fd_(io, ::dup(master)) { read(); }
  std::vector<std::string> lines;
  std::function<std::string(const kvh::Command&)> answer = [](const kvh::Command& c) {
    return kvh::encode_echo(c.name, c.value);
  };
  Bytes after_config_off;  // sent with the echo of =config,0, in the same write
  bool silent = false;

 private:
  void read() {
    fd_.async_read_some(boost::asio::buffer(buf_), [this](boost::system::error_code ec,
                                                          std::size_t n) {
      if (ec) return;
      parser_.feed(std::span<const std::uint8_t>(buf_.data(), n), [this](const kvh::ParsedLine& l) {
        const auto* c = std::get_if<kvh::Command>(&l);
        if (c == nullptr) return;
        lines.push_back(kvh::encode(*c));
        if (silent) return;
        auto reply = answer(*c);
        Bytes out(reply.begin(), reply.end());
        if (c->name == "config" && c->value == "0")
          out.insert(out.end(), after_config_off.begin(), after_config_off.end());
        pending_.push_back(std::move(out));
        boost::asio::write(fd_, boost::asio::buffer(pending_.back()));
      });
      read();
    });
  }
  boost::asio::posix::stream_descriptor fd_;
  std::array<std::uint8_t, 512> buf_{};
  kvh::CommandParser parser_;
  std::vector<Bytes> pending_;
};

// Issue 19: a described frame (imu-3ch: three float32 channels, a 6-bit counter, CRC-16/MODBUS)
// through the same driver; GyroOptions::rate_channel ([mounting] channel) picks the rate.
TEST_F(Gyro, ADescribedThreeChannelFrameDeliversEveryChannelAndTheChosenRate) {
  Pty pty;
  const auto fmt = fogrig::devices::shipped_gyro("imu-3ch");
  fogrig::protocols::desc::FrameEncoder enc(fmt);  // its defaults: 200 Hz, rad/s
  Bytes wire;
  for (unsigned i = 0; i < 70; ++i) {  // the counter wraps 63 -> 0 inside
    fogrig::protocols::desc::FrameValues v;
    v.rate_dps = {1.0, 2.0, 3.0};
    v.sequence = i;
    v.temperature_c = 31.5;
    const auto f = enc.encode(v);
    wire.insert(wire.end(), f.begin(), f.end());
  }
  drv::GyroOptions o;
  o.format = fmt;
  o.link.rate_hz = 200;
  o.rate_channel = 2;  // z
  auto g = by_name(pty.slave_name(), o);
  ASSERT_FALSE(up(*g));
  pty.write(wire);
  ASSERT_TRUE(run_until(io, [&] { return samples.size() >= 70; }));
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const auto& s = samples[i];
    ASSERT_EQ(s.channels, 3u);
    EXPECT_NEAR(s.rate_dps[0], 1.0, 1e-5);
    EXPECT_NEAR(s.rate_dps[1], 2.0, 1e-5);
    EXPECT_NEAR(s.rate().value, 3.0, 1e-5) << "the rate is channel z";
    EXPECT_NEAR(*s.temperature_c, 31.5, 1e-9);
    EXPECT_EQ(s.sequence, i % 64);
    EXPECT_EQ(s.device_index, i);
    EXPECT_TRUE(s.valid());
  }
  EXPECT_EQ(g->counters().parser.seq_gaps, 0u);
  EXPECT_EQ(g->counters().parser.crc_errors, 0u);
}

TEST_F(Gyro, ConfigureSendsTheCommandsAndWaitsForEachEcho) {
  Pty pty;
  FakeDevice dev(io, pty.master());
  kvh::LinkConfig cfg;
  cfg.rate_hz = 500;
  cfg.rotfmt = kvh::RotFmt::rate;
  cfg.temp_units = kvh::TempUnits::C;
  dev.after_config_off = frames(0, 5, 42.0, cfg);
  pty.write(frames(0, 3));  // still streaming the old format when the driver starts
  drv::GyroOptions o;
  o.link = cfg;
  o.configure = true;
  auto g = by_name(pty.slave_name(), o);
  ASSERT_FALSE(up(*g));
  EXPECT_EQ(dev.lines, (std::vector<std::string>{"=config,1\r\n", "=dr,500\r\n", "=rotfmt,rate\r\n",
                                                 "=tempunits,C\r\n", "=config,0\r\n"}));
  EXPECT_TRUE(saw(Kind::configured));
  EXPECT_EQ(g->link_config(), cfg);
  // The frames that came in the same read as the last echo are not lost; the first two after the
  // change are flagged suspect. Samples are delivered once Active: count the frames instead.
  ASSERT_TRUE(run_until(io, [&] { return g->counters().parser.frames >= 5; }));
  EXPECT_EQ(g->counters().parser.suspect, 2u);
  pty.write(frames(5, 3, 42.0, cfg));
  ASSERT_TRUE(run_until(io, [&] { return samples.size() >= 3; }));
  EXPECT_NEAR(samples.back().rate().value, 42.0, 1e-4);
  EXPECT_NEAR(*samples.back().temperature_c, 30.0, 1e-9);
  EXPECT_FALSE(samples.back().suspect());
}

TEST_F(Gyro, ConfigureFailsOnAnErrorReplyAndClosesThePort) {
  Pty pty;
  FakeDevice dev(io, pty.master());
  dev.answer = [](const kvh::Command& c) {
    return c.name == "dr" ? kvh::encode_error("bad_value:dr") : kvh::encode_echo(c.name, c.value);
  };
  drv::GyroOptions o;
  o.link = link_1k();
  o.configure = true;
  auto g = by_name(pty.slave_name(), o);
  EXPECT_EQ(wait(io, [&](auto d) { g->async_configure(d); }), make_error_code(errc::rejected));
  EXPECT_EQ(g->state(), Gyroscope::State::unconfigured);
  ASSERT_TRUE(saw(Kind::config_failed));
  EXPECT_EQ(find(Kind::config_failed)->detail, "ERROR,bad_value:dr");
}

TEST_F(Gyro, ConfigureTimesOutWithoutEcho) {
  Pty pty;
  FakeDevice dev(io, pty.master());
  dev.silent = true;
  drv::GyroOptions o;
  o.link = link_1k();
  o.configure = true;
  o.command_timeout = 50ms;
  auto g = by_name(pty.slave_name(), o);
  EXPECT_EQ(wait(io, [&](auto d) { g->async_configure(d); }), make_error_code(errc::timeout));
  EXPECT_EQ(dev.lines.size(), 1u) << "stops at the first unconfirmed command";
}

TEST_F(Gyro, StallIsReportedAndClears) {
  Pty pty;
  drv::GyroOptions o;
  // 100 Hz: the 5 frames lost below are 50 ms of device time, about the stall's length. (At
  // 1 kHz a stall of more than 69 ms, which a loaded host makes of this one, would be a device
  // that lost 5 + 128 frames by device time, and the driver would rightly count them.)
  o.link = link_1k();
  o.link.rate_hz = 100;
  o.stall_timeout = 50ms;
  auto g = by_name(pty.slave_name(), o);
  ASSERT_FALSE(up(*g));
  pty.write(frames(0, 10, 10.0, o.link));
  ASSERT_TRUE(run_until(io, [&] { return samples.size() >= 10; }));
  // The stall timer runs from the port's opening: a host that paused this process for 50 ms
  // before the first frames came saw a stall (and its end) already. The one under test follows.
  events.clear();
  const auto stalls0 = g->counters().stalls;
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::stall); }));
  EXPECT_EQ(find(Kind::stall)->start, samples.back().host_arrival());
  EXPECT_GE(find(Kind::stall)->at - samples.back().host_arrival(), 50ms);
  EXPECT_EQ(g->counters().stalls - stalls0, 1u);
  pty.write(frames(15, 3, 10.0, o.link));  // 10..14 never came
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::stall_cleared); }));
  EXPECT_EQ(find(Kind::stall_cleared)->frames_missed, 5u);
  EXPECT_EQ(g->counters().stalls - stalls0, 1u);
}

// A stall before the first frame (a device that starts late, a host that paused the process
// after opening the port): its end loses nothing by device time, there being no frame before it
// to count from. (Before: the estimate ran from the clock's epoch, the host's uptime in frames.)
TEST_F(Gyro, AStallBeforeTheFirstFrameMissesNothing) {
  Pty pty;
  drv::GyroOptions o;
  o.stall_timeout = 30ms;
  auto g = by_name(pty.slave_name(), o);
  ASSERT_FALSE(up(*g));
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::stall); }));
  pty.write(frames(0, 10));
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::stall_cleared) && samples.size() >= 10; }));
  EXPECT_EQ(find(Kind::stall_cleared)->frames_missed, 0u);
  EXPECT_EQ(g->counters().gap_frames, 0u);
  EXPECT_EQ(samples.front().device_index, 0u);
}

// A device on the pty's master that makes frames at `rate_hz` of wall time (sent every 10 ms,
// like the mock's streamer), on the test's io_context. `lose`: frames are made and lost (the
// sequence runs on: a link glitch); `hold`: frames are made and held back, then sent at once
// (a host that did not read them in time).
struct PacedDevice {
  PacedDevice(boost::asio::io_context& io, const Pty& pty, double rate_hz = 1000.0)
      : pty_(pty), timer_(io), rate_hz_(rate_hz) {}
  void start() {
    t0_ = std::chrono::steady_clock::now();
    tick();
  }
  bool lose = false;
  bool hold = false;
  std::uint64_t made = 0, lost = 0;

 private:
  void tick() {
    const double due =
        std::floor(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count() *
                   rate_hz_);
    const auto n = static_cast<unsigned>(std::max(0.0, due - static_cast<double>(made)));
    if (n > 0) {
      const auto b = frames(static_cast<unsigned>(made % 128), n);
      made += n;
      if (lose) {
        lost += n;
      } else {
        held_.insert(held_.end(), b.begin(), b.end());
      }
    }
    if (!hold) flush();
    timer_.expires_at(t0_ + std::chrono::milliseconds(10 * ++ticks_));
    timer_.async_wait([this](boost::system::error_code ec) {
      if (!ec) tick();
    });
  }
  // Writes what the pty takes now and keeps the rest for the next tick: the driver reads on this
  // thread, so a blocking write of a backlog larger than the pty's buffer would never end.
  void flush() {
    const int fd = pty_.master();
    const int flags = ::fcntl(fd, F_GETFL);
    ::fcntl(fd, F_SETFL, flags | O_NONBLOCK);  // a tty's blocking write waits for all of it
    std::size_t off = 0;
    while (off < held_.size()) {
      const auto n = ::write(fd, held_.data() + off, held_.size() - off);
      if (n <= 0) break;  // EAGAIN: full until the driver reads
      off += static_cast<std::size_t>(n);
    }
    ::fcntl(fd, F_SETFL, flags);
    held_.erase(held_.begin(), held_.begin() + static_cast<std::ptrdiff_t>(off));
  }
  const Pty& pty_;
  boost::asio::steady_timer timer_;
  double rate_hz_;
  std::chrono::steady_clock::time_point t0_{};
  std::uint64_t ticks_ = 0;
  Bytes held_;
};

// A gyro with a 30 ms stall timeout on a pty fed by a PacedDevice, 400 frames received.
struct PacedGyro : Gyro {
  Pty pty;
  PacedDevice dev{io, pty};
  std::unique_ptr<Gyroscope> g;
  bool start() {
    drv::GyroOptions o;
    o.stall_timeout = 30ms;
    g = by_name(pty.slave_name(), o);
    if (up(*g)) return false;
    dev.start();
    return run_until(io, [&] { return samples.size() >= 400; });
  }
};

// A stall that loses 200 frames: the 7-bit sequence says 72 (200 mod 128); device time (the
// arrival of the frames after it against the last one before, at 1000 frames a second) counts
// all 200, and the device index goes on from there. (Before: 72.)
TEST_F(PacedGyro, AStallLosingMoreThan128FramesIsCountedByDeviceTime) {
  ASSERT_TRUE(start());
  dev.lose = true;
  const auto before = dev.made;
  ASSERT_TRUE(run_until(io, [&] { return dev.made >= before + 200; }));
  dev.lose = false;
  const auto lost = dev.lost;
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::stall_cleared) && samples.size() >= 600; }));
  EXPECT_TRUE(saw(Kind::stall));
  EXPECT_EQ(find(Kind::stall_cleared)->frames_missed, lost);
  std::uint64_t jumps = 0;
  for (std::size_t i = 1; i < samples.size(); ++i) {
    const auto d = samples[i].device_index - samples[i - 1].device_index;
    if (d != 1) {
      ++jumps;
      EXPECT_EQ(d, lost + 1) << "at sample " << i;
    }
  }
  EXPECT_EQ(jumps, 1u);
  // Every frame's device index is its place in what the device made: the sequence agrees.
  for (const auto& r : samples) ASSERT_EQ(r.device_index % 128, r.sequence);
  EXPECT_EQ(g->counters().gap_frames, lost - lost % 128);
}

// The frames of a stall held back and then delivered at once (a late host): the stall clears
// with no frame missed, and the device-time check adds nothing (a late frame is never taken for
// a lost one).
TEST_F(PacedGyro, AStallWhoseFramesArriveLateMissesNothing) {
  ASSERT_TRUE(start());
  dev.hold = true;
  const auto before = dev.made;
  ASSERT_TRUE(run_until(io, [&] { return dev.made >= before + 300; }));
  dev.hold = false;
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::stall_cleared) && samples.size() >= 800; }));
  EXPECT_TRUE(saw(Kind::stall));
  EXPECT_EQ(find(Kind::stall_cleared)->frames_missed, 0u);
  EXPECT_FALSE(saw(Kind::gap));
  for (std::size_t i = 1; i < samples.size(); ++i)
    ASSERT_EQ(samples[i].device_index, samples[i - 1].device_index + 1) << "at sample " << i;
  EXPECT_EQ(g->counters().gap_frames, 0u);
}

TEST_F(Gyro, UnplugAndReplugReportsTheGapAndKeepsTheSamples) {
  fogrig::test::TempDir dir;
  const auto link = dir.file("gyro");
  auto pty = std::make_unique<Pty>();
  std::filesystem::create_symlink(pty->slave_name(), link);
  drv::GyroOptions o;
  o.reconnect_min = 5ms;
  o.reconnect_max = 20ms;
  auto g = by_name(link, o);
  ASSERT_FALSE(up(*g));
  pty->write(frames(0, 20));
  ASSERT_TRUE(run_until(io, [&] { return samples.size() >= 20; }));
  pty->close();  // unplug: a pty slave reads EOF (a USB adapter would give EIO)
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::link_down); }));
  EXPECT_EQ(find(Kind::link_down)->error, make_error_code(errc::disconnected));
  // Replug: a new pty behind the same name (atomic rename, as udev or the mock would do).
  pty = std::make_unique<Pty>();
  std::filesystem::create_symlink(pty->slave_name(), link + ".new");
  std::filesystem::rename(link + ".new", link);
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::link_up); }));
  pty->write(frames(77, 20));
  ASSERT_TRUE(run_until(io, [&] { return samples.size() >= 40; }));
  ASSERT_EQ(samples.size(), 40u);
  for (unsigned i = 0; i < 20; ++i)
    EXPECT_EQ(samples[i].sequence, i) << "delivered samples are kept";
  const auto* gap = find(Kind::gap);
  ASSERT_NE(gap, nullptr);
  EXPECT_EQ(gap->start, samples[19].host_arrival());
  EXPECT_EQ(gap->end, samples[20].host_arrival());
  // Frames 20..76 never came: 57 modulo 128, the wraps from the outage's duration.
  const auto by_time = std::llround(fogrig::Seconds(gap->end - gap->start).count() * 1000.0) - 1;
  EXPECT_EQ(gap->frames_missed % 128, 57u);
  EXPECT_LE(std::llabs(static_cast<long long>(gap->frames_missed) - by_time), 64);
  EXPECT_EQ(samples[20].device_index, samples[19].device_index + 1 + gap->frames_missed);
  for (std::size_t i = 1; i < samples.size(); ++i)
    EXPECT_GT(samples[i].device_time, samples[i - 1].device_time) << "device time is monotonic";
  const auto c = g->counters();
  EXPECT_EQ(c.unplugs, 1u);
  EXPECT_EQ(c.reconnects, 1u);
  EXPECT_EQ(c.gap_frames, gap->frames_missed);
  EXPECT_EQ(c.parser.seq_gaps, 0u) << "the sequence does not span an outage";
}

// A replug whose first frame comes after a stall of the new connection (a device that starts
// sending a while after it is back): the gap counts the outage, once; the stall's end adds
// nothing. (Before: the stall counted the outage's wraps of 128 a second time.)
TEST_F(Gyro, AStallAfterAReplugDoesNotCountTheOutageTwice) {
  fogrig::test::TempDir dir;
  const auto link = dir.file("gyro");
  auto pty = std::make_unique<Pty>();
  std::filesystem::create_symlink(pty->slave_name(), link);
  drv::GyroOptions o;
  o.stall_timeout = 30ms;
  o.reconnect_min = 5ms;
  o.reconnect_max = 20ms;
  auto g = by_name(link, o);
  ASSERT_FALSE(up(*g));
  pty->write(frames(0, 20));
  ASSERT_TRUE(run_until(io, [&] { return samples.size() >= 20; }));
  events.clear();
  pty->close();
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::link_down); }));
  pty = std::make_unique<Pty>();
  std::filesystem::create_symlink(pty->slave_name(), link + ".new");
  std::filesystem::rename(link + ".new", link);
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::link_up); }));
  // Silent for more than 128 frame periods after the replug: a stall of the new connection.
  const auto up_at = std::chrono::steady_clock::now();
  ASSERT_TRUE(run_until(io, [&] {
    return saw(Kind::stall) && std::chrono::steady_clock::now() - up_at >= 150ms;
  }));
  pty->write(frames(77, 20));
  ASSERT_TRUE(run_until(io, [&] { return samples.size() >= 40 && saw(Kind::stall_cleared); }));
  const auto* gap = find(Kind::gap);
  ASSERT_NE(gap, nullptr);
  EXPECT_EQ(gap->frames_missed % 128, 57u);
  EXPECT_EQ(find(Kind::stall_cleared)->frames_missed, 0u);
  EXPECT_EQ(g->counters().gap_frames, gap->frames_missed);
  EXPECT_EQ(samples[20].device_index, samples[19].device_index + 1 + gap->frames_missed);
}

TEST_F(Gyro, ReplugReappliesTheConfiguration) {
  // A device that was power-cycled has lost its settings: the driver sends them again.
  fogrig::test::TempDir dir;
  const auto link = dir.file("gyro");
  auto pty = std::make_unique<Pty>();
  std::filesystem::create_symlink(pty->slave_name(), link);
  auto dev = std::make_unique<FakeDevice>(io, pty->master());
  dev->after_config_off = frames(0, 5);
  drv::GyroOptions o;
  o.link = link_1k();
  o.configure = true;
  o.reconnect_min = 5ms;
  auto g = by_name(link, o);
  ASSERT_FALSE(up(*g));
  ASSERT_TRUE(run_until(io, [&] { return g->counters().parser.frames >= 5; }));
  dev.reset();
  pty->close();
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::link_down); }));
  pty = std::make_unique<Pty>();
  dev = std::make_unique<FakeDevice>(io, pty->master());
  dev->after_config_off = frames(50, 5);
  std::filesystem::create_symlink(pty->slave_name(), link + ".new");
  std::filesystem::rename(link + ".new", link);
  ASSERT_TRUE(run_until(io, [&] { return g->counters().parser.frames >= 10; }));
  EXPECT_EQ(dev->lines.size(), 5u);
  EXPECT_EQ(dev->lines.front(), "=config,1\r\n");
  int configured = 0;
  for (const auto& e : events) configured += e.kind == Kind::configured;
  EXPECT_EQ(configured, 2);
  EXPECT_TRUE(saw(Kind::gap));
  EXPECT_EQ(g->counters().parser.suspect, 4u) << "two suspect frames after each configuration";
}

TEST_F(Gyro, PathVanishingIsAnUnplug) {
  fogrig::test::TempDir dir;
  const auto link = dir.file("gyro");
  Pty pty;
  std::filesystem::create_symlink(pty.slave_name(), link);
  drv::GyroOptions o;
  o.stall_timeout = 30ms;
  o.reconnect_min = 10ms;
  auto g = by_name(link, o);
  ASSERT_FALSE(up(*g));
  pty.write(frames(0, 3));
  ASSERT_TRUE(run_until(io, [&] { return samples.size() >= 3; }));
  std::filesystem::remove(link);
  ASSERT_TRUE(run_until(io, [&] { return saw(Kind::link_down); }));
  EXPECT_EQ(find(Kind::link_down)->error, std::make_error_code(std::errc::no_such_device));
}

TEST_F(Gyro, PortIsOpenedExclusively) {
  Pty pty;
  auto a = by_name(pty.slave_name());
  ASSERT_FALSE(wait(io, [&](auto d) { a->async_configure(d); }));
  auto b = by_name(pty.slave_name());
  EXPECT_EQ(wait(io, [&](auto d) { b->async_configure(d); }),
            std::make_error_code(std::errc::device_or_resource_busy));
  EXPECT_EQ(b->state(), Gyroscope::State::unconfigured);
}

TEST_F(Gyro, MissingPortIsASetupError) {
  auto g = by_name("/nonexistent/ttyFOG0");
  EXPECT_EQ(wait(io, [&](auto d) { g->async_configure(d); }),
            std::make_error_code(std::errc::no_such_file_or_directory));
}

TEST(GyroOptions, StallTimeoutScalesWithTheRate) {
  drv::GyroOptions o;
  o.link.rate_hz = 1000;
  EXPECT_EQ(o.effective_stall_timeout(), 200ms);
  o.link.rate_hz = 10;
  EXPECT_EQ(o.effective_stall_timeout(), 1001ms);
  o.stall_timeout = 30ms;
  EXPECT_EQ(o.effective_stall_timeout(), 30ms);
}

// The stall timeout is device time: divided by the mock's speed, never below 50 ms of wall time
// (unless it is itself shorter). (Before: 250 ms of wall time whatever the speed.)
TEST(GyroOptions, StallTimeoutIsDeviceTimeAtTheSpeed) {
  drv::GyroOptions o;
  o.stall_timeout = 250ms;
  o.device_speed = 2.0;
  EXPECT_EQ(o.effective_stall_timeout(), 125ms);
  o.device_speed = 100.0;
  EXPECT_EQ(o.effective_stall_timeout(), 50ms);  // 2.5 ms would fire on any busy host
  o.stall_timeout = 30ms;
  EXPECT_EQ(o.effective_stall_timeout(), 30ms);
  EXPECT_EQ(fogrig::device_to_wall(fogrig::Seconds(60.0), 50.0), 1200ms);
  EXPECT_EQ(fogrig::device_to_wall(fogrig::Seconds(1.0), 1000.0), 50ms);
  EXPECT_EQ(fogrig::device_to_wall(fogrig::Seconds(0.02), 1000.0), 20ms);
}

}  // namespace
