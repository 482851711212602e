#include "fogrig/drivers/serial_gyroscope.hpp"

#include <unistd.h>

#include <utility>  // before Asio: GCC 12 + C++20 (STYLE.md §3.11)

#include <boost/asio/buffer.hpp>
#include <boost/asio/posix/stream_descriptor.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>
#include <boost/asio/write.hpp>

#include <charconv>
#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "alive_token.hpp"
#include "gyro_reading.hpp"
#include "fogrig/devices/description.hpp"
#include "fogrig/protocols/described_commands.hpp"
#include "fogrig/protocols/described_frame.hpp"
#include "rate_meter.hpp"
#include "serial_open.hpp"

namespace fogrig::drivers {
namespace {

namespace asio = boost::asio;
namespace kvh = protocols::kvh;
namespace desc = protocols::desc;
using Clock = std::chrono::steady_clock;
using Kind = GyroEvent::Kind;

std::error_code to_std(const boost::system::error_code& ec) {
  if (ec == asio::error::eof) return make_error_code(errc::disconnected);
  return {ec.value(), std::generic_category()};
}

// One command of the connect-time configuration and the echo that confirms it.
struct Step {
  std::string name;
  std::string value;
  bool is_rate = false;  // compared as numbers: "1000" and "1000.0" are the same rate
  bool matches(const desc::Echo& e) const {
    if (e.name != name) return false;
    if (!is_rate) return e.value == value;
    double a = 0, b = 0;
    const auto ra = std::from_chars(e.value.data(), e.value.data() + e.value.size(), a);
    const auto rb = std::from_chars(value.data(), value.data() + value.size(), b);
    return ra.ec == std::errc{} && rb.ec == std::errc{} && a == b;
  }
};

// The rate RateCheck::adopt takes: the real device's rate nearest to the measurement when within
// 5 % of it (the measurement is good to a fraction of that: docs/drivers.md), else the
// measurement rounded to 0.1 Hz.
double adopted_rate(const devices::RateSpec& spec, double measured_hz) {
  double best = 0.0;
  for (const double r : spec.device_hz)
    if (best == 0.0 || std::abs(r - measured_hz) < std::abs(best - measured_hz)) best = r;
  if (best > 0.0 && std::abs(measured_hz / best - 1.0) <= 0.05) return best;
  return std::max(spec.min_hz, std::round(measured_hz * 10.0) / 10.0);
}

// A reply line without its terminator (for event details).
std::string trimmed(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
  return s;
}

std::shared_ptr<const devices::FrameFormat> format_of(const GyroOptions& o) {
  return detail::format_or_default(o.format);
}

using detail::frame_config;

}  // namespace

namespace {

class SerialGyroscope final : public Gyroscope {
 public:
  SerialGyroscope(asio::io_context& io, std::optional<GyroEndpoint> endpoint, int fd,
                  GyroOptions options)
      : strand_(asio::make_strand(io)),
        endpoint_(std::move(endpoint)),
        given_fd_(fd),
        opt_(options),
        fmt_(format_of(options)),
        parser_(fmt_, frame_config(*fmt_, options.link)),
        codec_(fmt_->commands ? std::optional<desc::CommandCodec>(std::in_place, fmt_)
                              : std::nullopt),
        replies_(fmt_->commands ? std::optional<desc::ReplyParser>(std::in_place, fmt_)
                                : std::nullopt),
        seq_modulo_(fmt_->sequence ? fmt_->sequence->modulo : 0),
        port_(strand_),
        stall_timer_(strand_),
        reconnect_timer_(strand_),
        command_timer_(strand_),
        hold_timer_(strand_),
        rate_timer_(strand_),
        buf_(options.read_buffer_bytes > 0 ? options.read_buffer_bytes : 4096),
        backoff_(options.reconnect_min) {}

  ~SerialGyroscope() override {
    alive_.reset();
    boost::system::error_code ignored;
    port_.close(ignored);
    stall_timer_.cancel();
    reconnect_timer_.cancel();
    command_timer_.cancel();
    hold_timer_.cancel();
    rate_timer_.cancel();
    if (given_fd_ != -1) ::close(given_fd_);
  }

