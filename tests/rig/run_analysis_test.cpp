// rig::analysis on runs recorded through RunStore + RunRecorder with synthetic gyro data of
// known scale factor, bias and noise: calibration recovers them, the segment metrics equal
// filters::analysis on the same arrays, refilter stores what an offline run of the filter gives,
// and bad input is refused without writing.
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include "fogrig/filters/analysis/segments.hpp"
#include "fogrig/filters/registry.hpp"
#include "fogrig/rig/plan.hpp"
#include "fogrig/rig/run_analysis.hpp"
#include "fogrig/rig/run_recorder.hpp"

namespace ra = fogrig::rig::analysis;
namespace store = fogrig::rig::store;
namespace an = fogrig::filters::analysis;

namespace {

constexpr double kFs = 100.0;
constexpr double kLatitude = 45.0;

struct Gyro {
  double scale_factor = 1.0;
  double bias_dps = 0.0;
  double noise_dps = 0.0;
  unsigned seed = 1;
};

struct StepSpec {
  std::string kind;  // rate, rest
  double rate_dps;
  double settle_s;
  double dwell_s;
};

// The truth a run was made from, per sample (the input-axis table rate, steps, no ramp).
struct Made {
  store::RunId run = 0;
  std::vector<double> table_dps;
  std::vector<double> rate_dps;
  std::vector<double> lowpass_dps;
  std::int64_t first_dwell = -1;
};

double earth_dps() {
  fogrig::rig::plan::Mounting m;
  m.latitude_deg = kLatitude;
  return fogrig::rig::plan::earth_rate_along_input_dps(m);
}

// Records a run: per step, settle then dwell, samples SF * (rate + Earth) + bias + noise, and a
// "lp" filter column (first-order low-pass) to compare against.
Made make_run(store::RunStore& s, const std::vector<StepSpec>& steps, const Gyro& g,
              const std::string& campaign = "c1") {
  store::NewRun nr;
  nr.plan_name = "test";
  nr.campaign = campaign;
  nr.gyro_rate_hz = kFs;
  nr.step_count = static_cast<std::int64_t>(steps.size());
  nr.devices_json =
      R"({"mounting":{"input_axis":1,"polarity":1,"orientation":"up","latitude_deg":45.0}})";
  nr.filters.push_back({"lp", "ckf", "{}", "live", {}});
  Made m;
  m.run = s.create_run(nr);
  store::RunRecorder rec(s, m.run, {"lp"});
  std::mt19937_64 rng(g.seed);
  std::normal_distribution<double> noise(0.0, g.noise_dps);
  const double earth = earth_dps();
  std::int64_t k = 0;
  double lp = 0.0;
  const auto push = [&](double table) {
    store::Sample smp;
    smp.sample_index = k;
    smp.t_ns = std::llround(static_cast<double>(k) / kFs * 1e9);
    smp.device_t_ns = smp.t_ns;
    smp.device_seq = static_cast<std::uint8_t>(k % 128);
    smp.status = 4;
    smp.rate_dps = g.scale_factor * (table + earth) + g.bias_dps + noise(rng);
    smp.temperature_c = 25.0;
    EXPECT_TRUE(rec.add_sample(smp));
    lp += 0.2 * (smp.rate_dps - lp);
    EXPECT_TRUE(rec.add_filtered(0, {k, lp, 0}));
    m.table_dps.push_back(table);
    m.rate_dps.push_back(smp.rate_dps);
    m.lowpass_dps.push_back(lp);
    ++k;
  };
  for (std::size_t i = 0; i < steps.size(); ++i) {
    const auto& st = steps[i];
    store::SegmentStart ss;
    ss.step_index = static_cast<std::int64_t>(i);
    ss.kind = st.kind;
    ss.commanded_rate_dps = st.rate_dps;
    ss.input_axis_rate_dps = st.rate_dps;
    ss.settle_start_index = k;
    ss.settle_start_t_ns = std::llround(static_cast<double>(k) / kFs * 1e9);
    const auto seg = rec.begin_segment(ss);
    for (int n = 0; n < std::lround(st.settle_s * kFs); ++n) push(st.rate_dps);
    rec.mark_dwell_start(seg, k, std::llround(static_cast<double>(k) / kFs * 1e9));
    if (m.first_dwell < 0) m.first_dwell = k;
    for (int n = 0; n < std::lround(st.dwell_s * kFs); ++n) push(st.rate_dps);
    rec.mark_dwell_end(seg, k, std::llround(static_cast<double>(k) / kFs * 1e9));
    rec.end_segment(seg, store::SegmentStatus::complete);
  }
  rec.finish(store::RunStatus::completed);
  return m;
}

std::vector<StepSpec> ladder() {
  std::vector<StepSpec> v{{"rest", 0.0, 1.0, 10.0}};
  for (double r : {10.0, 20.0, 50.0, 100.0}) {
    v.push_back({"rate", r, 1.0, 5.0});
    v.push_back({"rate", -r, 1.0, 5.0});
  }
  v.push_back({"rest", 0.0, 1.0, 5.0});
  return v;
}

// Records sample k of a dwell in which `lost` frames went missing before sample `gap_at` (a
// `continue` gap in segment `seg`): the frame counter, device time and sequence jump past them.
void add_sample_after_gap(store::RunRecorder& rec, std::int64_t seg, std::int64_t k,
                          std::int64_t gap_at, std::int64_t lost, double rate_dps) {
  const std::int64_t frame = k + (k >= gap_at ? lost : 0);
  if (k == gap_at) {
    store::Gap g;
    g.segment_index = seg;
    g.sample_index = k;
    g.frames_missed = lost;
    g.device_start_t_ns = std::llround(static_cast<double>(k) / kFs * 1e9);
    g.device_end_t_ns = std::llround(static_cast<double>(frame) / kFs * 1e9);
    g.t_ns = g.device_end_t_ns;
    g.phase = "dwell";
    g.action = "continue";
    ASSERT_TRUE(rec.add_gap(g));
  }
  store::Sample smp;
  smp.sample_index = k;
  smp.t_ns = std::llround(static_cast<double>(frame) / kFs * 1e9);
  smp.device_t_ns = smp.t_ns;
  smp.device_seq = static_cast<std::uint8_t>(frame % 128);
  smp.status = 4;
  smp.rate_dps = rate_dps;
  smp.temperature_c = 25.0;
  ASSERT_TRUE(rec.add_sample(smp));
}

}  // namespace

