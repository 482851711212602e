// The filter interface as the rig, the CLI and the tests use it: registry names, key/value
// parameters, latency and start-up, output indices, determinism, missing samples.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <string>

#include "fogrig/filters/ama.hpp"
#include "fogrig/filters/registry.hpp"
#include "synthetic.hpp"

namespace fl = fogrig::filters;
using fl::test::make_record;
using fl::test::Profile;

namespace {

constexpr fl::Seconds kDt{0.01};

std::vector<double> step_record(std::size_t n = 9000) {
  Profile p;
  p.rates_dps = {20.0, 25.0};
  p.first_segment_s = 70.0;
  p.segment_s = 20.0;
  auto r = make_record(p);
  r.z.resize(n);
  return r.z;
}

}  // namespace

TEST(Registry, NamesAreTheContract) {
  const auto names = fl::filter_names();
  ASSERT_EQ(names.size(), 6u);
  EXPECT_EQ(names[0], "ckf");
  EXPECT_EQ(names[1], "rwe-akfg");
  EXPECT_EQ(names[2], "dmkf");
  EXPECT_EQ(names[3], "dmakf");
  EXPECT_EQ(names[4], "dfakf");
  EXPECT_EQ(names[5], "cskf");  // added by issue 17: the paper's five keep their places
  for (auto n : names) {
    auto f = fl::make_filter(n, fl::FilterParams{});
    EXPECT_EQ(f->name(), n);
    EXPECT_EQ(f->has_detector(), n == "dmkf" || n == "dmakf" || n == "dfakf" || n == "cskf");
  }
  EXPECT_EQ(fl::paper_name(fl::FilterKind::dfakf), "AMA-RWE-DFAKF");
}

TEST(Registry, UnknownNameListsTheValidOnes) {
  try {
    (void)fl::make_filter("dfakf2", fl::FilterParams{});
    FAIL() << "no error";
  } catch (const fl::ParamError& e) {
    EXPECT_EQ(e.key(), "filter");
    const std::string what = e.what();
    EXPECT_NE(what.find("dfakf2"), std::string::npos);
    for (auto n : fl::filter_names()) EXPECT_NE(what.find(std::string(n)), std::string::npos);
  }
}

TEST(Params, KeyValueMapAsInAPlan) {
  const std::map<std::string, std::string> kv{{"q", "10"},
                                              {"window", "25"},
                                              {"transition_mode", "innovation-lifted"},
                                              {"ar_fit_samples", "1000"},
                                              {"mode", "live"},
                                              {"deterministic_weights", "true"},
                                              {"process_noise_dps2", "2e-4"}};
  const auto p = fl::params_from_map(kv);
  EXPECT_EQ(p.ama.half_window_samples, 10u);
  EXPECT_EQ(p.rwe_window_samples, 25u);
  EXPECT_EQ(p.transition_mode, fl::DfakfTransitionMode::innovation_lifted);
  EXPECT_EQ(p.ar_fit_samples, 1000u);
  EXPECT_EQ(p.mode, fl::Mode::live);
  EXPECT_TRUE(p.deterministic_weights);
  EXPECT_EQ(p.q_process_dps2, 2e-4);
  auto f = fl::make_filter("dfakf", kv);
  EXPECT_EQ(f->startup_samples(), 1001u);
  EXPECT_EQ(f->latency_samples(), 50u);
}

