#pragma once
/// Random weighting estimation weights (docs/algorithms.md §4): Dirichlet(1, ..., 1) draws, bit for
/// bit reproducible from a seed: v_i = E_i / sum_j E_j with E_i ~ Exp(1) i.i.d. from
/// std::mt19937_64 (the standard library's exponential_distribution is implementation-defined).
///
/// Two ways to turn the 64-bit words into E_i, both exact in distribution:
/// * WeightSampler::ziggurat (default): Marsaglia & Tsang's ziggurat for the exponential
///   (J. Stat. Softw. 5(8), 2000), 256 layers, 53-bit magnitudes: one word per variate in ~98.9 %
///   of the cases, a table lookup and a multiply; exp/log1p only on the rare wedge/tail path.
///   docs/algorithms.md §4 prescribes the inverse CDF; it costs one glibc log1p (~70 instructions)
///   per weight, 25 per sample, which kept the RWE filters at half their 3 M samples/s target. The
///   ziggurat is what numpy uses for its exponential variates.
/// * WeightSampler::inverse_cdf: E_i = -log1p(-U_i), U_i the 53 high bits of a word (the literal
///   §4 recipe, for comparisons with other implementations of it).
/// One instance per filter (its own stream); not thread-safe.
#include <array>
#include <cmath>
#include <cstdint>
#include <random>
#include <span>

namespace fogrig::filters {

enum class WeightSampler : std::uint8_t { ziggurat, inverse_cdf };

namespace detail {

/// The 256-layer exponential ziggurat, scaled for 53-bit magnitudes. Layer 0 is the base strip
/// [0, r] x [0, e^-r] plus the tail; layer i >= 1 is the strip of width x(i) between the heights
/// e^-x(i) and e^-x(i-1) (x(255) = r, x decreasing to x(1); e^-x(0) := 1).
struct ExpZiggurat {
  static constexpr double kR = 7.69711747013104972;        ///< start of the tail
  static constexpr double kArea = 3.949659822581572e-3;    ///< area of every layer
  static constexpr double kScale = 9007199254740992.0;     ///< 2^53
  std::array<std::uint64_t, 256> k{};  ///< accept at once when magnitude < k[i]
  std::array<double, 256> w{};         ///< x = magnitude * w[i]
  std::array<double, 256> f{};         ///< e^-x(i) (f[0] = 1)

  ExpZiggurat() {
    double x = kR;
    const double q = kArea / std::exp(-x);  // width of the virtual base rectangle
    k[0] = static_cast<std::uint64_t>((x / q) * kScale);
    k[1] = 0;  // the top layer is all wedge
    w[0] = q / kScale;
    w[255] = x / kScale;
    f[0] = 1.0;
    f[255] = std::exp(-x);
    for (int i = 254; i >= 1; --i) {
      const double next = -std::log(kArea / x + std::exp(-x));
      k[static_cast<std::size_t>(i) + 1] = static_cast<std::uint64_t>((next / x) * kScale);
      x = next;
      f[static_cast<std::size_t>(i)] = std::exp(-x);
      w[static_cast<std::size_t>(i)] = x / kScale;
    }
  }
  static const ExpZiggurat& get() {
    static const ExpZiggurat z;
    return z;
  }
};

}  // namespace detail

class DirichletWeights {
 public:
  /// `deterministic`: every draw returns v_i = 1/n (for tests), the generator is not used.
  explicit DirichletWeights(std::uint64_t seed, bool deterministic = false,
                            WeightSampler sampler = WeightSampler::ziggurat)
      : seed_(seed), deterministic_(deterministic), sampler_(sampler), rng_(seed),
        zig_(&detail::ExpZiggurat::get()) {}

  /// Restarts the stream from the seed.
  void reset() { rng_.seed(seed_); }

  /// A uniform in [0, 1) from the 53 high bits of the next 64-bit word.
  [[nodiscard]] double next_uniform() { return static_cast<double>(rng_() >> 11) * 0x1.0p-53; }

  /// One Exp(1) variate, by the configured sampler.
  [[nodiscard]] double next_exponential() {
    if (sampler_ == WeightSampler::inverse_cdf) return -std::log1p(-next_uniform());
    for (;;) {
      const std::uint64_t word = rng_();
      const std::size_t i = word & 0xFFu;     // layer: the low 8 bits
      const std::uint64_t mag = word >> 11;   // magnitude: the high 53 bits (disjoint)
      const double x = static_cast<double>(mag) * zig_->w[i];
      if (mag < zig_->k[i]) return x;  // inside the layer's rectangle: ~98.9 % of the draws
      if (i == 0) return detail::ExpZiggurat::kR - std::log1p(-next_uniform());  // tail, memoryless
      // Wedge: accept under the curve, else start over with a new word.
      if (zig_->f[i] + next_uniform() * (zig_->f[i - 1] - zig_->f[i]) < std::exp(-x)) return x;
    }
  }

  /// Fills v (n = v.size() >= 1) with one Dirichlet(1, ..., 1) draw: v_i >= 0, sum v_i = 1 (up to
  /// rounding).
  void draw(std::span<double> v) {
    const double sum = draw_unnormalised(v);
    for (double& x : v) x /= sum;
  }

  /// The same draw before normalisation: fills e with E_i (or 1 if deterministic) and returns
  /// sum_i E_i, so that sum_i v_i x_i can be formed as (sum_i E_i x_i) / sum with one division.
  /// Consumes the stream exactly as draw().
  [[nodiscard]] double draw_unnormalised(std::span<double> e) {
    if (deterministic_) {
      for (double& x : e) x = 1.0;
      return static_cast<double>(e.size());
    }
    double sum = 0.0;
    for (double& x : e) {
      x = next_exponential();
      sum += x;
    }
    // Every E_i exactly 0 (probability about 2^-53n): fall back to equal weights.
    if (!(sum > 0.0)) {
      for (double& x : e) x = 1.0;
      return static_cast<double>(e.size());
    }
    return sum;
  }

  [[nodiscard]] bool deterministic() const noexcept { return deterministic_; }
  [[nodiscard]] WeightSampler sampler() const noexcept { return sampler_; }
  [[nodiscard]] std::uint64_t seed() const noexcept { return seed_; }

 private:
  std::uint64_t seed_;
  bool deterministic_;
  WeightSampler sampler_;
  std::mt19937_64 rng_;
  const detail::ExpZiggurat* zig_;
};

}  // namespace fogrig::filters
