// The Runner's device sequences (runner_impl.hpp): connect and configure, the devices'
// events fed to the step machine, pause and resume, the signals, the safe stop (STOP_ALL, read
// back until no axis moves, e-stop when it does not), closing and finishing, live progress.
#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdio>

#include "runner_impl.hpp"

namespace fogrig::rig {

namespace {

std::string hz_text(double hz) {
  char b[32];
  std::snprintf(b, sizeof b, "%g Hz", hz);
  return b;
}

}  // namespace

void Runner::Impl::connect() {
  const auto& tl = plan_.devices.table;
  std::vector<Op> ops;
  ops.push_back([this](auto d) {
    stage_ = "gyro " + plan_.devices.gyro.port;
    gyro_.async_configure([this, d = std::move(d)](std::error_code ec) {
      // The driver timed the first frames (docs/drivers.md, "Checking the data rate"): say
      // both rates. Nothing has been recorded or moved yet.
      const auto& m = gyro_.counters().rate;
      if (ec == errc::rate_mismatch)
        stage_ += " (it sends frames at " + m.describe() + ", the plan's rate_hz is " +
                  hz_text(rate_hz_) + ": fix rate_hz, or set the device's rate)";
      else if (ec == errc::timeout && !m.measured())
        stage_ += " (too few frames to measure its data rate: is it sending?)";
      d(ec);
    });
  });
  ops.push_back([this](auto d) {
    rec_.event("connect", Severity::info, "gyro configured; connecting to the table");
    stage_ = "table " + table_endpoint(plan_.devices.table).describe();
    table_.async_configure(std::move(d));
  });
  ops.push_back([this](auto d) {
    table_connected_ = true;
    stage_ += " (activate: remote control)";
    table_.async_activate(std::move(d));
  });
  for (const int a : axes_) {
    const auto& L = plan_.axis_limits(a);
    tt::AxisLimits lim;
    lim.rate_dps = L.max_rate_dps;
    lim.accel_dps2 = L.max_accel_dps2;
    // A table whose description gives its own limits: the profile's are at most those (plan
    // check says so, docs/plans.md "Devices").
    if (const auto& map = tl.map) {
      const auto& caps = map->capabilities[static_cast<std::size_t>(a - 1)];
      if (caps.rate_max_dps) lim.rate_dps = std::min(lim.rate_dps, *caps.rate_max_dps);
      if (caps.accel_max_dps2) lim.accel_dps2 = std::min(lim.accel_dps2, *caps.accel_max_dps2);
    }
    if (L.cable_wrap_deg) {
      lim.position_low_deg = L.cable_wrap_deg->first;
      lim.position_high_deg = L.cable_wrap_deg->second;
      lim.position_limits_active = true;
    }
    tt::AxisTolerances tol;
    tol.at_rate_tol_dps = tl.at_rate_tolerance_dps;
    tol.in_position_tol_deg = tl.in_position_tolerance_deg;
    tol.settle_ms =
        static_cast<std::uint16_t>(std::clamp<long long>(tl.settle_time.count(), 0, 65535));
    ops.push_back([this, a, lim](auto d) { table_.async_set_limits(a, lim, std::move(d)); });
    ops.push_back([this, a, tol](auto d) { table_.async_set_tolerances(a, tol, std::move(d)); });
  }
  add_enable_ops(ops);
  // A table whose description has no watchdog register cannot be given one (plan check notes it).
  if (!tl.map || tl.map->command(devices::CommandKind::watchdog) != nullptr)
    ops.push_back(
        [this](auto d) { table_.async_set_watchdog(plan_.devices.table.watchdog, std::move(d)); });
  ops.push_back([this](auto d) {
    stage_ = "gyro " + plan_.devices.gyro.port + " (start streaming)";
    gyro_.async_activate(std::move(d));
  });
  auto self = shared_from_this();
  chain(std::move(ops), [self](std::error_code ec) {
    if (self->m_.stopping()) return;
    if (ec)
      return self->run(self->m_.finish(RunStatus::aborted,
                                       "connect failed: " + self->stage_ + ": " + ec.message()));
    self->run(self->m_.connected());
  });
}

void Runner::Impl::add_enable_ops(std::vector<Op>& ops) {
  for (const int a : axes_) {
    ops.push_back([this, a](auto d) { table_.async_enable(a, false, std::move(d)); });
    ops.push_back([this, a](auto d) { table_.async_enable(a, true, std::move(d)); });
  }
}

void Runner::Impl::on_gyro_event(const drivers::GyroEvent& e) {
  using GK = drivers::GyroEvent::Kind;
  const std::string what = "gyro " + std::string(drivers::to_string(e.kind)) +
                           (e.error ? " (" + e.error.message() + ")" : "") +
                           (e.detail.empty() ? "" : ": " + e.detail);
  switch (e.kind) {
    case GK::stall:
      // Not an interruption yet: how it ends decides (on_sample, stall_watch.hpp).
      ++stalls_;
      stalls_watch_.open(e.start != Timestamp{} ? e.start
                         : have_device_index_   ? last_sample_at_
                                                : Clock::now());
      break;
    case GK::stall_cleared:
      // The frame that ended it comes next, to on_sample; without a sample stream (the gyro
      // not active yet) the stall ends here.
      if (gyro_.state() != drivers::Gyroscope::State::active) stalls_watch_.close();
      run(m_.clear(Cause::gyro_stall));
      break;
    case GK::link_down:
      ++unplugs_;
      stalls_watch_.close();  // the unplug interlock takes over
      gyro_link_up_ = false;
      rec_.event("unplug", Severity::error, what);
      run(m_.trip(Cause::gyro_unplug, plan_.interlocks.gyro_unplug, "gyro unplugged: " + what));
      break;
    case GK::link_up:
      gyro_link_up_ = true;
      rec_.event("reconnect", Severity::info, what);
      break;
    case GK::gap:
      rec_.event("gap", Severity::warning,
                 what + ", " + std::to_string(e.frames_missed) + " frames missed");
      break;
    case GK::configured:
      rec_.event("info", Severity::info, what);
      break;
    case GK::config_failed:
      rec_.event("fault", Severity::error, what);
      break;
  }
}

void Runner::Impl::on_table_event(const drivers::TableEvent& e) {
  using TK = drivers::TableEvent::Kind;
  const std::string what = "table " + drivers::describe(e);
  switch (e.kind) {
    case TK::at_rate:
    case TK::in_position:
    case TK::fault_cleared:
    case TK::link_up:
      rec_.event(e.kind == TK::link_up ? "reconnect" : "table", Severity::info, what);
      if (e.kind == TK::link_up) run(m_.clear(Cause::link_loss));
      break;
    case TK::reject:
    case TK::limit_high:
    case TK::limit_low:
      rec_.event("reject", Severity::warning, what);
      break;
    case TK::fault:
    case TK::estop:
    case TK::watchdog:
      rec_.event("fault", Severity::error, what);
      run(m_.trip(Cause::table_fault, plan_.interlocks.table_fault, what));
      break;
    case TK::link_down:
      rec_.event("link", Severity::error, what);
      run(m_.trip(Cause::link_loss, plan_.interlocks.link_loss, what));
      break;
    case TK::safety_stop:
      rec_.event("safety_stop", e.confirmed ? Severity::warning : Severity::error, what);
      break;
    case TK::driver_error:
      ++table_errors_;
      rec_.event("fault", Severity::warning, what);
      break;
  }
}

void Runner::Impl::pause(Cause cause, Seconds timeout) {
  auto self = shared_from_this();
  table_.async_stop_all([self](std::error_code ec) {
    if (ec)
      self->rec_.event(
          "stop", Severity::error,
          "stop while pausing not confirmed (" + ec.message() + "); the table's watchdog stops it");
  });
  pause_timer_.expires_after(timeout_wall(timeout));
  std::weak_ptr<Impl> w = weak_from_this();
  pause_timer_.async_wait([w](boost::system::error_code ec) {
    auto s = w.lock();
    if (s && !ec) s->run(s->m_.pause_timed_out());
  });
  if (cause == Cause::table_fault) try_fault_reset();
}

void Runner::Impl::try_fault_reset() {
  std::weak_ptr<Impl> w = weak_from_this();
  stop_timer_.expires_after(std::chrono::seconds(1));
  stop_timer_.async_wait([w](boost::system::error_code ec) {
    auto s = w.lock();
    if (!s || ec || !s->m_.paused_on(Cause::table_fault)) return;
    std::vector<Op> ops;
    if (s->table_.state() != drivers::Turntable::State::active)
      ops.push_back([t = &s->table_](auto d) { t->async_activate(std::move(d)); });
    ops.push_back([t = &s->table_](auto d) { t->async_fault_reset(std::move(d)); });
    s->chain(std::move(ops), [w](std::error_code) {
      if (auto s2 = w.lock()) s2->try_fault_reset();
    });
  });
}

void Runner::Impl::resume() {
  pause_timer_.cancel();
  stop_timer_.cancel();
  std::vector<Op> ops;
  if (table_.state() != drivers::Turntable::State::active) {
    ops.push_back([this](auto d) { table_.async_activate(std::move(d)); });
    ops.push_back(
        [this](auto d) { table_.async_set_watchdog(plan_.devices.table.watchdog, std::move(d)); });
  }
  add_enable_ops(ops);
  auto self = shared_from_this();
  chain(std::move(ops), [self](std::error_code ec) {
    self->run(self->m_.resumed(ec ? ec.message() : std::string()));
  });
}

void Runner::Impl::wait_signal() {
  std::weak_ptr<Impl> w = weak_from_this();
  signals_.async_wait([w](boost::system::error_code ec, int sig) {
    auto s = w.lock();
    if (!s || ec) return;
    const std::string name = sig == SIGINT ? "SIGINT (Ctrl-C)" : "SIGTERM";
    if (s->m_.stopping()) {
      s->rec_.event("user", Severity::warning, name + " while stopping: the table stop continues");
    } else {
      s->rec_.event("user", Severity::warning, "interrupted by " + name);
      s->run(s->m_.finish(RunStatus::aborted, "interrupted by " + name));
    }
    s->wait_signal();
  });
}

void Runner::Impl::finish(RunStatus status, const std::string& reason) {
  status_ = status;
  reason_ = reason;
  step_timer_.cancel();
  pause_timer_.cancel();
  stop_timer_.cancel();
  stalls_watch_.close();
  publish_progress();
  stop_table();
}

void Runner::Impl::stop_table() {
  auto self = shared_from_this();
  if (table_.state() == drivers::Turntable::State::unconfigured) {
    rec_.event("stop", Severity::info, "table was never configured: nothing to stop");
    return close_devices();
  }
  table_.async_stop_all([self](std::error_code ec) {
    if (ec) {
      self->rec_.event("stop", Severity::error,
                       "STOP_ALL not confirmed (" + ec.message() + "); the table's watchdog (" +
                           std::to_string(self->plan_.devices.table.watchdog.count()) +
                           " ms) stops it when heartbeats end");
      return self->close_devices();
    }
    // Longest ramp to rest at the limits, in device time, plus link margin.
    double ramp_s = 0.0;
    for (const int a : self->axes_) {
      const double acc = std::max(1e-3, self->plan_.axis_limits(a).max_accel_dps2);
      ramp_s = std::max(ramp_s, std::abs(self->table_.telemetry().axis(a).rate().value) / acc);
    }
    self->stop_deadline_ = Clock::now() +
                           std::chrono::duration_cast<Clock::duration>(Seconds(ramp_s * 1.5 + 2.0) /
                                                                       self->opt_.speed) +
                           std::chrono::seconds(5);
    self->verify_stopped();
  });
}

void Runner::Impl::verify_stopped() {
  auto self = shared_from_this();
  table_.async_read_telemetry([self](std::error_code ec, const drivers::TableTelemetry& t) {
    if (!ec && !t.any_moving()) {
      self->stop_verified_ = true;
      self->rec_.event("stop", Severity::info, "table stopped (read back: no axis moving)");
      return self->close_devices();
    }
    if (Clock::now() >= self->stop_deadline_) {
      self->rec_.event("stop", Severity::error,
                       ec ? "table stop could not be read back (" + ec.message() + ")"
                          : "table still moving at the end of the stop; e-stop sent");
      if (!ec) {
        self->table_.async_estop([self](std::error_code) { self->close_devices(); });
        return;
      }
      return self->close_devices();
    }
    self->stop_timer_.expires_after(std::chrono::milliseconds(20));
    self->stop_timer_.async_wait([self](boost::system::error_code e2) {
      if (!e2)
        self->verify_stopped();
      else
        self->close_devices();
    });
  });
}

void Runner::Impl::close_devices() {
  if (closing_) return;
  closing_ = true;
  std::vector<Op> ops;
  auto ignore = [](drivers::Turntable::Done d) {
    return [d = std::move(d)](std::error_code) { d({}); };
  };
  if (table_.state() == drivers::Turntable::State::active)
    ops.push_back([this, ignore](auto d) { table_.async_deactivate(ignore(std::move(d))); });
  if (table_.state() != drivers::Turntable::State::unconfigured)
    ops.push_back([this, ignore](auto d) { table_.async_close(ignore(std::move(d))); });
  if (gyro_.state() == drivers::Gyroscope::State::active)
    ops.push_back([this, ignore](auto d) { gyro_.async_deactivate(ignore(std::move(d))); });
  if (gyro_.state() != drivers::Gyroscope::State::unconfigured)
    ops.push_back([this, ignore](auto d) { gyro_.async_close(ignore(std::move(d))); });
  auto self = shared_from_this();
  chain(std::move(ops), [self](std::error_code) { self->finalize(); });
}

void Runner::Impl::finalize() {
  if (filters_started_) emit_filtered(pipeline_.finish());
  stalls_watch_.finish();
  if (rec_.rejected() && status_ == RunStatus::completed) {
    status_ = RunStatus::aborted;
    reason_ = "rows were rejected by the recorder";
  }
  const auto gc = gyro_.counters();
  RunRecording::Counters c;
  c.frames = gc.parser.frames;
  c.crc_errors = gc.parser.crc_errors;
  c.frames_lost = frames_lost_;
  c.stalls = stalls_;
  c.stalls_without_loss = stalls_watch_.quiet_stalls();
  c.gaps = gaps_;
  c.repeats = m_.repeats();
  c.unplugs = unplugs_;
  status_written_ = rec_.finish(c, status_, reason_);
  m_.done();
  finished_ = true;
  progress_timer_.cancel();
  boost::system::error_code ec;
  signals_.cancel(ec);

  RunOutcome out;
  out.run_id = run_id_;
  out.status = status_;
  out.reason = reason_;
  try {
    out.samples_stored = static_cast<std::uint64_t>(store_.run(run_id_).sample_count);
  } catch (...) {
    out.samples_stored = rec_.stats().committed_samples;
  }
  out.frames_lost = frames_lost_;
  const auto fs = rec_.stats();
  out.samples_not_stored = fs.rejected_samples;
  out.rows_not_stored = fs.rejected_rows - fs.rejected_samples;
  out.gaps = gaps_;
  out.stalls_without_loss = stalls_watch_.quiet_stalls();
  out.status_written = status_written_;
  out.steps_completed = m_.steps_completed();
  out.last_completed_step = m_.last_completed_step();
  out.wall_s = std::chrono::duration<double>(Clock::now() - t0_).count();
  out.table_stopped_verified = stop_verified_;
  out.table_connected = table_connected_;
  publish_counters();
  for (auto* k : opt_.sinks) k->on_run_finished(store::to_string(status_), reason_);
  detach();
  if (done_) {
    auto d = std::move(done_);
    d(out);
  }
}

void Runner::Impl::arm_progress() {
  std::weak_ptr<Impl> w = weak_from_this();
  progress_timer_.expires_after(opt_.progress_period);
  progress_timer_.async_wait([w](boost::system::error_code ec) {
    auto s = w.lock();
    if (!s || ec || s->m_.state() == RunState::done) return;
    s->publish_progress();
    s->rec_.check_queue(Clock::now());
    if (++s->ticks_ % 5 == 0) s->publish_counters();
    s->arm_progress();
  });
}

void Runner::Impl::publish_progress() {
  if (opt_.sinks.empty()) return;
  LiveProgress p;
  p.step_index = std::min(m_.step_index(), plan_.steps.empty() ? 0 : plan_.steps.size() - 1);
  p.step_count = plan_.steps.size();
  if (!plan_.steps.empty()) {
    p.step = plan::describe(plan_.steps[p.step_index]);
    p.axis = plan_.steps[p.step_index].axis;
  }
  p.phase = m_.progress_phase();
  p.commanded_dps = m_.commanded_dps();
  p.measured_dps = measured_dps_;
  const double in_step = static_cast<double>(rec_.next_index() - step_start_index_) / rate_hz_;
  if (p.step_index < timeline_.steps.size()) {
    p.step_left_s = std::max(0.0, timeline_.steps[p.step_index].duration.count() - in_step);
    p.run_left_s = timeline_.remaining(p.step_index, Seconds(in_step)).count();
    if (opt_.first_step > 0 && opt_.first_step < timeline_.steps.size())
      p.run_left_s = std::min(
          p.run_left_s, timeline_.total.count() - timeline_.steps[opt_.first_step].start.count());
  }
  if (m_.state() == RunState::done) p.run_left_s = p.step_left_s = 0.0;
  // Device time, as the samples' and events' (missed frames count).
  p.run_elapsed_s = rec_.device_elapsed_s();
  for (auto* k : opt_.sinks) k->on_progress(p);
}

void Runner::Impl::publish_counters() {
  if (opt_.sinks.empty()) return;
  const auto g = gyro_.counters();
  const auto st = rec_.stats();
  LiveCounters c;
  c.frames = g.parser.frames;
  c.crc_errors = g.parser.crc_errors;
  c.resync_bytes = g.parser.resync_bytes;
  c.seq_gaps = g.parser.seq_gaps;
  c.missed = frames_lost_;
  c.invalid = g.parser.invalid;
  c.samples_stored = st.committed_samples;
  c.store_queue_depth = st.queued_rows;
  c.store_queue_high_water = st.high_water_rows;
  c.table_polls = table_.telemetry().poll;
  c.table_errors = table_errors_;
  c.stalls = stalls_;
  c.unplugs = unplugs_;
  c.reconnects = g.reconnects;
  for (auto* k : opt_.sinks) k->on_counters(c);
}

}  // namespace fogrig::rig