  State state() const noexcept override { return state_; }
  kvh::LinkConfig link_config() const noexcept override { return opt_.link; }
  GyroCounters counters() const noexcept override {
    GyroCounters c = counters_;
    c.parser = parser_.counters();
    return c;
  }
  void subscribe_samples(SampleSink sink) override { on_sample_ = std::move(sink); }
  void subscribe_events(EventSink sink) override { on_event_ = std::move(sink); }

  void async_configure(Done done) override {
    if (state_ != State::unconfigured) return complete(std::move(done), {});
    if (const auto ec = open_port()) return complete(std::move(done), ec);
    state_ = State::inactive;
    if (opt_.rate_check == GyroOptions::RateCheck::off) return start_stream(std::move(done));
    // From the first frame after the configuration on, frames are timed, not delivered, until
    // the rate is known (an activate meanwhile waits for it).
    measuring_ = true;
    meter_.reset();
    counters_.rate = RateMeasurement{};
    start_stream([this, done = std::move(done)](std::error_code ec) mutable {
      if (ec || !measuring_) {
        measuring_ = false;
        return done(ec ? ec : make_error_code(errc::disconnected));
      }
      measure_done_ = std::move(done);
      arm_rate_deadline();
      check_measurement();
    });
  }

  void async_activate(Done done) override {
    if (state_ == State::unconfigured)
      return complete(std::move(done), make_error_code(errc::not_active));
    state_ = State::active;
    complete(std::move(done), {});
  }

  void async_deactivate(Done done) override {
    if (state_ == State::active) state_ = State::inactive;
    complete(std::move(done), {});
  }

  void async_close(Done done) override {
    release_held();
    state_ = State::unconfigured;
    reconnect_timer_.cancel();
    measuring_ = false;
    rate_timer_.cancel();
    if (measure_done_)
      complete(std::exchange(measure_done_, nullptr), make_error_code(errc::operation_aborted));
    close_port();
    complete(std::move(done), {});
  }

 private:
  template <class Fn>
  auto guarded(Fn fn) {
    return alive_.guard(std::move(fn));
  }

  void complete(Done done, std::error_code ec) {
    if (!done) return;
    asio::post(strand_, guarded([done = std::move(done), ec] { done(ec); }));
  }

  void emit(GyroEvent e) {
    e.at = Clock::now();
    if (on_event_) on_event_(e);
  }

  // ---- port --------------------------------------------------------------------------------

  std::error_code open_port() {
    int fd = -1;
    if (endpoint_) {
      bool via_termios = false;
      if (const auto ec = OpenPort::open(*endpoint_, sp_, via_termios)) return ec;
      fd = sp_.release_fd();
    } else {
      if (given_fd_ == -1) return make_error_code(errc::disconnected);  // an fd link is single-use
      fd = std::exchange(given_fd_, -1);
    }
    boost::system::error_code ec;
    port_.assign(fd, ec);
    if (!ec) port_.non_blocking(true, ec);
    if (ec) {
      ::close(fd);
      sp_.close();
      return to_std(ec);
    }
    connected_ = true;
    ++generation_;
    last_activity_ = Clock::now();
    return {};
  }

  void close_port() {
    connected_ = false;
    ++generation_;  // completions of the old descriptor's reads are stale
    boost::system::error_code ignored;
    port_.close(ignored);
    sp_.close();
    stall_timer_.cancel();
    command_timer_.cancel();
    commanding_ = false;
  }

  // Starts reading; runs the configuration first when asked to. `done` (may be empty) gets the
  // configuration's outcome.
  void start_stream(Done done) {
    parser_.restart_stream();
    stalled_ = false;
    release_held();  // a new connection: what was held goes out as it is
    start_read();
    arm_stall();
    if (opt_.configure && codec_) {
      run_config(std::move(done));
    } else {
      complete(std::move(done), {});
    }
  }

  void start_read() {
    port_.async_read_some(
        asio::buffer(buf_),
        guarded([this, gen = generation_](boost::system::error_code ec, std::size_t n) {
          if (gen != generation_) return;
          if (ec == asio::error::operation_aborted) return;
          if (ec) return unplugged(to_std(ec), "read failed");
          ++counters_.read_calls;
          const auto now = Clock::now();
          const std::span<const std::uint8_t> bytes(buf_.data(), n);
          if (commanding_)
            on_command_bytes(bytes, now);
          else
            feed_frames(bytes, now, /*filled=*/n == buf_.size());
          if (gen == generation_) start_read();
        }));
  }

