// The robust expectations of docs/algorithms.md §11.4 on seeded synthetic data "of similar
// character" (§11.5): step profiles like Tables 2 and 3, static noise. The paper's absolute values
// are not targets (§11.4: "reproduce the ORDER, not the values"); each assertion is an ordering or
// a bit identity that a different algorithm would break.
//
// Records: Table 2 profile at 100 Hz with 20 s segments (the first 61 s), ramps at 100 deg/s^2,
// sigma 0.038 and 0.3 (36 100 samples each); Table 3 profile at 200 Hz cut after the +50 row
// (15 rows, S <= 100 deg/s; 68 200 samples; see the report for the rows beyond); static: 10 AMA
// frames (410 s) instead of the paper's 3 h, enough for ADEV up to tau = 40 s.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <string>

#include "fogrig/filters/analysis/allan.hpp"
#include "fogrig/filters/registry.hpp"
#include "synthetic.hpp"

namespace fl = fogrig::filters;
namespace an = fogrig::filters::analysis;
using namespace fl::test;

namespace {

struct Outcome {
  Record rec;
  std::map<std::string, std::vector<double>> est;
  std::map<std::string, std::vector<std::uint8_t>> flag;
  double eps_abs = 0.0;  ///< §10: 4 x the largest first-segment steady error std
};

Outcome run_profile(const Profile& prof, fl::FilterParams p,
                    std::vector<std::string> names = {"ckf", "rwe-akfg", "dmakf", "dfakf"}) {
  Outcome r;
  r.rec = make_record(prof);
  p.fs_hz = prof.fs_hz;
  for (const auto& n : names) {
    auto f = fl::make_filter(n, p);
    const auto out = f->run(r.rec.z, fl::Seconds(1.0 / prof.fs_hz));
    r.est[n] = values(out);
    r.flag[n] = flags(out);
  }
  const auto skip = static_cast<std::size_t>(20.0 * prof.fs_hz);
  for (const auto& [n, e] : r.est)
    r.eps_abs = std::max(r.eps_abs, 4.0 * error_std(r.rec, e, skip, r.rec.seg_end[0]));
  return r;
}

const Outcome& table2(double sigma) {
  static std::map<double, Outcome> cache;
  auto it = cache.find(sigma);
  if (it == cache.end()) {
    Profile prof;
    prof.rates_dps = table2_rates();
    prof.sigma_dps = sigma;
    it = cache.emplace(sigma, run_profile(prof, {})).first;
  }
  return it->second;
}

const Outcome& table3() {
  static const Outcome r = [] {
    Profile prof;
    prof.fs_hz = 200.0;
    prof.rates_dps = table3_rates();
    prof.rates_dps.resize(15);  // 0, -2, 2, ..., -50, 50
    return run_profile(prof, {});
  }();
  return r;
}

std::vector<std::size_t> step_segments(const Record& r) {
  std::vector<std::size_t> s;
  for (std::size_t i = 1; i < r.rate.size(); ++i)
    if (r.rate[i] != r.rate[i - 1]) s.push_back(i);
  return s;
}

}  // namespace

// §11.4 item 1 in a filter: the model fitted on the record's first 6000 differences.
TEST(PaperExpectations, DynamicFitOnTheRecordIsNearMinusTwoThirdsMinusOneThird) {
  auto f = fl::make_filter("ckf", fl::FilterParams{});
  (void)f->run(table2(0.038).rec.z, fl::Seconds(0.01));
  EXPECT_NEAR(f->model()->a1, -2.0 / 3.0, 0.05);
  EXPECT_NEAR(f->model()->a2, -1.0 / 3.0, 0.05);
}

// §11.4 item 2 and §11.1: static record, static model. No flags; the RWE family is one algorithm
// and, with a shared seed, bit-identical (offline and live); ADEV input > CKF at every tau, by
// about 1/K = 101 at 1 s; at sigma^2/R = 9 the RWE family is below the CKF.
TEST(PaperExpectations, StaticRecord) {
  Profile prof;
  prof.rates_dps = {0.0};
  prof.first_segment_s = 409.6;
  prof.sigma_dps = 0.3;
  for (auto mode : {fl::Mode::offline, fl::Mode::live}) {
    fl::FilterParams p;
    p.model = fl::ModelKind::static_ar2;
    p.mode = mode;
    const Outcome r = run_profile(prof, p);
    for (const auto& n : {"dmakf", "dfakf"}) {
      std::size_t flagged = 0;
      for (auto v : r.flag.at(n)) flagged += v;
      EXPECT_EQ(flagged, 0u) << n;
    }
    EXPECT_EQ(r.est.at("rwe-akfg"), r.est.at("dmakf"));
    EXPECT_EQ(r.est.at("rwe-akfg"), r.est.at("dfakf"));
    if (mode == fl::Mode::live) continue;
    const auto m = an::octave_cluster_sizes(r.rec.z.size());
    const auto in = an::overlapping_adev(r.rec.z, 100.0, m);
    const auto ckf = an::overlapping_adev(r.est.at("ckf"), 100.0, m);
    const auto rwe = an::overlapping_adev(r.est.at("rwe-akfg"), 100.0, m);
    for (std::size_t i = 0; i < in.size() && in[i].tau_s <= 40.0; ++i) {
      EXPECT_GT(in[i].adev, ckf[i].adev) << "tau " << in[i].tau_s;
      if (in[i].m == 100) {
        EXPECT_GT(in[i].adev / ckf[i].adev, 50.0);
        EXPECT_LT(in[i].adev / ckf[i].adev, 200.0);
        EXPECT_LT(rwe[i].adev, ckf[i].adev);
      }
    }
  }
}

