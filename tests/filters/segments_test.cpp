// Segment metrics of docs/algorithms.md §10 on constructed estimates whose RMSE and convergence
// time are known in closed form.
#include "fogrig/filters/analysis/segments.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>

#include "fogrig/filters/analysis/synthetic.hpp"

namespace an = fogrig::filters::analysis;

namespace {

constexpr double kFs = 100.0;

// A first-order lag of the truth with time constant tau_s (exact for steps between samples).
std::vector<double> lag(const std::vector<double>& truth, double tau_s) {
  std::vector<double> out(truth.size());
  const double a = std::exp(-1.0 / (kFs * tau_s));
  double y = truth.front();
  for (std::size_t k = 0; k < truth.size(); ++k) {
    y = a * y + (1.0 - a) * truth[k];
    out[k] = y;
  }
  return out;
}

}  // namespace

TEST(Segments, FindsRunsOfConstantCommand) {
  const std::vector<double> c{0, 0, 5, 5, 5, -5, 0};
  const auto s = an::find_constant_segments(c);
  ASSERT_EQ(s.size(), 4u);
  EXPECT_EQ(s[0].begin, 0u);
  EXPECT_EQ(s[0].end, 2u);
  EXPECT_EQ(s[1].commanded_dps, 5.0);
  EXPECT_EQ(s[1].end, 5u);
  EXPECT_EQ(s[3].begin, 6u);
  EXPECT_EQ(s[3].end, 7u);
  EXPECT_TRUE(an::find_constant_segments({}).empty());
}

TEST(SegmentMetrics, RmseFullAndSteadyOfAConstantError) {
  const std::vector<an::ProfileStep> steps{{0, 30}, {10, 20}};
  const auto p = an::ramped_profile(steps, kFs, 1e9);  // instantaneous steps
  auto est = p.truth_dps;
  // Error 0.3 during the first 2 s after the onset, 0.01 elsewhere.
  for (std::size_t k = 0; k < est.size(); ++k) {
    const bool transient = k >= 3000 && k < 3200;
    est[k] += transient ? 0.3 : 0.01;
  }
  const an::NamedSeries f[] = {{"f", est}};
  const auto seg = an::find_constant_segments(p.commanded_dps);
  const auto r = an::segment_metrics(p.truth_dps, f, seg, kFs);
  ASSERT_EQ(r.per_filter.size(), 1u);
  ASSERT_EQ(r.per_filter[0].size(), 2u);
  const auto& m = r.per_filter[0][1];
  EXPECT_EQ(m.n_full, 2000u);
  EXPECT_NEAR(m.rmse_full, std::sqrt((200 * 0.09 + 1800 * 1e-4) / 2000.0), 1e-12);
  EXPECT_EQ(m.n_steady, 2000u - 200u - 50u);
  EXPECT_NEAR(m.rmse_steady, 0.01, 1e-12);  // the guard hides the transient
  EXPECT_DOUBLE_EQ(m.step_dps, 10.0);
  EXPECT_FALSE(r.per_filter[0][0].t_conv_s);  // no step before the first segment
}

TEST(SegmentMetrics, ConvergenceTimeOfAFirstOrderLag) {
  // Step of S = 50 deg/s, lag tau: error S exp(-t/tau), band 2 % of S (noise-free first
  // segment: eps_abs is tiny): T_conv = tau ln(50) (+ about one sample, + the smoothing).
  const std::vector<an::ProfileStep> steps{{0, 30}, {50, 20}, {-50, 20}};
  const auto p = an::ramped_profile(steps, kFs, 1e9);
  const auto seg = an::find_constant_segments(p.commanded_dps);
  const auto fast = lag(p.truth_dps, 0.2);
  const auto slow = lag(p.truth_dps, 2.0);
  const auto stuck = std::vector<double>(p.truth_dps.size(), 0.0);
  const an::NamedSeries f[] = {{"fast", fast}, {"slow", slow}, {"stuck", stuck}};
  const auto r = an::segment_metrics(p.truth_dps, f, seg, kFs);
  EXPECT_LT(r.eps_abs_dps, 1e-9);
  const double fast_expected = 0.2 * std::log(50.0);
  ASSERT_TRUE(r.per_filter[0][1].t_conv_s);
  EXPECT_NEAR(*r.per_filter[0][1].t_conv_s, fast_expected, 0.03);
  EXPECT_DOUBLE_EQ(r.per_filter[0][1].band_dps, 1.0);
  // The 100 deg/s step: band 2, same ln(50).
  ASSERT_TRUE(r.per_filter[0][2].t_conv_s);
  EXPECT_NEAR(*r.per_filter[0][2].t_conv_s, fast_expected, 0.03);
  ASSERT_TRUE(r.per_filter[1][1].t_conv_s);
  EXPECT_NEAR(*r.per_filter[1][1].t_conv_s, 2.0 * std::log(50.0), 0.05);
  EXPECT_FALSE(r.per_filter[2][1].t_conv_s);
  EXPECT_TRUE(r.per_filter[2][1].conv_beyond_segment);
}