  // `filled`: the read took all the buffer could hold, so its last frame may be an old one.
  void feed_frames(std::span<const std::uint8_t> bytes, Timestamp now, bool filled) {
    frames_in_read_ = 0;
    parser_.feed(bytes, now, [this](const devices::FrameSample& s) { on_frame(s); });
    if (holding_ && !held_.empty()) {
      ++held_reads_;
      const double fps = parser_.config().rate_hz * speed();
      const double made = Seconds(held_.back().arrival - stall_last_frame_).count() * fps;
      held_min_estimate_ =
          std::min(held_min_estimate_, made - static_cast<double>(held_.size()));
      if ((now - held_.front().arrival >= hold_window() && held_reads_ >= 2) ||
          held_.size() >= kMaxHeld)
        release_held();
    }
    if (!measuring_ || frames_in_read_ == 0 || commanding_) return;
    if (!filled) meter_.add(last_index_in_read_, now);
    if (measure_done_) check_measurement();
  }

  void on_frame(const devices::FrameSample& s) {
    const double rate_hz = parser_.config().rate_hz;
    // Device time can count a stall's lost frames only from a frame of this stream that came
    // before the stall: not for a stall before the first frame (no reference; last_frame_ is
    // the clock's epoch), nor for one that ends with the first frame after a replug (the gap
    // below counts the outage).
    const bool stall_timed = have_frame_ && !gap_pending_;
    if (gap_pending_) {
      gap_pending_ = false;
      // The 7-bit sequence alone cannot span an outage (it wraps every 128 frames) and the
      // arrival times alone carry the host's jitter: estimate from time, then snap to the count
      // the sequence gives modulo 128 (exact while the time estimate is within 64 frames).
      const double estimate = std::max(
          0.0, std::round(Seconds(s.arrival - gap_start_).count() * speed() * rate_hz) - 1.0);
      // Without a sequence counter only the time estimate counts.
      const std::uint64_t mod = seq_modulo_;
      const double by_seq =
          mod == 0 ? 0.0
                   : static_cast<double>((s.sequence % mod + 2 * mod - last_seq_ % mod - 1) % mod);
      const double wraps =
          mod == 0 ? 0.0 : std::max(0.0, std::round((estimate - by_seq) / static_cast<double>(mod)));
      const auto missed = mod == 0 ? static_cast<std::uint64_t>(estimate)
                                   : static_cast<std::uint64_t>(by_seq + wraps * static_cast<double>(mod));
      gap_offset_ += missed;
      counters_.gap_frames += missed;
      GyroEvent e;
      e.kind = Kind::gap;
      e.start = gap_start_;
      e.end = s.arrival;
      e.frames_missed = missed;
      e.detail = "unplug";
      emit(e);
    }
    if (stalled_) {
      // The first frame after a stall: how many frames the stall lost is only known once the
      // stream has caught up (release_held). Until then the frames are held, not delivered.
      stalled_ = false;
      holding_ = true;
      held_.clear();
      held_by_seq_ = 0;
      held_reads_ = 0;
      held_min_estimate_ = std::numeric_limits<double>::infinity();
      stall_last_frame_ = last_frame_;
      // While the rate is measured the parser's rate is only the assumed one: device time
      // cannot count frames then (a bursty 100 Hz stream read at an assumed 1 kHz read as 683 Hz).
      stall_timed_ = stall_timed && !measuring_;
      // Released by the reads that follow, or by this timer when no more come.
      hold_timer_.expires_after(hold_window());
      hold_timer_.async_wait(guarded([this, gen = generation_](boost::system::error_code ec) {
        if (!ec && gen == generation_) release_held();
      }));
    }
    last_frame_ = s.arrival;
    last_seq_ = s.sequence;
    last_activity_ = s.arrival;
    have_frame_ = true;
    confirms_ = 0;
    ++frames_in_read_;
    last_index_in_read_ = s.device_index + gap_offset_;
    if (holding_) {
      held_.push_back(s);
      held_by_seq_ += s.missed_before;
      return;
    }
    deliver(s, rate_hz);
  }