// §11.1 / §11.4 item 8, the other direction: at sigma = 0.05 (sigma^2/R = 0.25) the RWE family is
// above the CKF on static data; the paper's Table 1 (RWE 2x below CKF) is not reproducible there.
TEST(PaperExpectations, StaticRweFamilyIsAboveTheCkfWhenNoiseIsBelowR) {
  Profile prof;
  prof.rates_dps = {0.0};
  prof.first_segment_s = 204.8;
  prof.sigma_dps = 0.05;
  fl::FilterParams p;
  p.model = fl::ModelKind::static_ar2;
  const Outcome r = run_profile(prof, p, {"ckf", "rwe-akfg"});
  const std::size_t m[] = {100};
  const auto ckf = an::overlapping_adev(r.est.at("ckf"), 100.0, m);
  const auto rwe = an::overlapping_adev(r.est.at("rwe-akfg"), 100.0, m);
  EXPECT_GT(rwe[0].adev, ckf[0].adev);
}

// §11.4 item 7 (Tables 2, 3 first row): before the first flag the three RWE-family filters are
// identical, bit for bit.
TEST(PaperExpectations, FirstSegmentRweFamilyIdentical) {
  for (const Outcome* r : {&table2(0.038), &table2(0.3), &table3()}) {
    const auto& fl_d = r->flag.at("dfakf");
    const auto first =
        static_cast<std::size_t>(std::find(fl_d.begin(), fl_d.end(), 1) - fl_d.begin());
    ASSERT_GT(first, r->rec.seg_end[0] - 100);
    for (std::size_t k = 0; k < first; ++k) {
      ASSERT_EQ(r->est.at("rwe-akfg")[k], r->est.at("dmakf")[k]) << k;
      ASSERT_EQ(r->est.at("rwe-akfg")[k], r->est.at("dfakf")[k]) << k;
    }
    EXPECT_NE(r->est.at("rwe-akfg")[first + 30], r->est.at("dfakf")[first + 30]);
  }
}

// §11.4 item 4: T_conv (§10 metric): DFAKF < CKF << RWE-AKFG for every step, DMAKF < CKF for most.
TEST(PaperExpectations, ConvergenceTimeOrdering) {
  for (double sigma : {0.038, 0.3}) {
    const Outcome& r = table2(sigma);
    std::size_t dmakf_faster = 0, steps = 0;
    for (std::size_t i : step_segments(r.rec)) {
      ++steps;
      const double ckf = t_conv(r.rec, r.est.at("ckf"), i, r.eps_abs);
      const double rwe = t_conv(r.rec, r.est.at("rwe-akfg"), i, r.eps_abs);
      const double dm = t_conv(r.rec, r.est.at("dmakf"), i, r.eps_abs);
      const double df = t_conv(r.rec, r.est.at("dfakf"), i, r.eps_abs);
      EXPECT_LT(df, ckf) << "sigma " << sigma << " segment " << i;
      EXPECT_LT(ckf, 1.5) << "segment " << i;
      EXPECT_GT(rwe, 4.0 * ckf) << "segment " << i;
      dmakf_faster += dm < ckf ? 1 : 0;
    }
    EXPECT_EQ(steps, 14u);
    EXPECT_GT(dmakf_faster, steps / 2) << "sigma " << sigma;
  }
}

// §11.4 item 5: RMSE_full after any nonzero step: DFAKF < DMAKF < CKF << RWE-AKFG, and RWE-AKFG's
// grows with the step size (compared where it started converged: the negative half of Table 2,
// steps of 2, then 10, then 30 deg/s).
TEST(PaperExpectations, FullSegmentRmseOrdering) {
  for (const Outcome* r : {&table2(0.038), &table2(0.3), &table3()}) {
    for (std::size_t i : step_segments(r->rec)) {
      const double ckf = rmse_full(r->rec, r->est.at("ckf"), i);
      const double rwe = rmse_full(r->rec, r->est.at("rwe-akfg"), i);
      const double dm = rmse_full(r->rec, r->est.at("dmakf"), i);
      const double df = rmse_full(r->rec, r->est.at("dfakf"), i);
      EXPECT_LT(df, dm) << "segment " << i << " rate " << r->rec.rate[i];
      EXPECT_LT(dm, ckf) << "segment " << i;
      EXPECT_GT(rwe, 3.0 * ckf) << "segment " << i;
    }
  }
  const Outcome& r = table2(0.038);
  const auto rwe = [&](std::size_t i) { return rmse_full(r.rec, r.est.at("rwe-akfg"), i); };
  for (std::size_t i = 9; i <= 13; ++i) EXPECT_LT(rwe(i), rwe(14)) << i;  // S = 2 < S = 10
  EXPECT_LT(rwe(14), rwe(15));                                            // S = 10 < S = 30
}