TEST(SegmentMetrics, EpsAbsFromTheNoisiestFilterInTheFirstSegment) {
  const std::vector<an::ProfileStep> steps{{0, 60}, {2, 20}};
  const auto p = an::ramped_profile(steps, kFs, 1e9);
  const auto seg = an::find_constant_segments(p.commanded_dps);
  std::mt19937_64 rng(1);
  std::normal_distribution<double> g(0.0, 1.0);
  auto quiet = p.truth_dps, noisy = p.truth_dps;
  for (std::size_t k = 0; k < quiet.size(); ++k) {
    quiet[k] += 0.01 * g(rng);
    noisy[k] += 0.02 * g(rng);
  }
  const an::NamedSeries f[] = {{"quiet", quiet}, {"noisy", noisy}};
  const auto r = an::segment_metrics(p.truth_dps, f, seg, kFs);
  EXPECT_NEAR(r.eps_abs_dps, 4 * 0.02, 4 * 0.02 * 0.05);
  // Both filters are in the band from the onset (no lag): T_conv = 0.
  for (int fi = 0; fi < 2; ++fi) {
    ASSERT_TRUE(r.per_filter[fi][1].t_conv_s);
    EXPECT_LT(*r.per_filter[fi][1].t_conv_s, 0.05);
    EXPECT_DOUBLE_EQ(r.per_filter[fi][1].band_dps, r.eps_abs_dps);  // 2 % of 2 is below eps_abs
  }
}

TEST(SegmentMetrics, ALateExcursionDoesNotMoveTConvButAHoldMustFitBeforeTheNextOnset) {
  const std::vector<an::ProfileStep> steps{{0, 30}, {20, 10}, {0, 3.0}, {5, 10}};
  const auto p = an::ramped_profile(steps, kFs, 1e9);
  const auto seg = an::find_constant_segments(p.commanded_dps);
  auto est = lag(p.truth_dps, 0.2);
  for (std::size_t k = 3600; k < 3610; ++k) est[k] += 5.0;  // 6 s after the 20 deg/s onset
  const an::NamedSeries f[] = {{"f", est}};
  const auto r = an::segment_metrics(p.truth_dps, f, seg, kFs);
  ASSERT_TRUE(r.per_filter[0][1].t_conv_s);
  EXPECT_NEAR(*r.per_filter[0][1].t_conv_s, 0.2 * std::log(50.0), 0.03);
  // The 3 s segment: converging at ~0.8 s, a 2 s hold would end at 2.8 s > 3 - 0.5 s.
  EXPECT_FALSE(r.per_filter[0][2].t_conv_s);
  EXPECT_TRUE(r.per_filter[0][2].conv_beyond_segment);
}

