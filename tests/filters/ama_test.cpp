// AMA detector (docs/algorithms.md §3, §8.4 a): §11.4 items 2-3 on synthetic data, the false-alarm
// floor, and the fixed-lag stream against the offline frames.
#include "fogrig/filters/ama.hpp"

#include <gtest/gtest.h>

#include <utility>
#include <vector>

#include "synthetic.hpp"

namespace fl = fogrig::filters;
using fl::test::make_record;
using fl::test::Profile;

namespace {

using Runs = std::vector<std::pair<std::size_t, std::size_t>>;

Runs runs_of(const std::vector<std::uint8_t>& f) {
  Runs r;
  for (std::size_t k = 0; k < f.size(); ++k)
    if (f[k] && (k == 0 || !f[k - 1])) {
      std::size_t e = k;
      while (e < f.size() && f[e]) ++e;
      r.emplace_back(k, e);
    }
  return r;
}

std::size_t count(const std::vector<std::uint8_t>& f) {
  std::size_t n = 0;
  for (auto v : f) n += v;
  return n;
}

std::vector<std::uint8_t> live_flags(const std::vector<double>& x, std::size_t q,
                                     const fl::AmaParams& p, std::vector<double>* s2 = nullptr) {
  fl::FixedLagAma ama(q, p);
  std::vector<fl::FixedLagAma::Flag> out;
  for (double v : x) ama.push(v, out);
  ama.finish(out);
  std::vector<std::uint8_t> f(out.size());
  for (std::size_t i = 0; i < out.size(); ++i) {
    EXPECT_EQ(out[i].index, i);
    f[i] = out[i].flag ? 1 : 0;
    if (s2) s2->push_back(out[i].s2);
  }
  return f;
}

Profile static_profile(std::uint64_t seed, double sigma) {
  Profile p;
  p.rates_dps = {0.0};
  p.first_segment_s = 10 * 40.96;  // 10 frames of 4096 samples at 100 Hz
  p.sigma_dps = sigma;
  p.seed = seed;
  return p;
}

Profile table2_profile(double sigma) {
  Profile p;
  p.rates_dps = fl::test::table2_rates();
  p.sigma_dps = sigma;
  return p;
}

}  // namespace

// §11.4 item 2: "AMA gives 0 flags" on static data, offline and live. The AMA is scale-free, so
// sigma only matters through the (small) drift; three seeds of 10 frames each.
TEST(Ama, StaticNoiseGivesNoDetections) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const auto r = make_record(static_profile(seed, 0.3));
    const fl::AmaParams p;
    EXPECT_EQ(count(fl::ama_detect(r.z, 10, p)), 0u) << "seed " << seed;
    EXPECT_EQ(count(live_flags(r.z, 10, p)), 0u) << "seed " << seed;
  }
}

// Without the floor, lambda = 3 mean(s^2) flags noise (docs/algorithms.md §3: ~7.7 % of samples).
// This is why the floor exists; a detector that never false-alarms here would not be the paper's.
TEST(Ama, WithoutTheFloorStaticNoiseFalseAlarms) {
  const auto r = make_record(static_profile(1, 0.3));
  fl::AmaParams p;
  p.c_floor = 0.0;
  const double fraction = static_cast<double>(count(fl::ama_detect(r.z, 10, p))) / r.z.size();
  EXPECT_GT(fraction, 0.03);
  EXPECT_LT(fraction, 0.15);
}

// §11.4 item 3: every step flagged and the flagged span covers the step onset; no run away from a
// step. Table 2 profile at 100 Hz (14 steps and one 0 -> 0 row), both edge rules, sigma 0.038 and
// 0.3.
TEST(Ama, EveryStepIsFlaggedAndTheRunCoversTheOnset) {
  for (double sigma : {0.038, 0.3})
    for (auto rule : {fl::AmaEdgeRule::edge_preserving, fl::AmaEdgeRule::literal}) {
      const auto r = make_record(table2_profile(sigma));
      fl::AmaParams p;
      p.edge_rule = rule;
      const auto runs = runs_of(fl::ama_detect(r.z, 10, p));
      std::size_t steps = 0;
      for (std::size_t i = 1; i < r.rate.size(); ++i) {
        if (r.rate[i] == r.rate[i - 1]) continue;
        ++steps;
        const std::size_t onset = r.seg_begin[i];
        bool covered = false;
        for (auto [a, b] : runs) covered |= a <= onset && onset < b;
        EXPECT_TRUE(covered) << "sigma " << sigma << " step " << i << " onset " << onset;
      }
      EXPECT_EQ(steps, 14u);
      EXPECT_EQ(runs.size(), steps) << "sigma " << sigma;  // nothing else, and not split
    }
}