  void deliver(const devices::FrameSample& s, double rate_hz) {
    // While the rate is measured (rate_check) nothing is delivered.
    if (measuring_ || state_ != State::active || !on_sample_) return;
    GyroReading r = detail::to_reading(s, opt_.rate_channel);
    r.device_index = s.device_index + gap_offset_;
    r.device_time = Seconds(static_cast<double>(r.device_index) / rate_hz);
    ++counters_.delivered;
    on_sample_(r);
  }

  // ---- how many frames a stall lost --------------------------------------------------------
  //
  // The sequence counter gives a stall's lost frames modulo 128 only. Device time gives the
  // rest: the last frame before the stall came on time (the stall came after it), so from it to
  // a frame that also came on time the device made (their arrival difference) x rate x speed
  // frames, and those not received were lost. A frame of a backlog came late: the estimate over
  // it is too high, and falls as the backlog drains (frames received faster than they are
  // made) until the stream has caught up. So the frames after a stall are held for kHoldWindow
  // (and at least two reads; the tty layer gives no reliable "nothing more waiting"), the
  // estimate is taken after every read, and its minimum counts: a backlog is never taken for a
  // loss. It snaps to the sequence's count modulo 128, so it is exact while the host's and the
  // device's jitter stay under 64 frame periods; above kMaxTimedFramesPerSecond (1 kHz at
  // --speed 100: 64 periods are 0.64 ms, and an accelerated mock running behind would read as
  // a loss) only the sequence counts.

  static constexpr std::size_t kMaxHeld = 1 << 16;
  static constexpr double kMaxTimedFramesPerSecond = 3200.0;
  static constexpr std::chrono::milliseconds kHoldWindow{50};
  /// kHoldWindow, but less than half the stall timeout (the next stall is not held up).
  [[nodiscard]] Clock::duration hold_window() const {
    return std::min<Clock::duration>(kHoldWindow, opt_.effective_stall_timeout() / 2);
  }

  void release_held() {
    if (!holding_) return;
    holding_ = false;
    hold_timer_.cancel();
    const double rate_hz = parser_.config().rate_hz;
    const double fps = rate_hz * speed();
    std::uint64_t extra = 0;
    if (stall_timed_ && !measuring_ && std::isfinite(held_min_estimate_) && fps > 0.0 &&
        fps <= kMaxTimedFramesPerSecond && seq_modulo_ > 0) {
      const double mod = static_cast<double>(seq_modulo_);
      const double wraps =
          std::round((held_min_estimate_ - static_cast<double>(held_by_seq_)) / mod);
      if (wraps >= 1.0) extra = static_cast<std::uint64_t>(wraps) * seq_modulo_;
    }
    // The wraps were lost at the stall: before the first frame after it.
    gap_offset_ += extra;
    counters_.gap_frames += extra;
    GyroEvent e;
    e.kind = Kind::stall_cleared;
    e.start = stall_last_frame_;
    e.end = held_.empty() ? Clock::now() : held_.front().arrival;
    e.frames_missed = (held_.empty() ? 0 : held_.front().missed_before) + extra;
    if (extra > 0)
      e.detail = std::to_string(extra) + " frames more than the sequence counter shows (it " +
                 "wraps every " + std::to_string(seq_modulo_) + "), by device time";
    emit(e);
    auto frames = std::move(held_);
    held_.clear();
    for (const auto& f : frames) deliver(f, rate_hz);
    frames.clear();
    if (held_.capacity() == 0) held_ = std::move(frames);  // keep the capacity
  }

  // ---- faults ------------------------------------------------------------------------------