TEST(RunAnalysis, ParsesRunReferences) {
  EXPECT_EQ(ra::parse_run_ref("12"), 12);
  EXPECT_EQ(ra::parse_run_ref("run:7"), 7);
  EXPECT_FALSE(ra::parse_run_ref("run:"));
  EXPECT_FALSE(ra::parse_run_ref("data.csv"));
  EXPECT_FALSE(ra::parse_run_ref("-3"));
}

TEST(RunAnalysis, CalibrationRecoversScaleFactorAndBiasWithEarthRateRemoved) {
  store::RunStore s(":memory:");
  const Gyro g{1.000300, 0.004, 0.01, 3};  // 300 ppm, 14.4 deg/h, 0.01 deg/s white
  const Made m = make_run(s, ladder(), g);
  const store::RunId ids[] = {m.run};
  const auto j = ra::calibration_json(s, ids);
  const auto& r = j["runs"][0];
  // Noise on each 5 s dwell mean: 0.01 / sqrt(500) = 4.5e-4 deg/s; over 10 dwells up to
  // +-100 deg/s the scale factor is known to about 1e-6 and the bias to about 0.5 deg/h.
  const double sf_sigma = r["scale_factor_sigma"].get<double>();
  EXPECT_LT(sf_sigma, 5e-6);
  EXPECT_NEAR(r["scale_factor"].get<double>(), g.scale_factor, std::max(5 * sf_sigma, 3e-6));
  EXPECT_NEAR(r["bias_deg_h"].get<double>(), g.bias_dps * 3600.0, 2.0);
  // One constant (issue 16: the plan's 15.041067 deg/h and the calibration's 15.041 differed).
  EXPECT_NEAR(r["earth_rate_deg_h"].get<double>(), earth_dps() * 3600.0, 1e-9);
  EXPECT_NEAR(r["earth_rate_deg_h"].get<double>(), 15.041067 * std::sin(kLatitude * M_PI / 180),
              1e-9);
  EXPECT_TRUE(r["earth_rate_removed"].get<bool>());
  EXPECT_TRUE(r["asymmetry_ppm"].is_number());
  EXPECT_LT(std::abs(r["asymmetry_ppm"].get<double>()), 30.0);  // none simulated
  ASSERT_EQ(r["segments"].size(), 10u);
  // Residuals: the straight line fits to the noise (no nonlinearity simulated).
  for (const auto& p : r["segments"]) EXPECT_LT(std::abs(p["residual_dps"].get<double>()), 3e-3);
  EXPECT_EQ(r["segments"][1]["commanded"].get<double>(), 10.0);
  EXPECT_TRUE(j["pooled"].is_null());

  // Not removing Earth's rate leaves it in the bias: SF * 10.6 deg/h.
  ra::CalibrationRunOptions keep;
  keep.remove_earth_rate = false;
  const auto k = ra::calibration_json(s, ids, keep)["runs"][0];
  EXPECT_FALSE(k["earth_rate_removed"].get<bool>());
  EXPECT_NEAR(k["bias_deg_h"].get<double>() - r["bias_deg_h"].get<double>(),
              r["scale_factor"].get<double>() * r["earth_rate_deg_h"].get<double>(), 1e-9);
  EXPECT_NEAR(k["bias_deg_h"].get<double>(), (g.bias_dps + g.scale_factor * earth_dps()) * 3600.0,
              2.0);
}

