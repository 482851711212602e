// fogrig-make-run: records a synthetic run into a run database through the real store path
// (RunStore + RunRecorder), so the store commands (runs, show, export, recover) can be tested
// before the runner exists, and so a test can SIGKILL a process in the middle of writing.
//
// With a plan, the run follows the plan's expanded steps and expected timeline: one segment per
// step with its settle and dwell marks, samples at the plan's gyro rate of a simulated gyro
// (scale factor, bias, Earth's rate, white noise, seeded) on the commanded input-axis rate.
// The "filtered" values are first-order low-pass stand-ins under the plan's filter labels, NOT
// the real filters: they exercise the filtered_samples path and everything that reads it. Each
// label gets its own time constant, tau = filter_tau_s(f) = 0.01 s * 2^f for the plan's f-th
// filter (0.01, 0.02, 0.04, 0.08 s for the demo's four), so every per-filter result differs in a
// known order: the longer tau lags more after a step (larger RMSE_full, later T_conv) and smooths
// more at rest (smaller RMSE_steady). The browser test asserts that order in the report, so a
// column or label mix-up between filters fails it.
//
// --forever writes samples until killed and prints "COMMITTED samples=N" after every commit (N
// is durable when printed): the crash test kills it by pid and checks that N rows are there.
#include <CLI/CLI.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <thread>

#include "fogrig/rig/plan_loader.hpp"
#include "fogrig/rig/plan_timeline.hpp"
#include "fogrig/rig/run_recorder.hpp"
#include "fogrig/rig/version.hpp"

namespace plan = fogrig::rig::plan;
namespace store = fogrig::rig::store;

namespace {

/// The f-th filter label's low-pass time constant (see the top of this file).
double filter_tau_s(std::size_t f) {
  return 0.01 * std::ldexp(1.0, static_cast<int>(f));
}

constexpr const char* kBuiltinPlan = R"toml(
name = "synthetic"
campaign = "synthetic"
description = "fogrig-make-run's built-in plan: a rest and a +/-10 deg/s pair"
[devices.table]
tcp = "127.0.0.1:1502"
[devices.gyro]
port = "/dev/null"
rate_hz = 100
[mounting]
latitude_deg = 45.0
[limits.axis1]
max_rate_dps = 100.0
max_accel_dps2 = 100.0
[defaults]
accel_dps2 = 50.0
settle_s = 0.5
[[filters]]
type = "ckf"
[[steps]]
kind = "rest"
dwell_s = 2.0
[[steps]]
kind = "ladder"
rates_dps = [10.0]
mirror = true
dwell_s = 2.0
)toml";

struct Options {
  std::string db;
  std::string plan_file;
  std::string campaign;
  std::string status = "completed";
  std::string reason;
  unsigned seed = 1;
  double scale_factor = 1.0001;
  double bias_dps = 0.01;
  double noise_dps = 0.03;
  double gap_at_s = -1.0;
  unsigned gap_frames = 0;
  unsigned suspect_first = 2;
  bool forever = false;
  double pace_hz = 0.0;
  std::size_t commit_rows = 65536;
  int commit_interval_ms = 250;
};

class Synth {
 public:
  Synth(const Options& o, double rate_hz)
      : o_(o), rate_hz_(rate_hz), rng_(o.seed), noise_(0.0, o.noise_dps) {}
  store::Sample next(double table_rate_dps, double earth_dps, std::int64_t t_ns) {
    store::Sample s;
    s.sample_index = index_++;
    s.t_ns = t_ns;
    if (o_.gap_frames > 0 && !gap_done_ && o_.gap_at_s >= 0.0 &&
        static_cast<double>(t_ns) / 1e9 >= o_.gap_at_s) {
      gap_done_ = true;
      device_index_ += o_.gap_frames;
    }
    s.device_t_ns = std::llround(static_cast<double>(device_index_) * 1e9 / rate_hz_);
    s.device_seq = static_cast<std::uint8_t>(device_index_ % 128);
    ++device_index_;
    s.status = 0x04;
    s.suspect = s.sample_index < o_.suspect_first;
    s.rate_dps = o_.scale_factor * (table_rate_dps + earth_dps) + o_.bias_dps + noise_(rng_);
    s.temperature_c = 25.0 + 1e-3 * static_cast<double>(t_ns) / 1e9;
    return s;
  }
  [[nodiscard]] bool gap_just_happened() {
    if (gap_done_ && !gap_reported_) {
      gap_reported_ = true;
      return true;
    }
    return false;
  }

 private:
  const Options& o_;
  double rate_hz_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> noise_;
  std::int64_t index_ = 0;
  std::int64_t device_index_ = 0;
  bool gap_done_ = false;
  bool gap_reported_ = false;
};