  void arm_stall(std::optional<Timestamp> at = std::nullopt) {
    // One timer for the whole stream, moved forward only when it fires (re-arming it per frame
    // would cost a cancel and a wait at 10 kHz). The handler checks the deadline against the clock
    // (async_tcp_client): a frame since the wait was armed pushes the deadline on.
    stall_timer_.expires_at(at ? *at : last_activity_ + opt_.effective_stall_timeout());
    stall_timer_.async_wait(guarded([this, gen = generation_](boost::system::error_code ec) {
      if (ec || gen != generation_ || !connected_) return;
      const auto now = Clock::now();
      const auto deadline = last_activity_ + opt_.effective_stall_timeout();
      if (deadline > now) return arm_stall();
      if (endpoint_ && ::access(endpoint_->port.c_str(), F_OK) != 0)
        return unplugged(std::make_error_code(std::errc::no_such_device), "port path vanished");
      // Confirm before declaring: a host that did not run this process for a while (a loaded
      // machine, SIGSTOP) finds its deadline passed and the frames of that time waiting, already
      // read by the reactor and queued behind this handler, or still in the port's buffer. One
      // short wait lets the queued reads run first; bytes still in the buffer earn another.
      boost::system::error_code aec;
      asio::posix::descriptor_base::bytes_readable readable(true);  // FIONREAD
      port_.io_control(readable, aec);
      const std::size_t pending = aec ? 0 : readable.get();
      if (!stalled_ && !commanding_ && confirms_ < kMaxConfirms &&
          (confirms_ == 0 || pending > 0)) {
        ++confirms_;
        return arm_stall(now + kConfirmWait);
      }
      if (!stalled_ && !commanding_) {
        release_held();  // frames held after the last stall go out before this one
        stalled_ = true;
        ++counters_.stalls;
        GyroEvent e;
        e.kind = Kind::stall;
        e.start = have_frame_ ? last_frame_ : last_activity_;
        e.error = make_error_code(errc::stalled);
        emit(e);
      }
      confirms_ = 0;
      last_activity_ = Clock::now();  // check again (path, recovery) one timeout later
      arm_stall();
    }));
  }

  void unplugged(std::error_code ec, const char* what) {
    if (!connected_) return;
    release_held();
    const bool was_commanding = commanding_;
    close_port();
    ++counters_.unplugs;
    if (have_frame_) {
      gap_pending_ = true;
      gap_start_ = last_frame_;
    }
    GyroEvent e;
    e.kind = Kind::link_down;
    e.start = last_frame_;
    e.error = ec;
    e.detail = what;
    emit(e);
    if (was_commanding) {
      const bool initial = initial_config_;
      finish_config(ec);
      if (initial) return;  // configure failed: a setup error, not an outage to ride out
    }
    if (endpoint_ && state_ != State::unconfigured) schedule_reconnect();
  }

  void schedule_reconnect() {
    reconnect_timer_.expires_after(backoff_);
    reconnect_timer_.async_wait(guarded([this](boost::system::error_code ec) {
      if (ec || state_ == State::unconfigured || connected_) return;
      if (open_port()) {
        backoff_ = std::min(backoff_ * 2, opt_.reconnect_max);
        return schedule_reconnect();
      }
      backoff_ = opt_.reconnect_min;
      ++counters_.reconnects;
      GyroEvent e;
      e.kind = Kind::link_up;
      e.detail = endpoint_->port;
      emit(e);
      start_stream(nullptr);
    }));
  }

  // ---- data rate check at connect (docs/drivers.md, "Checking the data rate") ------------

  [[nodiscard]] double speed() const noexcept {
    return opt_.device_speed > 0.0 && std::isfinite(opt_.device_speed) ? opt_.device_speed : 1.0;
  }

  void arm_rate_deadline() {
    // Slow streams need longer than the window for enough frames: ten periods of the assumed
    // rate, at least 2 s, after it.
    const double assumed = opt_.link.rate_hz > 0 ? opt_.link.rate_hz : 1.0;
    const double extra_s = std::max(2.0, 10.0 / (assumed * speed()));
    rate_timer_.expires_after(opt_.rate_window + std::chrono::duration_cast<Clock::duration>(
                                                     std::chrono::duration<double>(extra_s)));
    rate_timer_.async_wait(guarded([this](boost::system::error_code ec) {
      if (ec || !measure_done_) return;
      if (meter_.rate_hz() && meter_.frames() > 0) return finish_measurement();
      end_measurement(make_error_code(errc::timeout));
    }));
  }

  void check_measurement() {
    if (meter_.span() >= opt_.rate_window && meter_.points() >= 10 && meter_.frames() >= 5 &&
        meter_.rate_hz())
      finish_measurement();
  }