TEST(RunAnalysis, RepeatabilityAcrossACampaign) {
  store::RunStore s(":memory:");
  std::vector<store::RunId> ids;
  for (unsigned seed = 1; seed <= 3; ++seed)
    ids.push_back(make_run(s, ladder(), {1.0002 + 100e-6 * seed, 0.002 * seed, 0.01, seed}).run);
  make_run(s, ladder(), {1.0, 0.0, 0.01, 9}, "other");
  EXPECT_EQ(ra::campaign_runs(s, "c1"), ids);
  EXPECT_TRUE(ra::campaign_runs(s, "nope").empty());
  const auto j = ra::calibration_json(s, ids);
  ASSERT_EQ(j["runs"].size(), 3u);
  std::vector<double> sf, b;
  for (const auto& r : j["runs"]) {
    sf.push_back(r["scale_factor"].get<double>());
    b.push_back(r["bias_deg_h"].get<double>());
  }
  const auto sd = [](const std::vector<double>& v) {
    const double mean = std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
    double ss = 0;
    for (double x : v) ss += (x - mean) * (x - mean);
    return std::pair{mean, std::sqrt(ss / static_cast<double>(v.size() - 1))};
  };
  const auto& rep = j["repeatability"];
  EXPECT_EQ(rep["runs"], 3);
  EXPECT_NEAR(rep["scale_factor_sigma_ppm"].get<double>(), sd(sf).second / sd(sf).first * 1e6,
              1e-6);
  EXPECT_NEAR(rep["bias_sigma_deg_h"].get<double>(), sd(b).second, 1e-9);
  // Simulated spread: SF in 100 ppm steps (sigma 100 ppm), bias in 7.2 deg/h steps (sigma
  // 7.2 deg/h); each run's own estimate is good to ~3 ppm and ~0.5 deg/h (about 3 sigma here).
  EXPECT_NEAR(rep["scale_factor_sigma_ppm"].get<double>(), 100.0, 8.0);
  EXPECT_NEAR(rep["bias_sigma_deg_h"].get<double>(), 7.2, 1.5);
  EXPECT_EQ(j["pooled"]["segments"].size(), 30u);
  EXPECT_TRUE(j["pooled"]["same_mounting"].get<bool>());
}

TEST(RunAnalysis, CalibrationRefusesTooFewSegmentsAndUnknownRuns) {
  store::RunStore s(":memory:");
  const Made m = make_run(s, {{"rest", 0.0, 1.0, 5.0}, {"rate", 10.0, 1.0, 5.0}}, {1, 0, 0.01, 1});
  const store::RunId ids[] = {m.run};
  try {
    (void)ra::calibration_json(s, ids);
    FAIL() << "two segments calibrated";
  } catch (const ra::AnalysisError& e) {
    EXPECT_EQ(e.kind(), ra::AnalysisError::Kind::unusable_data);
    EXPECT_NE(std::string(e.what()).find("run 1"), std::string::npos) << e.what();
  }
  const store::RunId bad[] = {42};
  try {
    (void)ra::calibration_json(s, bad);
    FAIL();
  } catch (const ra::AnalysisError& e) {
    EXPECT_EQ(e.kind(), ra::AnalysisError::Kind::bad_request);
    EXPECT_NE(std::string(e.what()).find("no run 42"), std::string::npos) << e.what();
  }
}

TEST(RunAnalysis, SegmentMetricsEqualTheLibraryOnTheSameData) {
  store::RunStore s(":memory:");
  const Gyro g{1.0005, 0.003, 0.02, 5};
  const Made m = make_run(s, ladder(), g);
  ra::SegmentsRunOptions o;
  o.truth = ra::TruthModel::commanded;
  o.startup_s = 2.0;
  const auto j = ra::segments_json(s, m.run, o);
  ASSERT_EQ(j["series"], (nlohmann::ordered_json{"raw", "lp"}));
  EXPECT_EQ(j["truth"]["used"], "commanded");
  ASSERT_EQ(j["segments"].size(), 10u);

  std::vector<an::SegmentBounds> bounds;
  std::size_t b = 0;
  for (const auto& st : ladder()) {
    const auto n = static_cast<std::size_t>(std::lround((st.settle_s + st.dwell_s) * kFs));
    bounds.push_back({b, b + n, st.rate_dps});
    b += n;
  }
  const an::NamedSeries series[] = {{"raw", m.rate_dps}, {"lp", m.lowpass_dps}};
  an::SegmentMetricOptions mo;
  mo.startup_s = 2.0;
  const auto ref = an::segment_metrics(m.table_dps, series, bounds, kFs, mo);
  EXPECT_DOUBLE_EQ(j["eps_abs_dps"].get<double>(), ref.eps_abs_dps);
  for (std::size_t k = 0; k < bounds.size(); ++k) {
    const auto& seg = j["segments"][k];
    EXPECT_EQ(seg["first_sample_index"].get<std::size_t>(), bounds[k].begin);
    for (std::size_t f = 0; f < 2; ++f) {
      const auto& x = seg["metrics"][series[f].name];
      const auto& y = ref.per_filter[f][k];
      EXPECT_DOUBLE_EQ(x["rmse_full"].get<double>(), y.rmse_full) << k << " " << series[f].name;
      EXPECT_DOUBLE_EQ(x["rmse_steady"].get<double>(), y.rmse_steady);
      EXPECT_EQ(x["t_conv_s"].is_null(), !y.t_conv_s.has_value());
      if (y.t_conv_s) {
        EXPECT_DOUBLE_EQ(x["t_conv_s"].get<double>(), *y.t_conv_s);
      }
    }
  }
  // Against the commanded rate the raw steady error holds the bias and the scale-factor error:
  // at +100 deg/s about 0.05 + 0.003 + Earth deg/s, far above the 0.02 deg/s noise.
  EXPECT_GT(j["segments"][7]["metrics"]["raw"]["rmse_steady"].get<double>(), 0.04);
  // The calibrated truth takes them out: what is left is the noise.
  const auto c = ra::segments_json(s, m.run, {});
  EXPECT_EQ(c["truth"]["used"], "calibrated");
  EXPECT_NEAR(c["truth"]["scale_factor"].get<double>(), g.scale_factor, 1e-5);
  for (const auto& seg : c["segments"])
    EXPECT_NEAR(seg["metrics"]["raw"]["rmse_steady"].get<double>(), g.noise_dps, 0.15 * g.noise_dps)
        << seg["segment_index"];
}

