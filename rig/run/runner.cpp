// The Runner (runner.hpp) as the Asio shell of the step machine: its lifecycle, the machine's
// commands carried out, and the sample stream fed to it (runner_impl.hpp; the devices'
// sequences are runner_devices.cpp's).
#include <boost/asio/post.hpp>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <stdexcept>

#include "event_json.hpp"
#include "runner_impl.hpp"

namespace fogrig::rig {

using K = Command::Kind;

namespace {

double steady_s(Clock::time_point t) {
  return std::chrono::duration<double>(t.time_since_epoch()).count();
}

}  // namespace

Runner::Impl::Impl(asio::io_context& io, const plan::Plan& p, drivers::Turntable& table,
                   drivers::Gyroscope& gyro, store::RunStore& st, RunnerOptions o)
    : io_(io),
      plan_(p),
      table_(table),
      gyro_(gyro),
      store_(st),
      opt_(std::move(o)),
      timeline_(plan::compute_timeline(p)),
      rate_hz_(p.devices.gyro.link.rate_hz),
      pipeline_(p.filters, rate_hz_),
      m_(p, opt_.first_step),
      rec_(st, opt_.sinks),
      gate_(rate_hz_, opt_.speed),
      hints_(pipeline_, p),
      stalls_watch_(
          io, rec_, opt_.speed, p.interlocks.gap_max, opt_.long_stall_min_wall,
          [this](const std::string& msg) {
            run(m_.trip(Cause::gyro_stall, plan_.interlocks.gyro_stall, msg));
          },
          [this] { return m_.stopping(); }),
      step_timer_(io),
      pause_timer_(io),
      progress_timer_(io),
      stop_timer_(io),
      signals_(io) {
  if (opt_.speed <= 0.0 || !std::isfinite(opt_.speed))
    throw std::invalid_argument("runner: speed must be > 0");
  axes_ = table_axes(plan_);  // limits of axes the table lacks are ignored
}

store::RunId Runner::Impl::start(std::function<void(const RunOutcome&)> done) {
  done_ = std::move(done);
  store::NewRun nr;
  nr.plan_name = plan_.name;
  nr.plan_path = plan_.path;
  nr.plan_text = plan_.text;
  nr.profile_path = plan_.devices.profile_path;
  nr.profile_text = plan_.devices.profile_text;
  nr.campaign = plan_.campaign;
  nr.devices_json = plan::devices_json(plan_);
  nr.software_version = opt_.software_version;
  nr.git_revision = opt_.git_revision;
  nr.gyro_rate_hz = rate_hz_;
  nr.step_count = static_cast<std::int64_t>(plan_.steps.size());
  nr.resume_of = opt_.resume_of;
  for (const auto& f : plan_.filters)
    nr.filters.push_back({f.label, f.type, plan::params_json(f), "live", {}});
  run_id_ = store_.create_run(nr);
  t0_ = Clock::now();
  rec_.open(run_id_, pipeline_.labels(), opt_.recorder, t0_);

  LiveRunInfo info;
  info.run_id = run_id_;
  info.plan_name = plan_.name;
  info.campaign = plan_.campaign;
  info.filters = pipeline_.labels();
  info.gyro_rate_hz = rate_hz_;
  info.speed = opt_.speed;
  info.step_count = plan_.steps.size();
  // A resumption runs the remaining steps only (from rest: the step's start is close enough).
  info.expected_duration_s = timeline_.remaining(opt_.first_step, Seconds{0.0}).count();
  for (auto* s : opt_.sinks) s->on_run_started(info);

  std::string msg = "run " + std::to_string(run_id_) + " of plan '" + plan_.name + "' started";
  if (opt_.resume_of)
    msg += ", resuming run " + std::to_string(*opt_.resume_of) + " at step " +
           std::to_string(opt_.first_step + 1);
  if (opt_.speed != 1.0) msg += ", device speed x" + plan::format_number(opt_.speed);
  rec_.event("start", Severity::info, msg);

  std::weak_ptr<Impl> w = weak_from_this();
  gyro_.subscribe_samples([w](const drivers::GyroReading& r) {
    if (auto s = w.lock()) s->on_sample(r);
  });
  gyro_.subscribe_events([w](const drivers::GyroEvent& e) {
    if (auto s = w.lock()) s->on_gyro_event(e);
  });
  table_.subscribe_telemetry([w](const drivers::TableTelemetry& t) {
    if (auto s = w.lock()) s->on_telemetry(t);
  });
  table_.subscribe_events([w](const drivers::TableEvent& e) {
    if (auto s = w.lock()) s->on_table_event(e);
  });
  if (opt_.handle_signals) {
    signals_.add(SIGINT);
    signals_.add(SIGTERM);
    wait_signal();
  }
  arm_progress();
  connect();
  return run_id_;
}

void Runner::Impl::detach() noexcept {
  // The drivers outlive us: leave them without handlers that point here.
  try {
    gyro_.subscribe_samples([](const drivers::GyroReading&) {});
    gyro_.subscribe_events([](const drivers::GyroEvent&) {});
    table_.subscribe_telemetry([](const drivers::TableTelemetry&) {});
    table_.subscribe_events([](const drivers::TableEvent&) {});
  } catch (...) {
  }
  boost::system::error_code ec;
  signals_.cancel(ec);
}

Clock::duration Runner::Impl::timeout_wall(Seconds device) const {
  return device_to_wall(device, opt_.speed);
}

void Runner::Impl::chain(std::shared_ptr<std::vector<Op>> ops, std::size_t i,
                         drivers::Turntable::Done done) {
  if (i == ops->size()) return done({});
  auto self = shared_from_this();
  (*ops)[i]([self, ops, i, done = std::move(done)](std::error_code ec) mutable {
    if (ec) return done(ec);
    self->chain(ops, i + 1, std::move(done));
  });
}

void Runner::Impl::chain(std::vector<Op> ops, drivers::Turntable::Done done) {
  chain(std::make_shared<std::vector<Op>>(std::move(ops)), 0, std::move(done));
}

void Runner::Impl::run(const Commands& cs) {
  for (const auto& c : cs) execute(c);
}

void Runner::Impl::execute(const Command& c) {
  switch (c.kind) {
    case K::event:
      return rec_.event(c.event_kind, c.severity, c.message, c.details);
    case K::begin_segment:
      step_start_index_ = rec_.next_index();
      return rec_.begin_segment(c.segment);
    case K::dwell_start:
      return rec_.mark_dwell_start(c.sample);
    case K::dwell_end:
      return rec_.mark_dwell_end(c.sample);
    case K::end_segment:
      return rec_.end_segment(c.segment_status);
    case K::move:
      return move(c.step, c.generation);
    case K::arm_timeout:
      return arm_step_timeout(c.timeout, c.generation);
    case K::cancel_timeout:
      step_timer_.cancel();
      return;
    case K::gate:
      return gate_now();
    case K::confirm_hint:
      if (const auto e = hints_.confirm(position_now(), rec_.next_index() - 1))
        rec_.event("hint", Severity::info, e->message, e->details);
      return;
    case K::start_filters:
      filters_started_ = true;
      return;
    case K::next_step: {
      std::weak_ptr<Impl> w = weak_from_this();
      asio::post(io_, [w] {
        if (auto s = w.lock()) s->run(s->m_.start_step());
      });
      return;
    }
    case K::pause:
      return pause(c.cause, c.timeout);
    case K::resume:
      return resume();
    case K::finish:
      return finish(c.run_status, c.reason);
  }
}

TableView Runner::Impl::table_view(const drivers::TableTelemetry& t) const {
  TableView v;
  v.poll = t.poll;
  for (const int a : axes_) {
    const auto i = static_cast<std::size_t>(a);
    const auto ticket = table_.last_command(a);
    v.confirmed[i] = ticket && drivers::confirms(*ticket, t.axis(a));
    v.faulted[i] = t.axis(a).faulted();
    if (v.faulted[i]) v.fault[i] = tt::to_string(t.axis(a).fault());
  }
  return v;
}

std::optional<double> Runner::Impl::position_now() const {
  return gate_.position(steady_s(Clock::now()), rec_.next_index());
}

void Runner::Impl::gate_now() {
  const auto b = gate_.gate(steady_s(Clock::now()));
  if (!b) return;
  rec_.event("backlog", Severity::warning,
             "step " + std::to_string(m_.step_index() + 1) + ": gyro data " +
                 std::to_string(b->samples) + " samples (" +
                 std::to_string(std::llround(b->wall_ms)) +
                 " ms) behind the table; the step's hold and dwell start after them",
             details_text(
                 DetailsJson{{"samples", b->samples}, {"wall_ms", fixed_decimals(b->wall_ms, 6)}}));
}

void Runner::Impl::acknowledge(const CommandHints::Issued& h, bool acknowledged) {
  if (const auto e = hints_.acknowledge(h, position_now(), acknowledged))
    rec_.event("hint", Severity::info, e->message, e->details);
}

void Runner::Impl::move(std::size_t index, std::uint64_t gen) {
  publish_progress();
  const auto& s = plan_.steps.at(index);
  const auto& tel = table_.telemetry();
  const int in_axis = plan_.mounting.input_axis;
  const auto hint = hints_.issue(s, position_now(), rec_.next_index() - 1,
                                 tel.poll > 0 ? tel.axis(in_axis).rate().value : 0.0);
  auto self = shared_from_this();
  auto after_command = [self, gen, hint](std::error_code ec) {
    const bool cancelled = !self->m_.current(gen);
    // Not acknowledged: the filters have the hint all the same, so it is recorded as given.
    if (cancelled || ec) self->acknowledge(hint, /*acknowledged=*/false);
    if (cancelled) return;
    if (ec) return self->run(self->m_.command_failed(ec.message()));
    self->acknowledge(hint, true);
    self->run(self->m_.command_done(self->table_view(self->table_.telemetry())));
  };
  using plan::StepKind;
  switch (s.kind) {
    case StepKind::rate:
      table_.async_set_rate(s.axis, s.rate, s.accel, after_command);
      break;
    case StepKind::position:
      if (s.relative)
        table_.async_move_by(s.axis, s.position, s.rate, s.accel, after_command);
      else
        table_.async_move_to(s.axis, s.position, s.rate, s.accel, after_command);
      break;
    case StepKind::sine: {
      drivers::SineDemand d;
      d.amplitude = Deg{s.sine.amplitude_deg};
      d.frequency_hz = s.sine.frequency_hz;
      d.phase = Deg{s.sine.phase_deg};
      d.cycles = s.sine.settle_cycles + s.sine.cycles;
      d.ramp_accel = s.accel;
      table_.async_sine(s.axis, d, after_command);
      break;
    }
    case StepKind::rest: {
      std::vector<Op> ops;
      for (const int a : axes_)
        ops.push_back([this, a, acc = s.accel](auto d) {
          table_.async_set_rate(a, DegPerSec{0.0}, acc, std::move(d));
        });
      chain(std::move(ops), after_command);
      break;
    }
    case StepKind::dwell:
    case StepKind::wait:
      asio::post(io_, [after_command] { after_command({}); });
      break;
  }
}

void Runner::Impl::arm_step_timeout(Seconds device, std::uint64_t gen) {
  step_timer_.expires_after(timeout_wall(device));
  std::weak_ptr<Impl> w = weak_from_this();
  step_timer_.async_wait([w, gen](boost::system::error_code ec) {
    auto self = w.lock();
    if (self && !ec) self->run(self->m_.step_timeout(gen));
  });
}

void Runner::Impl::on_sample(const drivers::GyroReading& r) {
  if (m_.state() == RunState::done || rec_.closed()) return;
  const std::uint64_t dev = r.device_index;
  const std::uint64_t prev_dev = last_device_index_;
  std::uint64_t missed = 0;
  // A stall ends with this frame: with frames lost it is a gap (below), without, an event.
  const auto stall = stalls_watch_.close();
  if (have_device_index_ && dev > last_device_index_ + 1) {
    missed = dev - last_device_index_ - 1;
    frames_lost_ += missed;
    const double gap_ms = static_cast<double>(missed) / rate_hz_ * 1e3;
    const auto before = rec_.next_index();
    rec_.event("gap", Severity::warning,
               std::to_string(missed) + " frame" + (missed == 1 ? "" : "s") +
                   " missing before sample " + std::to_string(before) + " (" + format_ms(gap_ms) +
                   " ms of device time)",
               details_text(DetailsJson{{"frames_missed", missed},
                                        {"before_sample", before},
                                        {"device_ms", fixed_decimals(gap_ms, 1)}}));
    if (filters_started_) emit_filtered(pipeline_.push_missing(missed));
  }
  have_device_index_ = true;
  last_device_index_ = dev;
  last_sample_at_ = Clock::now();
  gate_.track(steady_s(r.host_arrival()), r.device_time.count());

  const auto s = rec_.add_sample(r);
  if (!s) return recorder_fault();
  if (missed > 0) {
    on_gap(missed, prev_dev, r, s->sample_index);
    if (m_.state() == RunState::done || rec_.closed()) return;
  } else if (stall.open && !stall.tripped) {
    stalls_watch_.quiet(
        std::chrono::duration<double, std::milli>(r.host_arrival() - stall.from).count());
  }
  // A pending dwell starts with this sample, before the filters see it (first_dwell start).
  run(m_.sample_recorded(s->sample_index, gate_.before(r.device_time.count())));

  if (!filters_started_ && plan_.filters_start == plan::FilterStart::run) filters_started_ = true;
  if (filters_started_)
    emit_filtered(pipeline_.push(s->sample_index, r.valid() ? s->rate_dps : std::nan("")));

  const double a = std::min(1.0, 10.0 / rate_hz_);  // ~0.1 s mean
  measured_dps_ = have_measured_ ? measured_dps_ + a * (s->rate_dps - measured_dps_) : s->rate_dps;
  have_measured_ = std::isfinite(measured_dps_);
  if (!have_measured_) measured_dps_ = 0.0;

  LiveSample ls{static_cast<std::uint64_t>(s->sample_index),
                static_cast<double>(s->t_ns) * 1e-9,
                s->rate_dps,
                s->temperature_c,
                r.valid(),
                m_.commanded_dps(),
                rec_.device_elapsed_s()};
  for (auto* k : opt_.sinks) k->on_sample(ls);

  run(m_.sample_seen(s->sample_index, gate_.before(r.device_time.count()), s->temperature_c,
                     gyro_link_up_));
}

void Runner::Impl::on_gap(std::uint64_t missed, std::uint64_t prev_dev,
                          const drivers::GyroReading& r, std::int64_t sample_index) {
  const auto action = m_.gap_action(missed);
  store::Gap g;
  g.sample_index = sample_index;
  g.frames_missed = static_cast<std::int64_t>(missed);
  g.device_start_t_ns =
      static_cast<std::int64_t>(std::llround(static_cast<double>(prev_dev + 1) / rate_hz_ * 1e9));
  g.device_end_t_ns = static_cast<std::int64_t>(std::llround(r.device_time.count() * 1e9));
  g.t_ns = rec_.ns_of(r.host_arrival());
  g.phase = m_.gap_phase();
  g.action = to_string(action);
  if (!rec_.add_gap(g)) return recorder_fault();
  ++gaps_;
  run(m_.gap(action, missed, gate_.counted_in_gap(prev_dev, r.device_index), sample_index));
}

void Runner::Impl::emit_filtered(std::span<const FilterPipeline::Output> outs) {
  if (!rec_.add_filtered(outs, pipeline_.labels())) recorder_fault();
}

void Runner::Impl::recorder_fault() {
  if (m_.stopping()) return;
  run(m_.finish(RunStatus::aborted, rec_.fault_reason()));
}

void Runner::Impl::on_telemetry(const drivers::TableTelemetry& t) {
  if (m_.state() == RunState::done) return;
  if (!rec_.closed() && !rec_.add_telemetry(t, axes_)) return recorder_fault();
  if (!opt_.sinks.empty()) {
    std::vector<LiveAxis> axes;
    for (const int a : axes_) {
      const auto& ax = t.axis(a);
      axes.push_back({a, std::string(tt::to_string(ax.mode())), ax.raw.rate_dps,
                      ax.raw.position_deg(), ax.raw.status,
                      tt::status_bits_to_string(ax.raw.status),
                      std::string(tt::to_string(ax.fault()))});
    }
    for (auto* k : opt_.sinks) k->on_table(axes);
  }
  if (m_.state() == RunState::running || m_.state() == RunState::paused)
    run(m_.telemetry(table_view(t)));
}

Runner::Runner(asio::io_context& io, const plan::Plan& plan, drivers::Turntable& table,
               drivers::Gyroscope& gyro, store::RunStore& store, RunnerOptions options)
    : impl_(std::make_shared<Impl>(io, plan, table, gyro, store, std::move(options))) {}

Runner::~Runner() {
  if (impl_) impl_->detach();
}

store::RunId Runner::start(std::function<void(const RunOutcome&)> done) {
  return impl_->start(std::move(done));
}

void Runner::request_abort(const std::string& reason) {
  impl_->request_abort(reason);
}

RunOutcome Runner::run() {
  RunOutcome out;
  bool done = false;
  start([&](const RunOutcome& o) {
    out = o;
    done = true;
  });
  auto& io = impl_->io_;
  while (!done) {
    if (io.stopped()) io.restart();
    try {
      io.run_one();
    } catch (const std::exception& e) {
      // A handler threw (a bug, or a sink): still stop the table and finish the run.
      impl_->request_abort(std::string("internal error: ") + e.what());
    }
  }
  return out;
}

bool Runner::finished() const noexcept {
  return impl_->finished();
}
store::RunId Runner::run_id() const noexcept {
  return impl_->run_id();
}

drivers::TurntableEndpoint table_endpoint(const plan::TableLink& t) {
  drivers::TurntableEndpoint e;
  if (t.transport == plan::TableTransport::tcp) {
    e = drivers::TurntableEndpoint::tcp(t.host, t.port);
  } else {
    e = drivers::TurntableEndpoint::rtu(t.device);
    e.baud = t.baud;
    e.parity = t.parity;
    e.stop_bits = t.stop_bits;
  }
  e.unit_id = t.unit_id;
  return e;
}

std::size_t resume_step(store::RunStore& store, store::RunId run, const plan::Plan& plan) {
  const auto info = store.run(run);
  if (info.status != RunStatus::aborted && info.status != RunStatus::interrupted)
    throw std::invalid_argument("run " + std::to_string(run) + " is " +
                                store::to_string(info.status) +
                                ": only an aborted or interrupted run can be resumed");
  if (info.plan_name != plan.name)
    throw std::invalid_argument("run " + std::to_string(run) + " ran plan '" + info.plan_name +
                                "', not '" + plan.name + "'");
  std::size_t next = 0;
  for (const auto& s : store.segments(run))
    if (s.status == store::SegmentStatus::complete)
      next = std::max(next, static_cast<std::size_t>(s.step_index) + 1);
  return next;
}

}  // namespace fogrig::rig