  void finish_measurement() {
    RateMeasurement& m = counters_.rate;
    m.measured_hz = meter_.rate_hz().value_or(0.0) / speed();
    m.assumed_hz = parser_.config().rate_hz;
    std::error_code ec;
    if (opt_.rate_check == GyroOptions::RateCheck::adopt) {
      opt_.link.rate_hz = adopted_rate(fmt_->rate, m.measured_hz);
      parser_.set_config(frame_config(*fmt_, opt_.link));
      parser_.mark_suspect(0);  // the device did not change: its frames are as good as before
      m.adopted = true;
    } else if (m.deviation() > opt_.rate_tolerance) {
      ec = make_error_code(errc::rate_mismatch);
    }
    end_measurement(ec);
  }

  // Completes configure: on an error the port is closed again (a setup failure).
  void end_measurement(std::error_code ec) {
    measuring_ = false;
    rate_timer_.cancel();
    RateMeasurement& m = counters_.rate;
    if (m.assumed_hz == 0.0) m.assumed_hz = parser_.config().rate_hz;
    m.speed = speed();
    m.frames = meter_.frames();
    m.span = Seconds(meter_.span().count());
    m.parser_at_end = parser_.counters();
    if (ec) {
      state_ = State::unconfigured;
      close_port();
    }
    complete(std::exchange(measure_done_, nullptr), ec);
  }

  // ---- configuration at connect ----------------------------------------------------------

  void run_config(Done done) {
    steps_.clear();
    for (auto& [name, value] : codec_->configure_sets(frame_config(*fmt_, opt_.link)))
      steps_.push_back({name, value, name == fmt_->rate.command});
    step_ = 0;
    initial_config_ = static_cast<bool>(done);
    config_done_ = std::move(done);
    commanding_ = true;
    replies_->clear();
    send_step();
  }

  void send_step() {
    out_ = codec_->set(steps_[step_].name, steps_[step_].value);
    const auto gen = generation_;
    asio::async_write(port_, asio::buffer(out_),
                      guarded([this, gen](boost::system::error_code ec, std::size_t) {
                        if (gen != generation_ || !commanding_) return;
                        if (ec) finish_config(to_std(ec));
                      }));
    command_timer_.expires_after(opt_.command_timeout);
    command_timer_.async_wait(guarded([this, gen, step = step_](boost::system::error_code ec) {
      if (ec || gen != generation_ || !commanding_ || step != step_) return;
      failed_detail_ = "no echo to " + trimmed(codec_->set(steps_[step_].name, steps_[step_].value));
      finish_config(make_error_code(errc::timeout));
    }));
  }

  void on_command_bytes(std::span<const std::uint8_t> bytes, Timestamp now) {
    std::vector<std::uint8_t> rest;
    std::error_code failure;
    bool finished = false;
    replies_->feed_until(
        bytes,
        [&](const desc::Reply& r) {
          if (const auto* err = std::get_if<desc::ErrorReply>(&r)) {
            failed_detail_ = trimmed(codec_->error(err->what));
            failure = make_error_code(errc::rejected);
            return true;
          }
          const auto* echo = std::get_if<desc::Echo>(&r);
          if (echo == nullptr || echo->name != steps_[step_].name) return false;
          if (!steps_[step_].matches(*echo)) {
            failed_detail_ = "echo " + trimmed(codec_->echo(echo->name, echo->value));
            failure = make_error_code(errc::not_confirmed);
            return true;
          }
          if (++step_ < steps_.size()) {
            send_step();
            return false;
          }
          finished = true;
          return true;
        },
        rest);
    if (failure) return finish_config(failure);
    if (!finished) return;
    finish_config({});
    // The stream resumed right after config,0's echo (not a read end of its own for the meter).
    if (!rest.empty()) feed_frames(rest, now, /*filled=*/true);
  }

