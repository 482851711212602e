// Filter throughput: samples per second on one core for every filter of the registry, pushed one
// sample at a time as the rig does (live mode), on a step profile (20 s segments at 100 Hz, steps
// of 2-30 deg/s, sigma = 0.038) so that the detector-based filters see transitions at the paper's
// rate. The AR model is supplied, so the measurement is the steady state, not the fit.
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <vector>

#include "fogrig/filters/analysis/allan.hpp"
#include "fogrig/filters/registry.hpp"

namespace fl = fogrig::filters;

namespace {

constexpr double kRates[] = {50, 20, 10, 8, 6, 4, 2, 0, 0, -2, -4, -6, -8, -10, -20, -50};
constexpr std::size_t kStepSamples = 2000;  // 20 s at 100 Hz

const std::vector<double>& record() {
  static const std::vector<double> z = [] {
    const auto& rates = kRates;
    std::mt19937_64 rng(1);
    std::normal_distribution<double> n(0.0, 0.038);
    std::vector<double> v;
    v.reserve(1 << 20);
    double rate = rates[0];
    for (std::size_t k = 0; v.size() < (1u << 20); ++k) {
      const double target = rates[(k / kStepSamples) % 16];
      rate += std::clamp(target - rate, -1.0, 1.0);  // 100 deg/s^2 at 100 Hz
      v.push_back(rate + n(rng));
    }
    return v;
  }();
  return z;
}

void BM_FilterLive(benchmark::State& state, const char* name, fl::ModelKind model, fl::Mode mode,
                   fl::LiveDetector det) {
  fl::FilterParams p;
  p.model = model;
  p.mode = mode;
  p.live_detector = det;
  p.ar_a1 = model == fl::ModelKind::dynamic_arima ? -0.66 : 0.02;
  p.ar_a2 = model == fl::ModelKind::dynamic_arima ? -0.33 : 0.0;
  auto f = fl::make_filter(name, p);
  const auto& z = record();
  const std::size_t mask = z.size() - 1;
  const fl::Seconds dt(0.01);
  std::size_t i = 0;
  for (auto _ : state) {
    const auto out = f->push(z[i], dt);
    benchmark::DoNotOptimize(out.data());
    i = (i + 1) & mask;
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
  state.counters["flagged"] = static_cast<double>(f->stats().flagged) /
                              static_cast<double>(std::max<std::uint64_t>(1, f->stats().emitted));
}

// cskf as the rig runs it: each command hint given as the command is sent, just before the
// step's first sample (the record's steps are every kStepSamples, the ramp starting with them).
void BM_CskfLive(benchmark::State& state) {
  fl::FilterParams p;
  p.ar_a1 = -0.66;
  p.ar_a2 = -0.33;
  p.r_measurement_dps2 = 0.038 * 0.038;  // R-hat_0 with supplied coefficients
  auto f = fl::make_filter("cskf", p);
  const auto& z = record();
  const std::size_t mask = z.size() - 1;
  const fl::Seconds dt(0.01);
  std::size_t i = 0;
  std::uint64_t n = 0;  // the filter's input index (the record wraps, the index does not)
  for (auto _ : state) {
    if (i % kStepSamples == 0 && i > 0) {
      const std::size_t j = (i / kStepSamples) % 16;
      fl::CommandHint h;
      h.sample = static_cast<double>(n) - 1.0;
      h.delta_dps = kRates[j] - kRates[(j + 15) % 16];
      h.accel_dps2 = 100.0;
      f->hint(h);
    }
    const auto out = f->push(z[i], dt);
    benchmark::DoNotOptimize(out.data());
    i = (i + 1) & mask;
    ++n;
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
  state.counters["flagged"] = static_cast<double>(f->stats().flagged) /
                              static_cast<double>(std::max<std::uint64_t>(1, f->stats().emitted));
}
BENCHMARK(BM_CskfLive);

using M = fl::ModelKind;
using D = fl::LiveDetector;
constexpr auto kLive = fl::Mode::live;
constexpr auto kOffline = fl::Mode::offline;

BENCHMARK_CAPTURE(BM_FilterLive, ckf_dynamic, "ckf", M::dynamic_arima, kLive, D::ama_fixed_lag);
BENCHMARK_CAPTURE(BM_FilterLive, rwe_akfg_dynamic, "rwe-akfg", M::dynamic_arima, kLive,
                  D::ama_fixed_lag);
BENCHMARK_CAPTURE(BM_FilterLive, dmkf_dynamic_fixed_lag, "dmkf", M::dynamic_arima, kLive,
                  D::ama_fixed_lag);
BENCHMARK_CAPTURE(BM_FilterLive, dmakf_dynamic_fixed_lag, "dmakf", M::dynamic_arima, kLive,
                  D::ama_fixed_lag);
BENCHMARK_CAPTURE(BM_FilterLive, dfakf_dynamic_fixed_lag, "dfakf", M::dynamic_arima, kLive,
                  D::ama_fixed_lag);
BENCHMARK_CAPTURE(BM_FilterLive, dmkf_dynamic_chi2, "dmkf", M::dynamic_arima, kLive, D::chi2);
BENCHMARK_CAPTURE(BM_FilterLive, dmakf_dynamic_chi2, "dmakf", M::dynamic_arima, kLive, D::chi2);
BENCHMARK_CAPTURE(BM_FilterLive, dfakf_dynamic_chi2, "dfakf", M::dynamic_arima, kLive, D::chi2);
BENCHMARK_CAPTURE(BM_FilterLive, dfakf_dynamic_offline_frames, "dfakf", M::dynamic_arima, kOffline,
                  D::ama_fixed_lag);
BENCHMARK_CAPTURE(BM_FilterLive, ckf_static, "ckf", M::static_ar2, kLive, D::ama_fixed_lag);
BENCHMARK_CAPTURE(BM_FilterLive, rwe_akfg_static, "rwe-akfg", M::static_ar2, kLive,
                  D::ama_fixed_lag);
BENCHMARK_CAPTURE(BM_FilterLive, dfakf_static_fixed_lag, "dfakf", M::static_ar2, kLive,
                  D::ama_fixed_lag);

}  // namespace

// Allan deviation of 10^7 samples at the octave cluster sizes (scripts/bench-allan's record:
// white noise plus a slow random walk), in memory: the computation `fogrig allan` spends its
// time in. `scale_exp` multiplies the record by 2^scale_exp: 0 is every real record; 1000 takes
// the exact rescaling path for samples near the double range (issue 14, docs/analysis.md).
void BM_AllanOctave10M(benchmark::State& state) {
  const int scale_exp = static_cast<int>(state.range(0));
  const std::size_t n = 10'000'000;
  std::vector<double> rate(n);
  std::mt19937_64 g(20260101);
  std::normal_distribution<double> white(0.0, 0.01), step(0.0, 1e-6);
  double walk = 0.0;
  for (auto& v : rate) {
    walk += step(g);
    v = std::ldexp(white(g) + walk, scale_exp);
  }
  const auto m = fogrig::filters::analysis::octave_cluster_sizes(n);
  for (auto _ : state) {
    auto p = fogrig::filters::analysis::allan_deviation(rate, 100.0, m);
    benchmark::DoNotOptimize(p.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * n));
}
BENCHMARK(BM_AllanOctave10M)->Arg(0)->Arg(1000)->Unit(benchmark::kMillisecond)->UseRealTime();

BENCHMARK_MAIN();