int run(const Options& o) {
  plan::LoadResult lr = o.plan_file.empty() ? plan::parse_plan(kBuiltinPlan, "<builtin>")
                                            : plan::load_plan_file(o.plan_file);
  for (const auto& d : lr.diagnostics) std::fprintf(stderr, "%s\n", plan::format(d).c_str());
  if (!lr.ok()) return 1;
  const plan::Plan& p = *lr.plan;
  const plan::Timeline tl = plan::compute_timeline(p);
  const double rate_hz = p.devices.gyro.link.rate_hz;
  const double dt = 1.0 / rate_hz;
  const double earth = plan::earth_rate_along_input_dps(p.mounting);

  store::RunStore db(o.db);
  store::NewRun nr;
  nr.plan_name = p.name;
  nr.plan_path = p.path;
  nr.plan_text = p.text;
  nr.profile_path = p.devices.profile_path;
  nr.profile_text = p.devices.profile_text;
  nr.campaign = o.campaign.empty() ? p.campaign : o.campaign;
  nr.devices_json = plan::devices_json(p);
  nr.software_version = fogrig::version();
  nr.git_revision = fogrig::git_revision();
  nr.gyro_rate_hz = rate_hz;
  nr.step_count = static_cast<std::int64_t>(p.steps.size());
  std::vector<std::string> labels;
  for (const auto& f : p.filters) {
    nr.filters.push_back({f.label, f.type, plan::params_json(f), "live", {}});
    labels.push_back(f.label);
  }
  const store::RunId run_id = db.create_run(nr);
  store::RecorderOptions ro;
  ro.commit_rows = o.commit_rows;
  ro.commit_interval = std::chrono::milliseconds(o.commit_interval_ms);
  store::RunRecorder rec(db, run_id, labels, ro);
  if (o.forever) {
    rec.set_commit_observer([](const store::RecorderStats& s) {
      std::printf("COMMITTED samples=%llu\n", static_cast<unsigned long long>(s.committed_samples));
      std::fflush(stdout);
    });
  }
  Synth synth(o, rate_hz);
  std::vector<double> lowpass(labels.size(), 0.0);
  std::vector<double> gain(labels.size());  // exact discretisation of the first-order lag
  for (std::size_t f = 0; f < labels.size(); ++f) gain[f] = 1.0 - std::exp(-dt / filter_tau_s(f));
  const auto wall0 = std::chrono::steady_clock::now();
  std::printf("READY run=%lld\n", static_cast<long long>(run_id));
  std::fflush(stdout);
  std::int64_t k = 0;  // sample clock
  auto push = [&](double table_rate) {
    const auto t_ns = std::llround(static_cast<double>(k) * dt * 1e9);
    ++k;
    const store::Sample s = synth.next(table_rate, earth, t_ns);
    if (!rec.add_sample(s))
      throw std::runtime_error("recorder refused a sample: " + rec.stats().error);
    if (synth.gap_just_happened())
      rec.add_event({t_ns, s.sample_index, "gap", store::Severity::warning,
                     "gyro frames missing before this sample",
                     "{\"missed\":" + std::to_string(o.gap_frames) + "}"});
    for (std::size_t f = 0; f < labels.size(); ++f) {
      lowpass[f] += gain[f] * (s.rate_dps - lowpass[f]);
      const std::int32_t flag = std::abs(s.rate_dps - lowpass[f]) > 1.0 ? 1 : 0;
      rec.add_filtered(f, {s.sample_index, lowpass[f], flag});
    }
    if (k % std::max<std::int64_t>(1, std::llround(rate_hz / 50.0)) == 0)
      rec.add_telemetry({t_ns, s.sample_index, p.mounting.input_axis, 3, 0x0005, table_rate, 0.0,
                         0.0, 0.0, 0, 0, 30.0, static_cast<std::uint32_t>(k),
                         static_cast<std::uint32_t>(t_ns / 1000)});
    if (o.pace_hz > 0.0) {
      const auto due =
          wall0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                      std::chrono::duration<double>(static_cast<double>(k) / o.pace_hz));
      std::this_thread::sleep_until(due);
    }
    return s;
  };

  if (o.forever) {
    // Host time from the wall clock, as the runner stamps arrivals: the crash test compares the
    // last committed t_ns with how long the process ran.
    for (;;) {
      const auto t_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                            std::chrono::steady_clock::now() - wall0)
                            .count();
      if (!rec.add_sample(synth.next(0.0, earth, t_ns)))
        throw std::runtime_error("recorder refused a sample: " + rec.stats().error);
      ++k;
      if (o.pace_hz > 0.0 && k % 100 == 0)
        std::this_thread::sleep_until(
            wall0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                        std::chrono::duration<double>(static_cast<double>(k) / o.pace_hz)));
    }
  }

  rec.add_event({0, 0, "info", store::Severity::info, "synthetic run started", {}});
  double rate = 0.0;  // table rate about the input axis
  double accel = 1e9;
  for (std::size_t i = 0; i < p.steps.size(); ++i) {
    const plan::Step& st = p.steps[i];
    const plan::StepTiming& t = tl.steps[i];
    const double start = t.start.count();
    const double dwell_start = start + t.motion.count() + t.settle.count();
    const double end = start + t.duration.count();
    const double target = st.input_axis_rate.value;
    if (st.accel.value > 0.0) accel = st.accel.value;  // dwells and waits keep the last ramp's
    store::SegmentStart seg;
    seg.step_index = static_cast<std::int64_t>(i);
    seg.kind = plan::to_string(st.kind);
    if (st.axis > 0) seg.axis = st.axis;
    if (st.kind == plan::StepKind::rate) seg.commanded_rate_dps = st.rate.value;
    if (st.kind == plan::StepKind::rest) seg.commanded_rate_dps = 0.0;
    if (st.kind == plan::StepKind::position) seg.commanded_position_deg = st.position.value;
    seg.input_axis_rate_dps = target;
    seg.label = st.label;
    seg.description = plan::describe(st);
    seg.settle_start_index = k;
    seg.settle_start_t_ns = std::llround(static_cast<double>(k) * dt * 1e9);
    const auto si = rec.begin_segment(seg);
    const bool records = st.kind != plan::StepKind::wait;
    bool dwell_marked = false;
    while (static_cast<double>(k) * dt < end) {
      const double now = static_cast<double>(k) * dt;
      if (records && !dwell_marked && now >= dwell_start) {
        rec.mark_dwell_start(si, k, std::llround(now * 1e9));
        dwell_marked = true;
      }
      // The input axis ramps toward its commanded rate (a ramp goes on through waits and dwells).
      const double step = accel * dt;
      rate = std::abs(target - rate) <= step ? target : rate + (target > rate ? step : -step);
      push(rate);
    }
    if (records && dwell_marked)
      rec.mark_dwell_end(si, k, std::llround(static_cast<double>(k) * dt * 1e9));
    rec.end_segment(si, store::SegmentStatus::complete);
  }
  const auto stats = rec.stats();
  if (o.status == "none") {
    rec.flush();  // committed, but the run is never finished: as if the process died here
    std::printf("run=%lld samples=%llu status=running\n", static_cast<long long>(run_id),
                static_cast<unsigned long long>(rec.stats().committed_samples));
    std::fflush(stdout);
    std::_Exit(0);  // no destructors: nothing marks the run
  }
  rec.finish(o.status == "aborted" ? store::RunStatus::aborted : store::RunStatus::completed,
             o.reason);
  const auto after = rec.stats();
  std::printf("run=%lld samples=%llu filtered=%llu high_water=%zu status=%s\n",
              static_cast<long long>(run_id),
              static_cast<unsigned long long>(after.committed_samples),
              static_cast<unsigned long long>(after.committed_filtered), stats.high_water_rows,
              o.status.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Records a synthetic run into a fogrig run database (for tests and the demo)",
               "fogrig-make-run"};
  Options o;
  app.add_option("--db", o.db, "Run database (created if missing)")->required();
  app.add_option("--plan", o.plan_file, "Plan to follow (default: a built-in 7 s plan)");
  app.add_option("--campaign", o.campaign, "Campaign (default: the plan's)");
  app.add_option("--status", o.status,
                 "How the run ends: completed, aborted, or none (left running)")
      ->check(CLI::IsMember({"completed", "aborted", "none"}))
      ->capture_default_str();
  app.add_option("--reason", o.reason, "Status reason");
  app.add_option("--seed", o.seed, "Noise seed")->capture_default_str();
  app.add_option("--scale-factor", o.scale_factor, "Simulated gyro scale factor")
      ->capture_default_str();
  app.add_option("--bias-dps", o.bias_dps, "Simulated gyro bias [deg/s]")->capture_default_str();
  app.add_option("--noise-dps", o.noise_dps, "White noise sigma [deg/s]")->capture_default_str();
  app.add_option("--gap-at", o.gap_at_s,
                 "Inject a gap of --gap-frames missed frames at this time [s]");
  app.add_option("--gap-frames", o.gap_frames, "Frames missed in the gap")->capture_default_str();
  app.add_option("--suspect-first", o.suspect_first, "First samples flagged suspect")
      ->capture_default_str();
  app.add_flag("--forever", o.forever,
               "Write samples until killed; print COMMITTED samples=N per commit");
  app.add_option("--pace-hz", o.pace_hz,
                 "Samples per second of wall time (0 = as fast as possible)");
  app.add_option("--commit-rows", o.commit_rows, "Recorder: commit after this many rows")
      ->capture_default_str();
  app.add_option("--commit-interval-ms", o.commit_interval_ms,
                 "Recorder: commit at least this often")
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  try {
    return run(o);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fogrig-make-run: %s\n", e.what());
    return 1;
  }
}
