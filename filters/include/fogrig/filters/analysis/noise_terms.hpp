#pragma once
/// IEEE Std 952-1997 (Annex C) noise terms from an Allan deviation curve (docs/algorithms.md §9):
/// quantization Q, angle random walk N, bias instability B, rate random walk K and rate ramp R.
///
/// AVAR models (sigma in deg/s, tau in s): Q: 3 Q^2 / tau^2, N: N^2 / tau, B: (2 ln 2 / pi) B^2,
/// K: K^2 tau / 3, R: R^2 tau^2 / 2. Reported units: Q in urad, N in deg/sqrt(h), B in deg/h,
/// K in deg/h^1.5, R in deg/h^2. A term whose region is absent is empty ("-").
///
/// Pure functions of the curve, any thread. Points must be sorted by tau (allan_deviation()
/// returns them so); points with adev <= 0 or edf <= 0 are ignored.
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>

#include "fogrig/filters/analysis/allan.hpp"

namespace fogrig::filters::analysis {

/// Unit of the rate samples the curve was computed from.
enum class RateUnit {
  deg_per_s,  ///< deg/s (the rig's canonical unit)
  deg_per_h,  ///< deg/h (some gyro logs)
};

/// Why a term is or is not reported (the identification rule, see kSupportMinEdf).
enum class TermStatus : std::uint8_t {
  identified,   ///< reported: its region lies in the tau range the record supports
  absent,       ///< no sign of it there (not significant, or never the largest contribution)
  unsupported,  ///< fitted, but the largest contribution only at taus the record cannot
                ///< support (points with edf < kSupportMinEdf): not identified
};
/// "identified", "absent", "unsupported".
[[nodiscard]] const char* to_string(TermStatus s) noexcept;

/// The five IEEE Std 952 coefficients; empty where the term is not identified.
struct NoiseTerms {
  std::optional<double> q_urad;      ///< quantization noise Q [urad]
  std::optional<double> n_deg_rt_h;  ///< angle random walk N [deg/sqrt(h)]
  std::optional<double> b_deg_h;     ///< bias instability B [deg/h]
  std::optional<double> k_deg_h15;   ///< rate random walk K [deg/h^1.5]
  std::optional<double> r_deg_h2;    ///< rate ramp R [deg/h^2]
  /// 1-sigma standard errors of the reported terms, same units (empty where the term is).
  /// Fit: the coefficient's standard error from the weighted least squares (scaled up by
  /// sqrt(chi2/dof) when the model fits the curve worse than its error bars say), through
  /// term = const * sqrt(c_k); slope-line: the deviation of the point read, 1/sqrt(2 edf)
  /// relative.
  std::optional<double> q_urad_sigma, n_deg_rt_h_sigma, b_deg_h_sigma, k_deg_h15_sigma,
      r_deg_h2_sigma;
  /// Per term, in the order Q, N, B, K, R.
  std::array<TermStatus, 5> status{TermStatus::absent, TermStatus::absent, TermStatus::absent,
                                   TermStatus::absent, TermStatus::absent};
};

/// The identification rule, both methods: a curve point *supports* a term when its edf is at
/// least this (the 1-sigma error of its deviation is <= 22 %; beyond, local slopes are mostly
/// scatter, and a short record's last points say little about the terms that rise with tau).
/// A term is identified only from supported points: the slope-line method reads no other
/// point; the fit uses every point (weighted by its edf) but reports a term only where it is the
/// largest contribution at a supported point (TermStatus::unsupported otherwise).
inline constexpr double kSupportMinEdf = 10.0;

/// Points the slope-line method uses: the supported ones.
inline constexpr double kSlopeMethodMinEdf = kSupportMinEdf;

/// The tau range of the supported points (edf >= kSupportMinEdf, adev > 0) [s]; empty when
/// there is none.
struct TauRange {
  double min_s = 0.0;
  double max_s = 0.0;
};
[[nodiscard]] std::optional<TauRange> supported_tau_range(std::span<const AllanPoint> curve);
/// A term's region: the points whose local slope is within this of the term's slope.
inline constexpr double kSlopeTolerance = 0.25;

/// A term's region in the slope-line method: at least this many consecutive octave-like
/// segments (between adjacent curve points) with slopes within kSlopeTolerance of the term's.
/// One segment is not enough: a curve turning from slope -1/2 to +1 passes through 0 and +1/2.
inline constexpr std::size_t kSlopeMinRunSegments = 2;
/// The flat (B) region needs one more: turning from -1/2 straight to +1/2 (N then K, no B) the
/// slope stays within 0.25 of 0 for a factor 3 in tau.
inline constexpr std::size_t kSlopeMinRunSegmentsFlat = 3;

/// Slope-line method (IEEE Std 952 Annex C; docs/algorithms.md §9), over the points with
/// edf >= kSlopeMethodMinEdf. For Q (-1), N (-1/2), K (+1/2) and R (+1): inside the term's
/// region (see kSlopeMinRunSegments), the point whose local slope (mean of its two segments)
/// is closest to the term's slope; the line of the exact slope through it is read at
/// tau = sqrt 3, 1, 3, sqrt 2 s. B: the lowest point of the flat region divided by
/// sqrt(2 ln 2 / pi) = 0.664. The read-off ignores the other terms' share at that point: B in
/// particular reads high when N and K leave little flat region.
[[nodiscard]] NoiseTerms noise_terms_slope(std::span<const AllanPoint> curve,
                                           RateUnit unit = RateUnit::deg_per_s);

/// The fit keeps a term only if its coefficient is at least this many standard errors.
inline constexpr double kFitMinSignificance = 3.0;

/// Weighted least-squares fit of AVAR(tau) = sum_k c_k tau^k, k = -2..2, with every c_k >= 0
/// (exact non-negative least squares), weights edf / (2 AVAR_model^2) (the variance of an AVAR
/// estimate with edf degrees of freedom), iterated with the fitted model; edf here is at most
/// the number of independent clusters N/m of an overlapping curve, (terms + 2m)/m. Terms fitted at
/// less than kFitMinSignificance standard errors are dropped one at a time (least significant
/// first) and the rest refitted. A term is reported when its fitted contribution is the largest of
/// the five at one supported point at least (edf >= kSupportMinEdf: its region is present where
/// the record can tell); the largest only at unsupported points: TermStatus::unsupported, empty.
/// Needs 2 usable points, else all empty.
[[nodiscard]] NoiseTerms noise_terms_fit(std::span<const AllanPoint> curve,
                                         RateUnit unit = RateUnit::deg_per_s);

}  // namespace fogrig::filters::analysis