TEST(RunAnalysis, SegmentsRefusesUnknownFilter) {
  store::RunStore s(":memory:");
  const Made m = make_run(s, ladder(), {1, 0, 0.01, 1});
  ra::SegmentsRunOptions o;
  o.filters = {"dfakf"};
  try {
    (void)ra::segments_json(s, m.run, o);
    FAIL();
  } catch (const ra::AnalysisError& e) {
    EXPECT_NE(std::string(e.what()).find("no filter 'dfakf' (its filters: lp)"), std::string::npos)
        << e.what();
  }
}

TEST(RunAnalysis, RefilterStoresWhatAnOfflineRunOfTheFilterGives) {
  store::RunStore s(":memory:");
  const Made m = make_run(s, ladder(), {1.0001, 0.01, 0.03, 2});
  const auto spec = ra::parse_filter_spec("ckf:label=ckf-q5,process_noise_dps2=1e-5");
  EXPECT_EQ(spec.type, "ckf");
  EXPECT_EQ(spec.label, "ckf-q5");
  EXPECT_EQ(spec.params.at("process_noise_dps2"), "1e-5");
  const auto res =
      ra::refilter(s, m.run, {spec, ra::parse_filter_spec("dfakf:ar_fit_samples=500")});
  ASSERT_EQ(res.added.size(), 2u);
  EXPECT_EQ(res.added[1].label, "dfakf");
  EXPECT_EQ(res.added[0].first_sample_index, m.first_dwell);

  const std::vector<double> fed(m.rate_dps.begin() + m.first_dwell, m.rate_dps.end());
  fogrig::filters::FilterParams base;
  base.fs_hz = kFs;
  const auto f = fogrig::filters::make_filter("ckf", {{"process_noise_dps2", "1e-5"}}, base);
  const auto expect = f->run(fed, fogrig::filters::Seconds(1.0 / kFs));
  const auto got = s.filtered(m.run, "ckf-q5");
  ASSERT_EQ(got.size(), expect.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    ASSERT_EQ(got.sample_index[i], m.first_dwell + static_cast<std::int64_t>(i));
    ASSERT_EQ(got.value[i], expect[i].value_dps) << i;
  }
  const auto filters = s.filters(m.run);
  ASSERT_EQ(filters.size(), 3u);
  EXPECT_EQ(filters[1].source, "refilter");
  EXPECT_EQ(filters[1].params_json, R"({"process_noise_dps2":"1e-5"})");
  // The new column starts at the first dwell: segments evaluates from there, equal to
  // segment_metrics() on the arrays from there (a NaN before would poison its prefix sums).
  ra::SegmentsRunOptions so;
  so.filters = {"ckf-q5"};
  so.truth = ra::TruthModel::commanded;
  so.startup_s = 2.0;
  const auto j = ra::segments_json(s, m.run, so);
  EXPECT_EQ(j["series"], (nlohmann::ordered_json{"raw", "ckf-q5"}));
  EXPECT_EQ(j["evaluation_start_sample_index"], m.first_dwell);
  const auto from = static_cast<std::size_t>(m.first_dwell);
  const std::vector<double> truth(m.table_dps.begin() + m.first_dwell, m.table_dps.end());
  std::vector<double> ckf;
  for (const auto& v : expect) ckf.push_back(v.value_dps);
  std::vector<an::SegmentBounds> bounds;
  std::size_t b = 0;
  for (const auto& st : ladder()) {
    const auto n = static_cast<std::size_t>(std::lround((st.settle_s + st.dwell_s) * kFs));
    if (b + n > from) bounds.push_back({std::max(b, from) - from, b + n - from, st.rate_dps});
    b += n;
  }
  const an::NamedSeries series[] = {{"raw", fed}, {"ckf-q5", ckf}};
  an::SegmentMetricOptions mo;
  mo.startup_s = 2.0;
  const auto ref = an::segment_metrics(truth, series, bounds, kFs, mo);
  ASSERT_EQ(j["segments"].size(), bounds.size());
  int converged = 0;
  for (std::size_t k = 0; k < bounds.size(); ++k) {
    const auto& x = j["segments"][k]["metrics"]["ckf-q5"];
    const auto& y = ref.per_filter[1][k];
    EXPECT_DOUBLE_EQ(x["rmse_full"].get<double>(), y.rmse_full);
    ASSERT_EQ(x["t_conv_s"].is_null(), !y.t_conv_s.has_value()) << k;
    if (y.t_conv_s) {
      EXPECT_DOUBLE_EQ(x["t_conv_s"].get<double>(), *y.t_conv_s);
      ++converged;
    }
  }
  EXPECT_GT(converged, 0);
}

