// The seed paper's published tables as transcribed (paper_tables.hpp), checked against the
// ranges docs/algorithms.md §11.1-11.3 reads off them, and the §11.5 synthetic measurement.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "fogrig/filters/analysis/allan.hpp"
#include "fogrig/filters/analysis/paper_tables.hpp"
#include "fogrig/filters/analysis/synthetic.hpp"

namespace an = fogrig::filters::analysis;
namespace paper = fogrig::filters::analysis::paper;

TEST(PaperTables, Table2MatchesTheOrderingReadOffInAlgorithmsMd) {
  const auto& t = paper::kTable2;
  EXPECT_EQ(t.front().rate_dps, 50.0);
  EXPECT_EQ(t.back().rate_dps, -50.0);
  // First segment: CKF 0.0055 > the three RWE-family filters, identical 0.0040.
  EXPECT_EQ(t[0].filter[0], 0.0055);
  EXPECT_EQ(t[0].filter[1], 0.0040);
  EXPECT_EQ(t[0].filter[2], 0.0040);
  EXPECT_EQ(t[0].filter[3], 0.0040);
  for (std::size_t i = 1; i < t.size(); ++i) {
    EXPECT_GE(t[i].filter[3], 0.0032) << i;  // DFAKF 0.0032-0.0046, the lowest
    EXPECT_LE(t[i].filter[3], 0.0046) << i;
    EXPECT_LE(t[i].filter[3], *std::min_element(t[i].filter.begin(), t[i].filter.end())) << i;
    EXPECT_GE(t[i].filter[0], 0.0064) << i;  // CKF flat 0.0064-0.0073
    EXPECT_LE(t[i].filter[0], 0.0073) << i;
    EXPECT_GE(t[i].input, 0.0349) << i;  // docs/algorithms.md rounds the 0.0349 row to 0.035
    EXPECT_LE(t[i].input, 0.156) << i;
  }
  EXPECT_EQ(t[1].filter[1], 4.6724);  // RWE-AKFG after +50 -> +20
  EXPECT_EQ(t[15].filter[1], 4.6649);
}

TEST(PaperTables, Table3MatchesTheOrderingReadOffInAlgorithmsMd) {
  const auto& t = paper::kTable3;
  const auto steps = an::paper_table3_steps();
  ASSERT_EQ(steps.size(), t.size());
  for (std::size_t i = 0; i < t.size(); ++i) {
    EXPECT_EQ(steps[i].rate_dps, t[i].rate_dps) << i;
    EXPECT_LT(t[i].filter[2], t[i].filter[0]) << i;  // DMAKF < CKF in all 26 rows
  }
  for (std::size_t i = 1; i < t.size(); ++i) {
    EXPECT_LT(t[i].filter[3], t[i].filter[2]) << i;  // DFAKF < DMAKF < CKF
    EXPECT_GE(t[i].filter[3], 0.0049) << i;
    EXPECT_LE(t[i].filter[3], 0.0085) << i;
  }
  // RWE-AKFG rises monotonically from -6 on (rows 5 .. 24).
  for (std::size_t i = 6; i < 25; ++i) EXPECT_GT(t[i].filter[1], t[i - 1].filter[1]) << i;
  EXPECT_EQ(t[25].filter[1], 43.2174);
}

TEST(PaperTables, Table1) {
  ASSERT_EQ(paper::kTable1.size(), 5u);
  EXPECT_EQ(paper::kTable1[0].method, "Input");
  EXPECT_EQ(paper::kTable1[0].n_deg_rt_h, 2.829e-3);
  EXPECT_EQ(paper::kTable1[4].b_deg_h, 2.264e-6);
}

TEST(PaperMeasurement, WhiteNoiseAndDriftOfTheRequestedSize) {
  const auto p = an::ramped_profile(an::paper_table2_steps(), 100.0, 80.0);
  ASSERT_EQ(p.onsets.size(), 16u);
  EXPECT_EQ(p.truth_dps.size(), static_cast<std::size_t>((61 + 15 * 20) * 100));
  an::PaperNoise noise;
  const auto y = an::paper_measurement(p.truth_dps, 100.0, noise, 42);
  ASSERT_EQ(y.size(), p.truth_dps.size());
  std::vector<double> err(y.size());
  for (std::size_t k = 0; k < y.size(); ++k) err[k] = y[k] - p.truth_dps[k];
  // ADEV at one sample: white sigma (the drift adds ~1e-4 of it).
  const std::size_t m1[] = {1};
  const auto a = an::overlapping_adev(err, 100.0, m1);
  EXPECT_NEAR(a[0].adev / noise.white_sigma_dps, 1.0, 0.02);
  // Same seed, same data; another seed, other data.
  EXPECT_EQ(an::paper_measurement(p.truth_dps, 100.0, noise, 42), y);
  EXPECT_NE(an::paper_measurement(p.truth_dps, 100.0, noise, 43), y);
}