TEST(Params, ErrorsNameTheKey) {
  auto key_of = [](const std::map<std::string, std::string>& kv) -> std::string {
    try {
      (void)fl::params_from_map(kv);
    } catch (const fl::ParamError& e) {
      EXPECT_NE(std::string(e.what()).find(e.key()), std::string::npos);
      return e.key();
    }
    return "(none)";
  };
  EXPECT_EQ(key_of({{"windw", "25"}}), "windw");
  EXPECT_EQ(key_of({{"window", "abc"}}), "window");
  EXPECT_EQ(key_of({{"window", "1"}}), "window");
  EXPECT_EQ(key_of({{"window", "-3"}}), "window");
  EXPECT_EQ(key_of({{"transition_mode", "fast"}}), "transition_mode");
  EXPECT_EQ(key_of({{"process_noise_dps2", "0"}}), "process_noise_dps2");
  EXPECT_EQ(key_of({{"process_noise_dps2", "1e-4x"}}), "process_noise_dps2");
  EXPECT_EQ(key_of({{"ar_a1", "0.1"}}), "ar_a2");
  EXPECT_EQ(key_of({{"fs_hz", "10"}}), "q");  // q = round(0.1 s * 10 Hz) = 1 < 2
  EXPECT_EQ(key_of({{"deterministic_weights", "yes"}}), "deterministic_weights");
  EXPECT_EQ(key_of({{"q", "10"}, {"ama_frame", "20"}}), "ama_frame");
}

TEST(Params, MapRoundTrips) {
  fl::FilterParams p;
  p.seed = 42;
  p.ar_a1 = -0.5;
  p.ar_a2 = -0.25;
  p.live_detector = fl::LiveDetector::chi2;
  p.innovation_weight_scale = fl::InnovationWeightScale::window;
  p.ama.c_floor = 60.5;
  const auto kv = fl::params_to_map(p);
  const std::map<std::string, std::string> m(kv.begin(), kv.end());
  const auto back = fl::params_to_map(fl::params_from_map(m));
  EXPECT_EQ(kv, back);
  EXPECT_EQ(m.at("innovation_weight_scale"), "N");
  EXPECT_EQ(m.at("live_detector"), "chi2");
}

TEST(FilterApi, LatencyAndStartupAreReported) {
  fl::FilterParams p;
  EXPECT_EQ(fl::make_filter("ckf", p)->latency_samples(), 0u);
  EXPECT_EQ(fl::make_filter("rwe-akfg", p)->latency_samples(), 0u);
  EXPECT_EQ(fl::make_filter("dfakf", p)->latency_samples(), 4095u);  // offline frames
  EXPECT_EQ(fl::make_filter("dfakf", p)->startup_samples(), 6001u);  // 6000 differences
  p.ama.frame_margin = true;
  EXPECT_EQ(fl::make_filter("dmakf", p)->latency_samples(), 4095u + 56u);
  p.mode = fl::Mode::live;
  EXPECT_EQ(fl::make_filter("dmakf", p)->latency_samples(), 50u);  // 5q, q = 10 at 100 Hz
  p.fs_hz = 200.0;
  EXPECT_EQ(fl::make_filter("dmakf", p)->latency_samples(), 100u);
  p.live_detector = fl::LiveDetector::chi2;
  EXPECT_EQ(fl::make_filter("dfakf", p)->latency_samples(), 0u);
  p.model = fl::ModelKind::static_ar2;
  EXPECT_EQ(fl::make_filter("ckf", p)->startup_samples(), 6000u);
  p.ar_a1 = 0.0;
  p.ar_a2 = 0.0;
  EXPECT_EQ(fl::make_filter("ckf", p)->startup_samples(), 0u);
}

// Live start-up: the first N samples are buffered for the fit, then filtered in one burst; every
// sample comes out exactly once, in order, each push after that gives the sample L earlier.
TEST(FilterApi, LiveStartupBuffersFitsAndLosesNoSample) {
  fl::FilterParams p;
  p.mode = fl::Mode::live;
  p.ar_fit_samples = 1000;
  const auto z = step_record(3000);
  for (auto name : {"ckf", "dfakf"}) {
    auto f = fl::make_filter(name, p);
    const std::size_t lat = f->latency_samples();
    std::uint64_t next = 0;
    for (std::size_t k = 0; k < z.size(); ++k) {
      const auto out = f->push(z[k], kDt);
      if (k < 1000) {
        EXPECT_TRUE(out.empty());
        EXPECT_FALSE(f->model().has_value());
      } else if (k == 1000) {
        ASSERT_EQ(out.size(), 1001u - lat) << name;
        EXPECT_TRUE(f->model().has_value());
        EXPECT_EQ(f->model()->fit_values, 1000u);
      } else {
        ASSERT_EQ(out.size(), 1u);
        EXPECT_EQ(out[0].sample_index, k - lat);
      }
      for (const auto& o : out) ASSERT_EQ(o.sample_index, next++);
    }
    for (const auto& o : f->finish()) ASSERT_EQ(o.sample_index, next++);
    EXPECT_EQ(next, z.size());
    EXPECT_EQ(f->stats().emitted, z.size());
    EXPECT_TRUE(f->push(1.0, kDt).empty());  // finished: ignored until reset
  }
}