// Issue 16: one NaN early in a series (a missing filter value, a NULL sample) made every later
// T_conv "beyond segment" through the prefix sums of the smoothed error. A missing value now
// only leaves its own window; RMSEs are over the samples with a value.
TEST(SegmentMetrics, AnEarlyNanDoesNotSpoilTheLaterSegments) {
  const std::vector<an::ProfileStep> steps{{0, 30}, {50, 20}, {-50, 20}, {10, 20}};
  const auto p = an::ramped_profile(steps, kFs, 1e9);
  const auto seg = an::find_constant_segments(p.commanded_dps);
  const auto clean = lag(p.truth_dps, 0.2);
  auto holed = clean;
  holed[100] = std::nan("");   // 1 s into the first segment, long before the first step
  holed[4500] = std::nan("");  // inside the second segment, after its convergence
  const an::NamedSeries f[] = {{"clean", clean}, {"holed", holed}};
  const auto r = an::segment_metrics(p.truth_dps, f, seg, kFs);
  EXPECT_TRUE(std::isfinite(r.eps_abs_dps));
  for (std::size_t s = 1; s < seg.size(); ++s) {
    ASSERT_TRUE(r.per_filter[1][s].t_conv_s) << "segment " << s;
    EXPECT_FALSE(r.per_filter[1][s].conv_beyond_segment) << "segment " << s;
    EXPECT_NEAR(*r.per_filter[1][s].t_conv_s, *r.per_filter[0][s].t_conv_s, 1e-9) << s;
  }
  // The RMSEs leave the missing sample out: the same as without it, one sample fewer.
  EXPECT_EQ(r.per_filter[1][0].n_full, r.per_filter[0][0].n_full - 1);
  EXPECT_TRUE(std::isfinite(r.per_filter[1][0].rmse_full));
  EXPECT_NEAR(r.per_filter[1][1].rmse_steady, r.per_filter[0][1].rmse_steady, 1e-6);
  EXPECT_EQ(r.per_filter[1][1].n_steady, r.per_filter[0][1].n_steady - 1);
  // A series without any value in a segment: NaN RMSE there, no T_conv, no exception.
  std::vector<double> gone = clean;
  for (std::size_t k = seg[2].begin; k < seg[2].end; ++k) gone[k] = std::nan("");
  const an::NamedSeries g[] = {{"gone", gone}};
  const auto q = an::segment_metrics(p.truth_dps, g, seg, kFs);
  EXPECT_TRUE(std::isnan(q.per_filter[0][2].rmse_full));
  EXPECT_EQ(q.per_filter[0][2].n_full, 0u);
  EXPECT_TRUE(q.per_filter[0][2].conv_beyond_segment);
  ASSERT_TRUE(q.per_filter[0][3].t_conv_s);  // and the next segment converges as before
  // (within a sample or two: its smoothing window no longer reaches back into the segment)
  EXPECT_NEAR(*q.per_filter[0][3].t_conv_s, *r.per_filter[0][3].t_conv_s, 0.025);
}

TEST(SegmentMetrics, RejectsMismatchedSeries) {
  const std::vector<double> truth(100, 0.0), est(99, 0.0);
  const an::NamedSeries f[] = {{"short", est}};
  const an::SegmentBounds seg[] = {{0, 100, 0.0}};
  EXPECT_THROW((void)an::segment_metrics(truth, f, seg, kFs), std::invalid_argument);
  const an::NamedSeries g[] = {{"ok", truth}};
  const an::SegmentBounds bad[] = {{0, 101, 0.0}};
  EXPECT_THROW((void)an::segment_metrics(truth, g, bad, kFs), std::invalid_argument);
}

TEST(RampedProfile, RampsAtTheAccelerationLimitAndMarksOnsets) {
  const std::vector<an::ProfileStep> steps{{0, 1}, {10, 1}};
  const auto p = an::ramped_profile(steps, 100.0, 50.0);  // 0.5 deg/s per sample
  ASSERT_EQ(p.truth_dps.size(), 200u);
  EXPECT_EQ(p.onsets, (std::vector<std::size_t>{0, 100}));
  EXPECT_DOUBLE_EQ(p.truth_dps[100], 0.5);
  EXPECT_DOUBLE_EQ(p.truth_dps[119], 10.0);
  EXPECT_DOUBLE_EQ(p.truth_dps[118], 9.5);
  EXPECT_DOUBLE_EQ(p.commanded_dps[100], 10.0);
  EXPECT_EQ(an::paper_table2_steps().size(), 16u);
  const auto t3 = an::paper_table3_steps();
  ASSERT_EQ(t3.size(), 26u);
  EXPECT_EQ(t3[1].rate_dps, -2.0);
  EXPECT_EQ(t3[24].rate_dps, 200.0);
  EXPECT_EQ(t3[25].rate_dps, 0.0);
}