// cskf refiltered over a run recorded without hint events (issue 17): its hints come from the
// segments, one per change of the input-axis rate, right before the command's settle start,
// and the stored values are an offline run of cskf given exactly those.
TEST(RunAnalysis, RefilterGivesCskfTheSegmentsCommandsWhenTheRunHasNoHintEvents) {
  store::RunStore s(":memory:");
  const Made m = make_run(s, ladder(), {1.0, 0.0, 0.038, 3});
  const auto res = ra::refilter(s, m.run, {ra::parse_filter_spec("cskf:ar_fit_samples=500"),
                                           ra::parse_filter_spec("ckf:label=ckf2")});
  ASSERT_EQ(res.added.size(), 2u);
  ASSERT_TRUE(res.added[0].hints.has_value());
  EXPECT_EQ(*res.added[0].hints, 9);  // 0 -> 10 -> -10 -> ... -> -100 -> 0
  EXPECT_EQ(res.added[0].hint_source, "segments");
  EXPECT_FALSE(res.added[1].hints.has_value());  // the CKF takes none

  std::vector<fogrig::filters::CommandHint> hints;
  double prev = 0.0;
  for (const auto& g : s.segments(m.run)) {
    if (*g.input_axis_rate_dps != prev) {
      fogrig::filters::CommandHint h;
      h.sample = static_cast<double>(*g.settle_start_index - 1 - m.first_dwell);
      h.delta_dps = *g.input_axis_rate_dps - prev;
      h.accel_dps2 = 0.0;  // no plan text in this run: the filter's accel_dps2
      hints.push_back(h);
    }
    prev = *g.input_axis_rate_dps;
  }
  ASSERT_EQ(hints.size(), 9u);
  const std::vector<double> fed(m.rate_dps.begin() + m.first_dwell, m.rate_dps.end());
  fogrig::filters::FilterParams base;
  base.fs_hz = kFs;
  const auto f = fogrig::filters::make_filter("cskf", {{"ar_fit_samples", "500"}}, base);
  const auto expect = f->run(fed, fogrig::filters::Seconds(1.0 / kFs), hints);
  const auto got = s.filtered(m.run, "cskf");
  ASSERT_EQ(got.size(), expect.size());
  std::size_t flagged = 0;
  for (std::size_t i = 0; i < got.size(); ++i) {
    ASSERT_EQ(got.value[i], expect[i].value_dps) << i;
    flagged += got.flag[i] != 0;
  }
  // Each step (no ramp in this run) is a window of 2d + |dW|/a + m around its command.
  EXPECT_GE(flagged, 9u * 15u);
  const auto blind = f->run(fed, fogrig::filters::Seconds(1.0 / kFs));
  EXPECT_NE(blind[static_cast<std::size_t>(hints[0].sample) + 2].value_dps,
            expect[static_cast<std::size_t>(hints[0].sample) + 2].value_dps);
}

