#include "fogrig/mocks/fog_streamer.hpp"

#include <poll.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cerrno>

namespace fogrig::mocks {
namespace {

using Clock = std::chrono::steady_clock;
constexpr auto kMinWake = std::chrono::microseconds(100);  // above 10 kHz real, frames batch
constexpr auto kIdleRecheck = std::chrono::milliseconds(20);

}  // namespace

FogStreamer::FogStreamer(Bench& bench, const SimClock& clock, const MockConfig& cfg,
                         const std::string& link, TruthLog* truth)
    : bench_(bench),
      clock_(clock),
      link_(link, PtyLink::Settings{cfg.fog.baud, 'N', 1}),
      truth_(truth),
      device_(cfg.fog, cfg.seed),
      speed_(cfg.speed),
      buffer_s_(cfg.fog.output_buffer_s) {
  FogFaults& f = device_.faults();
  f.ber = cfg.faults.fog_ber;
  f.drop_byte_rate = cfg.faults.fog_drop_byte_rate;
  f.invalid_rate = cfg.faults.fog_invalid_rate;
  f.seq_jump_rate = cfg.faults.fog_seq_jump_rate;
  f.bit_fail = cfg.faults.fog_bit_fail;
  std::lock_guard lock(bench_.mutex());
  bench_.start_sampling(cfg.fog.data_rate_hz);
  next_wall_ = clock_.wall_at(bench_.next_sample_time());
  set_cap();
}

FogStreamer::~FogStreamer() {
  stop();
}

void FogStreamer::start() {
  thread_ = std::thread([this] { loop(); });
}

void FogStreamer::stop() noexcept {
  stop_.raise();
  if (thread_.joinable()) thread_.join();
}

void FogStreamer::stall_for(std::chrono::milliseconds d) {
  std::lock_guard lock(mu_);
  stall_until_ = Clock::now() + d;
}

void FogStreamer::disconnect_for(std::chrono::milliseconds d) noexcept {
  disconnect_ms_ = std::max<std::int64_t>(1, d.count());
}

void FogStreamer::set_cap() {
  const double bytes_per_s =
      static_cast<double>(device_.format().length) * device_.data_rate_hz() * speed_;
  cap_bytes_ =
      static_cast<std::size_t>(std::clamp(buffer_s_ * bytes_per_s, 65536.0, 256.0 * 1024 * 1024));
}

void FogStreamer::read_commands() {
  std::uint8_t buf[512];
  for (;;) {
    const ssize_t n = read(link_.fd(), buf, sizeof buf);
    if (n <= 0) return;  // EAGAIN: drained; EIO: the reader left (seen at the next probe)
    std::optional<double> rate;
    {
      std::lock_guard lock(mu_);
      rate = device_.receive(std::span<const std::uint8_t>(buf, static_cast<std::size_t>(n)), out_);
      if (rate) set_cap();
    }
    if (rate) {
      const auto now = Clock::now();
      std::lock_guard lock(bench_.mutex());
      bench_.advance_to(clock_.sim_s(now), now);
      bench_.set_sample_rate(*rate);
      next_wall_ = clock_.wall_at(bench_.next_sample_time());
      spdlog::info("fog: data rate {} Hz", *rate);
    }
  }
}

void FogStreamer::produce(SimClock::WallTime now) {
  double next_t = 0.0;
  {
    std::lock_guard lock(bench_.mutex());
    bench_.advance_to(clock_.sim_s(now), now);
    bench_.take_samples(samples_);
    next_t = bench_.next_sample_time();
  }
  next_wall_ = std::max(clock_.wall_at(next_t), now + kMinWake);
  std::lock_guard lock(mu_);
  const bool stalled = now < stall_until_;
  for (const Sample& s : samples_) {
    FogDevice::Drop drop = FogDevice::Drop::none;
    if (!link_.connected()) {
      drop = FogDevice::Drop::disconnected;
    } else if (stalled) {
      drop = FogDevice::Drop::stalled;
    } else if (!listener_) {
      drop = FogDevice::Drop::no_listener;
    } else if (out_.size() - out_off_ > cap_bytes_) {
      drop = FogDevice::Drop::overrun;
    }
    const auto seq = device_.on_sample(s, drop, out_);
    if (truth_) truth_->write(s, seq);
  }
}

void FogStreamer::flush() {
  std::lock_guard lock(mu_);
  while (out_off_ < out_.size()) {
    const ssize_t n = write(link_.fd(), out_.data() + out_off_, out_.size() - out_off_);
    if (n > 0) {
      out_off_ += static_cast<std::size_t>(n);
    } else if (n < 0 && errno == EINTR) {
      continue;
    } else if (n == 0 || errno == EAGAIN) {
      break;  // the pty is full: wait for POLLOUT
    } else {
      listener_ = false;  // EIO: the reader closed the port; what was queued is lost
      out_.clear();
      out_off_ = 0;
      break;
    }
  }
  if (out_off_ == out_.size()) {
    out_.clear();
    out_off_ = 0;
  } else if (out_off_ > (1u << 20)) {
    out_.erase(out_.begin(), out_.begin() + static_cast<std::ptrdiff_t>(out_off_));
    out_off_ = 0;
  }
}

void FogStreamer::loop() {
  while (!stop_.raised()) {
    auto now = Clock::now();
    if (const std::int64_t ms = disconnect_ms_.exchange(0); ms > 0) {
      spdlog::warn("fog: link {} disconnected for {} ms (fault)", link_.link(), ms);
      link_.disconnect();
      reconnect_at_ = now + std::chrono::milliseconds(ms);
      std::lock_guard lock(mu_);
      listener_ = false;
      out_.clear();
      out_off_ = 0;
    }
    if (!link_.connected() && now >= reconnect_at_) {
      try {
        link_.connect();
        spdlog::info("fog: link {} back ({})", link_.link(), link_.slave_path());
      } catch (const std::exception& e) {
        spdlog::error("fog: {}", e.what());
        reconnect_at_ = now + std::chrono::milliseconds(100);
      }
    }
    if (link_.connected()) {
      pollfd probe{link_.fd(), POLLIN, 0};
      poll(&probe, 1, 0);
      const bool hup = (probe.revents & POLLHUP) != 0;
      bool connected_now = false;
      {
        std::lock_guard lock(mu_);
        if (!hup && !listener_) {
          listener_ = true;
          connected_now = true;
          device_.on_listener_connected();
        } else if (hup && listener_) {
          listener_ = false;
          out_.clear();
          out_off_ = 0;
        }
      }
      if (connected_now) spdlog::info("fog: a reader opened {}", link_.link());
      if (listener_ && (probe.revents & POLLIN)) read_commands();
    }
    now = Clock::now();
    if (now >= next_wall_) produce(now);
    if (listener_) flush();

    now = Clock::now();
    auto wake = next_wall_;
    if (!listener_ || !link_.connected()) wake = std::min(wake, now + kIdleRecheck);
    if (!link_.connected()) wake = std::min(wake, std::max(reconnect_at_, now));
    const auto left = std::max<Clock::duration>(Clock::duration::zero(), wake - now);
    pollfd p[2] = {{stop_.fd(), POLLIN, 0}, {-1, 0, 0}};
    nfds_t n = 1;
    if (listener_ && link_.connected()) {
      p[1].fd = link_.fd();
      p[1].events = POLLIN;
      std::lock_guard lock(mu_);
      if (out_off_ < out_.size()) p[1].events |= POLLOUT;
      n = 2;
    }
    const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(left).count();
    timespec ts{static_cast<time_t>(ns / 1000000000), static_cast<long>(ns % 1000000000)};
    ppoll(p, n, &ts, nullptr);
  }
}

}  // namespace fogrig::mocks