// §11.4 item 6: RWE-AKFG recovers in the 0 -> 0 row (Table 2: 0.0039 after 0.0087): its error
// there is a small fraction of the previous row's and close to its own first-segment level.
TEST(PaperExpectations, RweAkfgRecoversInTheZeroToZeroRow) {
  for (double sigma : {0.038, 0.3}) {
    const Outcome& r = table2(sigma);
    ASSERT_EQ(r.rec.rate[7], 0.0);
    ASSERT_EQ(r.rec.rate[8], 0.0);
    const auto& e = r.est.at("rwe-akfg");
    EXPECT_LT(rmse_full(r.rec, e, 8), 0.1 * rmse_full(r.rec, e, 7));
    EXPECT_LT(rmse_steady(r.rec, e, 8), 1.5 * rmse_steady(r.rec, e, 0));
  }
}

// §11.4 item 8: RMSE_steady, RWE family < CKF iff sigma^2/R > ~1. At sigma = 0.3 (9 x R) DFAKF
// is below the CKF in every step row and DMAKF in most (its ~2 s transient after the 10 and
// 30 deg/s steps reaches past the 2 s guard); at the paper's sigma = 0.038 (0.15 x R) the
// reconstructed family is worse than the CKF, contrary to Tables 2-3 (§12 item 28).
TEST(PaperExpectations, SteadyRmseAgainstCkfDependsOnNoiseOverR) {
  {
    const Outcome& r = table2(0.3);
    std::size_t dm_below = 0, n = 0;
    for (std::size_t i : step_segments(r.rec)) {
      ++n;
      const double ckf = rmse_steady(r.rec, r.est.at("ckf"), i);
      EXPECT_LT(rmse_steady(r.rec, r.est.at("dfakf"), i), ckf) << "segment " << i;
      dm_below += rmse_steady(r.rec, r.est.at("dmakf"), i) < ckf ? 1 : 0;
    }
    EXPECT_GT(dm_below, n / 2);
  }
  {
    const Outcome& r = table2(0.038);
    for (std::size_t i : step_segments(r.rec)) {
      const double ckf = rmse_steady(r.rec, r.est.at("ckf"), i);
      EXPECT_GT(rmse_steady(r.rec, r.est.at("dfakf"), i), ckf) << "segment " << i;
    }
  }
}

// §6 finding / §8.2: the literal eqs. 32 + 46 stall after a step (the gain collapses), the
// innovation-lifted reconstruction does not. Table 2 rows after the 30 and 10 deg/s steps.
TEST(PaperExpectations, LiteralDfakfStallsAfterSteps) {
  Profile prof;
  prof.rates_dps = {50, 20, 10};
  prof.sigma_dps = 0.038;
  fl::FilterParams p;
  p.transition_mode = fl::DfakfTransitionMode::literal;
  const Outcome lit = run_profile(prof, p, {"dfakf"});
  const Outcome& lifted = table2(0.038);
  for (std::size_t i : {1u, 2u}) {
    const double l = rmse_full(lit.rec, lit.est.at("dfakf"), i);
    const double d = rmse_full(lifted.rec, lifted.est.at("dfakf"), i);
    EXPECT_GT(l, 10.0 * d) << "segment " << i;
  }
}

// §11.3 on the whole Table 3 profile (200 Hz, q = 20, steps of 2 ... 400 deg/s ramped at
// 100 deg/s^2, i.e. ramps of up to 4 s): in live mode (fixed-lag AMA) every row after the first
// has DFAKF < DMAKF < CKF < RWE-AKFG in RMSE_full. (Offline, the frame-mean threshold leaves
// the ends of ramps longer than ~1.3 s unflagged and DFAKF loses track there: see the report;
// the offline rows checked above stop at S = 100.)
TEST(PaperExpectations, Table3LiveOrderingInEveryRow) {
  Profile prof;
  prof.fs_hz = 200.0;
  prof.rates_dps = table3_rates();
  fl::FilterParams p;
  p.mode = fl::Mode::live;
  const Outcome r = run_profile(prof, p);
  ASSERT_EQ(r.rec.rate.size(), 26u);
  for (std::size_t i = 1; i < r.rec.rate.size(); ++i) {
    const double ckf = rmse_full(r.rec, r.est.at("ckf"), i);
    const double dm = rmse_full(r.rec, r.est.at("dmakf"), i);
    const double df = rmse_full(r.rec, r.est.at("dfakf"), i);
    const double rwe = rmse_full(r.rec, r.est.at("rwe-akfg"), i);
    EXPECT_LT(df, dm) << "row " << i << " rate " << r.rec.rate[i];
    EXPECT_LT(dm, ckf) << "row " << i;
    EXPECT_LT(ckf, rwe) << "row " << i;
  }
}