// Frames that never arrived (a gap, table gaps) are one missing measurement each for the live
// filters (FilterPipeline::push_missing): refilter gives the offline filters the same input, so
// a refiltered column equals the live one after a gap too (it did not: the filter stepped over
// the gap as if no time had passed, and cskf's live and refiltered columns parted after a stall).
TEST(RunAnalysis, RefilterGivesTheFiltersAMissingMeasurementPerLostFrameAsLive) {
  store::RunStore s(":memory:");
  Made m = make_run(s, ladder(), {1.0001, 0.01, 0.03, 4});
  // The same run with a 37-frame gap before sample 2000 (inside a dwell): a second run whose
  // samples are the first one's, device time and sequence jumping over the lost frames.
  constexpr std::int64_t kGapAt = 2000, kLost = 37;
  store::NewRun nr;
  nr.plan_name = "gap";
  nr.gyro_rate_hz = kFs;
  nr.step_count = 1;
  nr.devices_json =
      R"({"mounting":{"input_axis":1,"polarity":1,"orientation":"up","latitude_deg":45.0}})";
  const auto run = s.create_run(nr);
  {
    store::RunRecorder rec(s, run, {});
    store::SegmentStart ss;
    ss.kind = "rest";
    ss.commanded_rate_dps = 0.0;
    ss.input_axis_rate_dps = 0.0;
    ss.settle_start_index = 0;
    ss.settle_start_t_ns = 0;
    const auto seg = rec.begin_segment(ss);
    rec.mark_dwell_start(seg, 0, 0);
    for (std::int64_t k = 0; k < static_cast<std::int64_t>(m.rate_dps.size()); ++k) {
      add_sample_after_gap(rec, seg, k, kGapAt, kLost, m.rate_dps[static_cast<std::size_t>(k)]);
      if (HasFatalFailure()) return;
    }
    const auto n = static_cast<std::int64_t>(m.rate_dps.size());
    rec.mark_dwell_end(seg, n, std::llround(static_cast<double>(n + kLost) / kFs * 1e9));
    rec.end_segment(seg, store::SegmentStatus::complete);
    rec.finish(store::RunStatus::completed);
  }
  ASSERT_EQ(s.gaps(run).size(), 1u);
  (void)ra::refilter(s, run, {ra::parse_filter_spec("ckf")});

  // What the live pipeline gives: every sample pushed in order, a NaN per lost frame.
  fogrig::filters::FilterParams base;
  base.fs_hz = kFs;
  const auto f = fogrig::filters::make_filter("ckf", {}, base);
  const fogrig::filters::Seconds dt(1.0 / kFs);
  std::vector<double> expect;
  std::size_t pushed = 0;
  std::vector<std::int64_t> raw_of;
  const auto take = [&](std::span<const fogrig::filters::FilterOutput> outs) {
    for (const auto& o : outs)
      if (raw_of[o.sample_index] >= 0) expect.push_back(o.value_dps);
  };
  for (std::size_t k = 0; k < m.rate_dps.size(); ++k) {
    if (static_cast<std::int64_t>(k) == kGapAt)
      for (std::int64_t i = 0; i < kLost; ++i) {
        raw_of.push_back(-1);
        ++pushed;
        take(f->push(std::nan(""), dt));
      }
    raw_of.push_back(static_cast<std::int64_t>(k));
    ++pushed;
    take(f->push(m.rate_dps[k], dt));
  }
  take(f->finish());
  EXPECT_EQ(pushed, m.rate_dps.size() + kLost);
  const auto got = s.filtered(run, "ckf");
  ASSERT_EQ(got.size(), m.rate_dps.size());  // no rows for the lost frames
  ASSERT_EQ(expect.size(), got.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    ASSERT_EQ(got.sample_index[i], static_cast<std::int64_t>(i));
    ASSERT_EQ(got.value[i], expect[i]) << "sample " << i;
  }
  // And the gap mattered: without the missing measurements the values after it differ.
  const auto blind = f->run(m.rate_dps, dt);
  EXPECT_NE(blind[static_cast<std::size_t>(kGapAt)].value_dps,
            expect[static_cast<std::size_t>(kGapAt)]);
}