TEST(FilterApi, BatchEqualsPushLoopAndResetReproduces) {
  const auto z = step_record();
  for (auto name : fl::filter_names()) {
    fl::FilterParams p;
    p.mode = fl::Mode::live;
    auto f = fl::make_filter(name, p);
    const auto batch = f->run(z, kDt);
    ASSERT_EQ(batch.size(), z.size());
    f->reset();
    std::vector<fl::FilterOutput> loop;
    for (double v : z) {
      const auto o = f->push(v, kDt);
      loop.insert(loop.end(), o.begin(), o.end());
    }
    const auto o = f->finish();
    loop.insert(loop.end(), o.begin(), o.end());
    ASSERT_EQ(loop.size(), batch.size());
    for (std::size_t i = 0; i < z.size(); ++i) {
      ASSERT_EQ(loop[i].sample_index, i);
      ASSERT_EQ(loop[i].value_dps, batch[i].value_dps) << name << " " << i;
      ASSERT_EQ(loop[i].flag, batch[i].flag);
    }
    const auto again = f->run(z, kDt);
    for (std::size_t i = 0; i < z.size(); ++i) ASSERT_EQ(again[i].value_dps, batch[i].value_dps);
  }
}

TEST(FilterApi, SeedDeterminesTheRweOutputBitForBit) {
  const auto z = step_record();
  fl::FilterParams p;
  p.seed = 5;
  const auto a = fl::test::values(fl::make_filter("rwe-akfg", p)->run(z, kDt));
  const auto b = fl::test::values(fl::make_filter("rwe-akfg", p)->run(z, kDt));
  EXPECT_EQ(a, b);
  p.seed = 6;
  const auto c = fl::test::values(fl::make_filter("rwe-akfg", p)->run(z, kDt));
  EXPECT_NE(a, c);
  p.deterministic_weights = true;
  const auto d = fl::test::values(fl::make_filter("rwe-akfg", p)->run(z, kDt));
  p.seed = 7;
  const auto e = fl::test::values(fl::make_filter("rwe-akfg", p)->run(z, kDt));
  EXPECT_EQ(d, e);
  EXPECT_NE(d, a);
}

TEST(FilterApi, MissingSampleIsPredictedAndGatedOut) {
  auto z = step_record(7000);
  z[6500] = std::numeric_limits<double>::quiet_NaN();
  for (auto name : fl::filter_names()) {
    fl::FilterParams p;
    p.mode = fl::Mode::live;
    auto f = fl::make_filter(name, p);
    const auto out = f->run(z, kDt);
    ASSERT_EQ(out.size(), z.size());
    EXPECT_EQ(out[6500].result, fl::UpdateResult::gated_out);
    EXPECT_EQ(out[6499].result, fl::UpdateResult::accepted);
    for (const auto& o : out) ASSERT_TRUE(std::isfinite(o.value_dps)) << name;
    EXPECT_NEAR(out[6500].value_dps, 20.0, 0.1);
    EXPECT_EQ(f->stats().gated_out, 1u);
    EXPECT_EQ(f->stats().numerical_failures, 0u);
  }
}

TEST(FilterApi, IrregularPeriodsAreCounted) {
  auto f = fl::make_filter("ckf", fl::FilterParams{});
  (void)f->push(1.0, kDt);
  (void)f->push(1.0, fl::Seconds(0.02));
  (void)f->push(1.0, fl::Seconds(0.0));
  (void)f->push(1.0, fl::Seconds(0.011));
  EXPECT_EQ(f->stats().irregular_dt, 2u);
}

