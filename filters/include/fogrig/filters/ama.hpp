#pragma once
/// Adaptive moving average (AMA) discontinuity detector (seed paper eqs. 1-9, docs/algorithms.md
/// §3) and its fixed-lag causal form (§8.4 a). Works on the raw rate; numbers in, flags out.
///
/// Offline (the paper): non-overlapping frames of N' samples, each processed on its own with
/// truncated windows at the frame edges; lambda = max(mean(s^2) ln 20, c_floor median(s^2)) over
/// the frame. Optional overlap margin of 5q+6 samples (flags kept for the frame core only; the
/// threshold statistics are those of the core, eq. 7's normaliser is the max over the extended
/// segment).
///
/// Fixed-lag (live): the same windows on the continuous stream (truncated only at the record
/// start and end), so flag(t) depends on x up to exactly t + 5q (n = 3 passes) and is emitted when
/// x(t + 5q) arrives. Eq. 7 is normalised by the max of D over the previous complete block plus
/// the newest D (a D of index j belongs to block j / N'); the threshold comes from the previous
/// complete block of s^2 (AmaLiveThreshold), in the first block from the values so far
/// (recomputed every 64 samples, nothing flagged before 64) or not at all (AmaFirstBlock).
/// With the normaliser and threshold overrides set, the fixed-lag flags equal the offline flags
/// with frame_margin on, bit for bit (tests/filters/ama_test.cpp): the remaining differences are
/// only the threshold and normaliser sources, and the frame edges without margin.
#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "fogrig/filters/params.hpp"

namespace fogrig::filters {

/// Result of one offline frame.
struct AmaFrameResult {
  std::vector<std::uint8_t> flags;  ///< 1 = transition (eq. 9), one per core sample
  std::vector<double> s2;           ///< eq. 8 per core sample [(deg/s)^2]
  double lambda = 0.0;              ///< threshold used [(deg/s)^2]
  double mean_s2 = 0.0;             ///< mu_s over the core
  double median_s2 = 0.0;           ///< median s^2 over the core
};

/// The AMA on one segment x (eqs. 1-8, truncated windows at both ends), returning eq. 9 for the
/// core [core_begin, core_end) of x. `q` is the resolved half-window (>= 2); other settings from
/// `p`. Non-finite input must have been replaced by the caller.
[[nodiscard]] AmaFrameResult ama_frame(std::span<const double> x, std::size_t q, const AmaParams& p,
                                       std::size_t core_begin, std::size_t core_end);

/// The paper's offline detector over a whole record: frames of p.frame_samples from sample 0 (the
/// last one shorter), with the margin if p.frame_margin. One flag per sample.
[[nodiscard]] std::vector<std::uint8_t> ama_detect(std::span<const double> x, std::size_t q,
                                                   const AmaParams& p);

/// Margin used with AmaParams::frame_margin: 5q + 6 samples (§3).
[[nodiscard]] constexpr std::size_t ama_margin_samples(std::size_t q) {
  return 5 * q + 6;
}

/// Streaming fixed-lag AMA. push() one raw sample at a time; flags come out in index order, the
/// flag of sample t with the push of sample t + latency_samples(); finish() flushes the rest.
/// Not thread-safe; no allocation per sample after the first block.
class FixedLagAma {
 public:
  struct Flag {
    std::uint64_t index;  ///< input sample index (0 = first push)
    bool flag;
    double s2;      ///< eq. 8 statistic [(deg/s)^2]
    double lambda;  ///< threshold in force [(deg/s)^2] (+inf: none yet)
  };

  /// `q` >= 2, p.iterations >= 1, p.frame_samples >= 2q + 2 (validated by the caller).
  FixedLagAma(std::size_t q, const AmaParams& p);

  void reset();
  /// Appends to `out` the flags that became available (zero or one; more only after finish).
  void push(double x, std::vector<Flag>& out);
  /// Ends the record: appends the remaining flags (truncated windows at the end).
  void finish(std::vector<Flag>& out);

  /// Look-ahead (n + 2) q = 5q for n = 3 [samples].
  [[nodiscard]] std::size_t latency_samples() const noexcept { return (iterations_ + 2) * q_; }

 private:
  struct Ring {
    std::vector<double> v;
    std::size_t mask = 0;
    std::uint64_t n = 0;  ///< values appended so far
    void init(std::size_t capacity_pow2);
    void append(double x) { v[n++ & mask] = x; }
    [[nodiscard]] double at(std::uint64_t i) const { return v[i & mask]; }
  };
  struct Pass {
    Ring u;  ///< input of the pass (y of eq. 1 for the first pass)
    Ring d;  ///< D of eq. 2
    std::uint64_t block = std::numeric_limits<std::uint64_t>::max();
    double prev_block_max = 0.0;
    double cur_block_max = 0.0;
  };

  void emit_y0(std::uint64_t j, std::uint64_t lo, std::uint64_t hi, std::vector<Flag>& out);
  void pass_input(std::size_t i, double u, std::vector<Flag>& out);
  void pass_flush(std::size_t i, std::vector<Flag>& out);
  void append_d(Pass& p, std::uint64_t idx, double d);
  void compute_y(std::size_t i, std::uint64_t j, std::uint64_t hi, std::vector<Flag>& out);
  void s2_input(double y, std::vector<Flag>& out);
  void s2_flush(std::vector<Flag>& out);
  void emit_s2(std::uint64_t j, std::uint64_t lo, std::uint64_t hi, std::vector<Flag>& out);
  void next_input(std::size_t i, double v, std::vector<Flag>& out);
  [[nodiscard]] double block_threshold(std::size_t count) const;

  std::size_t q_;
  std::size_t iterations_;
  AmaParams p_;
  Ring x_;
  std::vector<Pass> passes_;
  Ring y_last_;  ///< output of the last pass (input of eq. 8)
  // Threshold state.
  std::uint64_t s2_block_ = 0;
  std::vector<double> block_s2_;
  std::vector<std::uint8_t> block_flag_;
  mutable std::vector<double> scratch_;
  double lambda_block_ = std::numeric_limits<double>::infinity();
  double lambda_first_ = std::numeric_limits<double>::infinity();
  bool finished_ = false;
};

}  // namespace fogrig::filters