TEST(RunAnalysis, RefilterChecksEverythingBeforeWriting) {
  store::RunStore s(":memory:");
  const Made m = make_run(s, ladder(), {1, 0, 0.01, 1});
  const auto refused = [&](std::vector<ra::FilterSpec> specs, const std::string& what) {
    try {
      (void)ra::refilter(s, m.run, specs);
      ADD_FAILURE() << "accepted: " << what;
    } catch (const ra::AnalysisError& e) {
      EXPECT_EQ(e.kind(), ra::AnalysisError::Kind::bad_request);
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
    EXPECT_EQ(s.filters(m.run).size(), 1u) << "written despite: " << what;
  };
  // The good first spec is not written when the second is bad.
  refused({ra::parse_filter_spec("ckf"), ra::parse_filter_spec("kalman")},
          "unknown filter type 'kalman'");
  refused({ra::parse_filter_spec("ckf"), ra::parse_filter_spec("dfakf:windw=5")},
          "parameter 'windw'");
  refused({ra::parse_filter_spec("ckf:label=lp")}, "already has a filter labelled 'lp'");
  refused({ra::parse_filter_spec("ckf"), ra::parse_filter_spec("ckf")}, "two filters labelled");
  refused({ra::parse_filter_spec("ckf:fs_hz=200")}, "fs_hz");
  EXPECT_THROW((void)ra::parse_filter_spec("ckf:q_process_dps2"), ra::AnalysisError);
  EXPECT_THROW((void)ra::parse_filter_spec(":a=1"), ra::AnalysisError);
}

TEST(RunAnalysis, AllanOfAStaticRunGivesTheWhiteNoiseAngleRandomWalk) {
  store::RunStore s(":memory:");
  const double sigma = 0.01;  // deg/s per sample at 100 Hz: N = sigma / sqrt(fs) * 60 deg/sqrt(h)
  const Made m =
      make_run(s, {{"rest", 0.0, 1.0, 600.0}, {"rate", 10.0, 1.0, 5.0}}, {1.0, 0.01, sigma, 11});
  ra::AllanRunOptions o;
  o.segment = 0;
  const auto j = ra::allan_json(s, m.run, o);
  EXPECT_EQ(j["n"], 60000);
  EXPECT_EQ(j["signal"], "raw");
  EXPECT_EQ(j["first_sample_index"], 100);
  const double n_expect = sigma / std::sqrt(kFs) * 60.0;
  EXPECT_NEAR(j["terms"]["N_deg_rt_h"].get<double>(), n_expect, 0.05 * n_expect);
  EXPECT_TRUE(j["terms"]["K_deg_h15"].is_null());
  ASSERT_GE(j["lines"].size(), 1u);
  const auto& line = j["lines"][0];
  EXPECT_EQ(line["term"], "N");
  EXPECT_EQ(line["slope"], -0.5);
  // The N line at tau = 1 s is the ADEV of white noise there: sigma / sqrt(fs).
  EXPECT_NEAR(line["coefficient"].get<double>(), sigma / std::sqrt(kFs), 0.05 * sigma / 10.0);
  ASSERT_EQ(j["tau"].size(), j["adev"].size());
  for (std::size_t i = 0; i < j["tau"].size(); ++i) {
    EXPECT_LE(j["adev_lo"][i].get<double>(), j["adev"][i].get<double>());
    EXPECT_GE(j["adev_hi"][i].get<double>(), j["adev"][i].get<double>());
  }
  // A filter's values, and bad requests.
  o.filter = "lp";
  EXPECT_EQ(ra::allan_json(s, m.run, o)["signal"], "lp");
  o.filter = "nope";
  EXPECT_THROW((void)ra::allan_json(s, m.run, o), ra::AnalysisError);
  o.filter = "";
  o.segment = 9;
  EXPECT_THROW((void)ra::allan_json(s, m.run, o), ra::AnalysisError);
}

// ---- issue 16 §2: Allan deviation of a stored run's static data ------------------------------

// Every top-level key `allan RUN --json` had before (docs/analysis.md) is still there, for the
// longest rest; every rest is under `rests`; the segments used are named.
TEST(RunAnalysis, AllanDefaultsToTheRestDwellsAndKeepsEveryKey) {
  store::RunStore s(":memory:");
  const Made m = make_run(s, {{"rest", 0.0, 1.0, 60.0}, {"rate", 10.0, 1.0, 5.0},
                              {"rest", 0.0, 1.0, 90.0}, {"rate", -10.0, 1.0, 5.0}},
                          {1.0, 0.01, 0.01, 21});
  const auto j = ra::allan_json(s, m.run, {});
  for (const char* key : {"run_id", "signal", "segment", "first_sample_index", "n", "fs", "unit",
                          "kind", "confidence", "tau", "adev", "adev_lo", "adev_hi", "m", "edf",
                          "noise", "noise_identified", "method", "terms", "terms_slope",
                          "terms_fit", "lines"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["source"], "rests");
  ASSERT_EQ(j["rests"].size(), 2u);
  EXPECT_EQ(j["segment"]["segment_index"], 2);  // the longer rest is the result
  EXPECT_EQ(j["n"], 9000);
  EXPECT_EQ(j["rests"][0]["segment_index"], 0);
  EXPECT_EQ(j["rests"][0]["n"], 6000);
  EXPECT_EQ(j["rests"][0]["longest"], false);
  EXPECT_EQ(j["rests"][1]["longest"], true);
  EXPECT_EQ(j["segments_used"].size(), 2u);
  EXPECT_EQ(j["stretch_count"], 1);
  // Each rest's N: sigma / sqrt(fs) * 60 = 0.06 deg/sqrt(h), within 3 stated sigmas.
  for (const auto& r : j["rests"]) {
    const double n = r["terms"]["N_deg_rt_h"].get<double>();
    const double sn = r["terms_sigma"]["N_deg_rt_h"].get<double>();
    EXPECT_NEAR(n, 0.06, 3.0 * sn) << r["segment_index"];
    EXPECT_LT(sn, 0.03 * 0.06);
    EXPECT_EQ(r["terms_status"]["N_deg_rt_h"], "identified");
    EXPECT_TRUE(r["terms"]["K_deg_h15"].is_null());
    EXPECT_TRUE(r["terms"]["R_deg_h2"].is_null());
  }
  // The whole run: its steps are said, and nothing is fitted to them.
  ra::AllanRunOptions w;
  w.whole_run = true;
  const auto wj = ra::allan_json(s, m.run, w);
  EXPECT_EQ(wj["rate_steps"], true);
  ASSERT_EQ(wj["warnings"].size(), 1u);
  EXPECT_NE(wj["warnings"][0].get<std::string>().find("has rate steps (2 segment(s)"),
            std::string::npos)
      << wj["warnings"][0];
  for (const auto& [k, v] : wj["terms"].items()) EXPECT_TRUE(v.is_null()) << k;
  EXPECT_TRUE(wj["lines"].empty());
  EXPECT_EQ(wj["terms_status"]["R_deg_h2"], "rate_steps");
  w.segment = 1;
  EXPECT_THROW((void)ra::allan_json(s, m.run, w), ra::AnalysisError);
}

TEST(RunAnalysis, AllanOfARunWithoutARestIsRefusedNamingBothOptions) {
  store::RunStore s(":memory:");
  const Made m = make_run(s, {{"rate", 10.0, 1.0, 20.0}, {"rate", -10.0, 1.0, 20.0}},
                          {1.0, 0.01, 0.01, 22});
  try {
    (void)ra::allan_json(s, m.run, {});
    ADD_FAILURE() << "accepted";
  } catch (const ra::AnalysisError& e) {
    EXPECT_EQ(e.kind(), ra::AnalysisError::Kind::unusable_data);
    const std::string msg = e.what();
    EXPECT_NE(msg.find("no rest dwell"), std::string::npos) << msg;
    EXPECT_NE(msg.find("--segment N"), std::string::npos) << msg;
    EXPECT_NE(msg.find("--whole-run"), std::string::npos) << msg;
  }
  ra::AllanRunOptions o;
  o.segment = 1;  // a constant-rate dwell: fine
  EXPECT_EQ(ra::allan_json(s, m.run, o)["source"], "segment");
}

// A gap (table gaps) inside a rest cuts it into two stretches whose Allan sums are pooled: the
// result is the curve without the step over the gap (here the rate jumps by 2 deg/s there, as
// a drifting gyro would over a long stall); joined, the step dominated. A NaN value cuts too.
TEST(RunAnalysis, AGapInsideARestCutsItIntoPooledStretches) {
  store::RunStore s(":memory:");
  constexpr std::int64_t kN = 20000, kGapAt = 8000, kLost = 50, kNaNAt = 15000;
  store::NewRun nr;
  nr.plan_name = "gap";
  nr.gyro_rate_hz = kFs;
  nr.step_count = 1;
  const auto run = s.create_run(nr);
  std::mt19937_64 rng(23);
  std::normal_distribution<double> noise(0.0, 0.01);
  {
    store::RunRecorder rec(s, run, {});
    store::SegmentStart ss;
    ss.kind = "rest";
    ss.commanded_rate_dps = 0.0;
    ss.input_axis_rate_dps = 0.0;
    const auto seg = rec.begin_segment(ss);
    rec.mark_dwell_start(seg, 0, 0);
    for (std::int64_t k = 0; k < kN; ++k) {
      const double rate =
          (k == kNaNAt ? std::nan("") : 0.0) + (k >= kGapAt ? 2.0 : 0.0) + noise(rng);
      add_sample_after_gap(rec, seg, k, kGapAt, kLost, rate);
      if (HasFatalFailure()) return;
    }
    rec.mark_dwell_end(seg, kN, std::llround(static_cast<double>(kN + kLost) / kFs * 1e9));
    rec.end_segment(seg, store::SegmentStatus::complete);
    rec.finish(store::RunStatus::completed);
  }
  const auto j = ra::allan_json(s, run, {});
  ASSERT_EQ(j["stretch_count"], 3);
  EXPECT_EQ(j["stretches"][0]["last_sample_index"], kGapAt - 1);
  EXPECT_EQ(j["stretches"][1]["first_sample_index"], kGapAt);
  EXPECT_EQ(j["stretches"][1]["last_sample_index"], kNaNAt - 1);
  EXPECT_EQ(j["stretches"][2]["first_sample_index"], kNaNAt + 1);
  EXPECT_EQ(j["cuts"]["gaps"], 1);
  EXPECT_EQ(j["cuts"]["missing_values"], 1);
  EXPECT_EQ(j["cuts"]["samples_left_out"], 1);
  EXPECT_EQ(j["n"], kN - 1);
  EXPECT_EQ(j["rests"][0]["stretch_count"], 3);
  // White 0.01 deg/s at 100 Hz: N = 0.06 deg/sqrt(h), the step not in it.
  const double n = j["terms"]["N_deg_rt_h"].get<double>();
  EXPECT_NEAR(n, 0.06, 3.0 * j["terms_sigma"]["N_deg_rt_h"].get<double>());
  for (std::size_t i = 0; i < j["tau"].size(); ++i) {
    const double white = 0.01 / std::sqrt(j["m"][i].get<double>());
    EXPECT_LT(j["adev"][i].get<double>(), 2.0 * white) << "tau " << j["tau"][i];
  }
  EXPECT_TRUE(j["terms"]["K_deg_h15"].is_null());
  EXPECT_TRUE(j["terms"]["R_deg_h2"].is_null());
}