TEST(FilterApi, SuppliedCoefficientsSkipTheFit) {
  fl::FilterParams p;
  p.model = fl::ModelKind::static_ar2;
  p.ar_a1 = 0.1;
  p.ar_a2 = -0.05;
  p.ar_mean_dps = 2.5;
  auto f = fl::make_filter("rwe-akfg", p);
  ASSERT_TRUE(f->model().has_value());
  EXPECT_TRUE(f->model()->supplied);
  EXPECT_EQ(f->model()->mean_dps, 2.5);
  const auto out = f->push(2.5, kDt);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].sample_index, 0u);
  EXPECT_EQ(out[0].value_dps, 2.5);  // mean removed and added back; zero innovation
}

// The zero-latency live detector (§8.4 b) flags each step of the Table 2 profile within 0.5 s of
// its onset.
TEST(FilterApi, Chi2DetectorFlagsEveryStepWithoutLatency) {
  Profile prof;
  prof.rates_dps = fl::test::table2_rates();
  const auto r = make_record(prof);
  fl::FilterParams p;
  p.mode = fl::Mode::live;
  p.live_detector = fl::LiveDetector::chi2;
  auto f = fl::make_filter("dfakf", p);
  const auto out = f->run(r.z, kDt);
  for (std::size_t i = 1; i < r.rate.size(); ++i) {
    if (r.rate[i] == r.rate[i - 1]) continue;
    bool hit = false;
    for (std::size_t k = r.seg_begin[i]; k < r.seg_begin[i] + 50; ++k) hit |= out[k].flag;
    EXPECT_TRUE(hit) << "step " << i;
  }
}

// On static noise the chi2 detector false-alarms at about alpha per sample, each alarm held for
// N + 1 samples: ~2.6 % of samples for alpha = 1e-3, N = 25.
TEST(FilterApi, Chi2DetectorFalseAlarmRateOnStaticNoise) {
  Profile prof;
  prof.rates_dps = {0.0};
  prof.first_segment_s = 300.0;
  prof.sigma_dps = 0.3;
  const auto r = make_record(prof);
  fl::FilterParams p;
  p.mode = fl::Mode::live;
  p.live_detector = fl::LiveDetector::chi2;
  for (auto name : {"dmkf", "dfakf"}) {
    auto f = fl::make_filter(name, p);
    (void)f->run(r.z, kDt);
    const double fraction =
        static_cast<double>(f->stats().flagged) / static_cast<double>(r.z.size());
    EXPECT_LT(fraction, 0.05) << name;
    EXPECT_GT(fraction, 0.0) << name;  // alpha > 0: some alarms are expected in 30 000 samples
    std::printf("%s chi2 static flagged fraction %.4f\n", name, fraction);
  }
}

// The filter's detector stage carries the detector's flags to the right samples: offline (with
// and without the frame margin) equal to ama_detect over the record, live equal to FixedLagAma.
TEST(FilterApi, DetectorFlagsReachTheirSamples) {
  Profile prof;
  prof.rates_dps = {50, 20, 10, 8};
  const auto r = make_record(prof);
  for (bool margin : {false, true}) {
    fl::FilterParams p;
    p.ama.frame_margin = margin;
    const auto out = fl::make_filter("dfakf", p)->run(r.z, kDt);
    EXPECT_EQ(fl::test::flags(out), fl::ama_detect(r.z, 10, p.ama)) << "margin " << margin;
  }
  fl::FilterParams p;
  p.mode = fl::Mode::live;
  const auto out = fl::make_filter("dmkf", p)->run(r.z, kDt);
  fl::FixedLagAma ama(10, p.ama);
  std::vector<fl::FixedLagAma::Flag> f;
  for (double v : r.z) ama.push(v, f);
  ama.finish(f);
  ASSERT_EQ(f.size(), out.size());
  std::size_t n = 0;
  for (std::size_t i = 0; i < f.size(); ++i) {
    ASSERT_EQ(out[i].flag, f[i].flag) << i;
    n += f[i].flag;
  }
  EXPECT_GT(n, 3u * 20u);
}