// The fixed-lag stream computes the same statistic as the offline frames: with the threshold and
// eq. 7's normaliser fixed, and the offline frames processed with the 5q+6 margin (so that frame
// edges do not truncate windows), flags and s^2 agree bit for bit on a multi-frame record.
TEST(Ama, FixedLagEqualsOfflineWhenThresholdAndNormaliserAgree) {
  const auto r = make_record(table2_profile(0.038));
  fl::AmaParams p;
  p.frame_margin = true;
  p.threshold_override_dps2 = 1e-4;
  p.normaliser_override_dps = 0.05;
  std::vector<double> s2_live;
  const auto live = live_flags(r.z, 10, p, &s2_live);
  const auto offline = fl::ama_detect(r.z, 10, p);
  ASSERT_EQ(live.size(), offline.size());
  EXPECT_GT(count(offline), 14u * 20u);  // non-trivial: every step region
  EXPECT_EQ(live, offline);
  const std::size_t m = fl::ama_margin_samples(10);
  for (std::size_t a = 0; a < r.z.size(); a += p.frame_samples) {
    const std::size_t b = std::min(r.z.size(), a + p.frame_samples);
    const std::size_t lo = a >= m ? a - m : 0, hi = std::min(r.z.size(), b + m);
    const auto fr = fl::ama_frame(std::span(r.z).subspan(lo, hi - lo), 10, p, a - lo, b - lo);
    for (std::size_t t = a; t < b; ++t) ASSERT_EQ(fr.s2[t - a], s2_live[t]) << "t=" << t;
  }
  // Without the margin the offline frames truncate windows at their edges: s^2 differs there.
  p.frame_margin = false;
  const auto fr =
      fl::ama_frame(std::span(r.z).subspan(0, p.frame_samples), 10, p, 0, p.frame_samples);
  EXPECT_NE(fr.s2[p.frame_samples - 1], s2_live[p.frame_samples - 1]);
}

// With the default (causal) threshold and normaliser the live flags are close to, not equal to,
// the offline ones (§8.4): the same 14 runs, paired one to one, boundaries within 3q samples
// (measured: up to 24 samples at sigma = 0.038, where live runs are wider because the previous
// block's unflagged mean is lower than the step frame's mean).
TEST(Ama, FixedLagDefaultsFlagTheSameRunsAsOffline) {
  for (double sigma : {0.038, 0.3}) {
    const auto r = make_record(table2_profile(sigma));
    const fl::AmaParams p;
    const auto off = runs_of(fl::ama_detect(r.z, 10, p));
    const auto live = runs_of(live_flags(r.z, 10, p));
    ASSERT_EQ(off.size(), 14u);
    ASSERT_EQ(live.size(), off.size()) << "sigma " << sigma;
    for (std::size_t i = 0; i < off.size(); ++i) {
      EXPECT_LE(std::max(off[i].first, live[i].first) - std::min(off[i].first, live[i].first), 30u);
      EXPECT_LE(std::max(off[i].second, live[i].second) - std::min(off[i].second, live[i].second),
                30u);
    }
  }
}

// The flag of sample t is emitted with the push of t + 5q, depends on x(t + 5q), and on nothing
// later.
TEST(Ama, FixedLagLatencyIsExactlyFiveQ) {
  const std::size_t q = 10;
  fl::AmaParams p;
  p.normaliser_override_dps = 1e6;  // f = 1: full windows, so the reach is exactly 5q
  fl::FixedLagAma ama(q, p);
  EXPECT_EQ(ama.latency_samples(), 5 * q);
  auto r = make_record(table2_profile(0.038));
  r.z.resize(3000);
  std::vector<fl::FixedLagAma::Flag> out;
  for (std::size_t k = 0; k < r.z.size(); ++k) {
    out.clear();
    ama.push(r.z[k], out);
    if (k < 5 * q) {
      EXPECT_TRUE(out.empty());
    } else {
      ASSERT_EQ(out.size(), 1u);
      EXPECT_EQ(out[0].index, k - 5 * q);
    }
  }
  // Perturb x at t + 5q: s^2(t) changes; perturb at t + 5q + 1: it does not.
  const std::size_t t = 1500;
  std::vector<double> s2a, s2b, s2c;
  live_flags(r.z, q, p, &s2a);
  auto z2 = r.z;
  z2[t + 5 * q] += 5.0;
  live_flags(z2, q, p, &s2b);
  auto z3 = r.z;
  z3[t + 5 * q + 1] += 5.0;
  live_flags(z3, q, p, &s2c);
  EXPECT_NE(s2a[t], s2b[t]);
  EXPECT_EQ(s2a[t], s2c[t]);
}