  void finish_config(std::error_code ec) {
    if (!commanding_ && !config_done_) return;
    commanding_ = false;
    const bool initial = std::exchange(initial_config_, false);
    command_timer_.cancel();
    last_activity_ = Clock::now();
    GyroEvent e;
    if (!ec) {
      // Flags the first frames after the change suspect.
      parser_.set_config(frame_config(*fmt_, opt_.link));
      e.kind = Kind::configured;
      // The settings sent ("dr,1000 rotfmt,delta tempunits,C_100"), without enter and leave.
      for (const auto& st : steps_) {
        if (fmt_->commands->enter && st.name == fmt_->commands->enter->first) continue;
        if (fmt_->commands->leave && st.name == fmt_->commands->leave->first) continue;
        e.detail.append(e.detail.empty() ? "" : " ").append(st.name + "," + st.value);
      }
    } else {
      e.kind = Kind::config_failed;
      e.error = ec;
      e.detail = failed_detail_;
      if (connected_ && codec_ && fmt_->commands->leave) {
        // Best effort: do not leave the device in configuration mode (no output at all).
        out_ = codec_->set(fmt_->commands->leave->first, fmt_->commands->leave->second);
        asio::async_write(port_, asio::buffer(out_),
                          guarded([](boost::system::error_code, std::size_t) {}));
      }
    }
    emit(e);
    if (config_done_) {
      // A failed configuration at configure time is a setup failure: the port is closed again.
      if (ec && initial) {
        state_ = State::unconfigured;
        close_port();
      }
      complete(std::exchange(config_done_, nullptr), ec);
    }
  }

  asio::strand<asio::io_context::executor_type> strand_;
  std::optional<GyroEndpoint> endpoint_;
  int given_fd_ = -1;
  GyroOptions opt_;
  std::shared_ptr<const devices::FrameFormat> fmt_;
  desc::FrameParser parser_;
  std::optional<desc::CommandCodec> codec_;  // when the description has commands
  std::optional<desc::ReplyParser> replies_;
  std::uint64_t seq_modulo_ = 0;  // the sequence counter's wrap; 0: the frame has none
  OpenPort sp_;
  asio::posix::stream_descriptor port_;
  asio::steady_timer stall_timer_;
  asio::steady_timer reconnect_timer_;
  asio::steady_timer command_timer_;
  asio::steady_timer hold_timer_;
  asio::steady_timer rate_timer_;
  std::vector<std::uint8_t> buf_;
  std::string out_;
  AliveToken alive_;

  State state_ = State::unconfigured;
  bool connected_ = false;
  bool commanding_ = false;
  bool stalled_ = false;
  bool have_frame_ = false;
  bool gap_pending_ = false;
  static constexpr int kMaxConfirms = 3;
  static constexpr std::chrono::milliseconds kConfirmWait{5};
  int confirms_ = 0;  // short waits before declaring the current stall
  bool holding_ = false;  // frames after a stall, until the stream has caught up
  std::vector<devices::FrameSample> held_;
  std::uint64_t held_by_seq_ = 0;  // lost frames the sequence shows among them
  std::uint64_t held_reads_ = 0;
  double held_min_estimate_ = 0.0;  // frames lost by device time, the least after any read
  Timestamp stall_last_frame_{};   // arrival of the last frame before the stall
  bool stall_timed_ = false;       // stall_last_frame_ is a frame of this stream (see on_frame)
  bool measuring_ = false;  // timing the first frames (rate_check): nothing is delivered
  RateMeter meter_;
  Done measure_done_;  // configure's completion, once the rate is known
  std::size_t frames_in_read_ = 0;
  std::uint64_t last_index_in_read_ = 0;
  unsigned generation_ = 0;
  Timestamp last_frame_{};
  std::uint64_t last_seq_ = 0;
  Timestamp last_activity_{};
  Timestamp gap_start_{};
  std::uint64_t gap_offset_ = 0;
  std::chrono::milliseconds backoff_;
  std::vector<Step> steps_;
  std::size_t step_ = 0;
  Done config_done_;
  bool initial_config_ = false;  // the configuration of async_configure (not of a reconnect)
  std::string failed_detail_;
  GyroCounters counters_;
  SampleSink on_sample_;
  EventSink on_event_;
};

}  // namespace

std::unique_ptr<Gyroscope> make_serial_gyroscope(asio::io_context& io, GyroEndpoint endpoint,
                                                 GyroOptions options) {
  return std::make_unique<SerialGyroscope>(io, std::move(endpoint), -1, options);
}

std::unique_ptr<Gyroscope> make_fd_gyroscope(asio::io_context& io, int fd, GyroOptions options) {
  return std::make_unique<SerialGyroscope>(io, std::nullopt, fd, options);
}

}  // namespace fogrig::drivers
