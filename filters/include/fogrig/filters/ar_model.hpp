#pragma once
/// AR(2) models of the gyro rate (docs/algorithms.md §1): the static AR(2) on the mean-removed rate
/// and the dynamic ARIMA(2,1,0) (AR(2) on the differences) in 3-state companion form. Fitted once,
/// from a segment (the paper: the first 6000 samples / differences), and kept for the record.
#include <Eigen/Core>

#include <cstddef>
#include <span>

#include "fogrig/filters/params.hpp"

namespace fogrig::filters {

/// A fitted or supplied AR(2) model.
struct Ar2Model {
  double a1 = 0.0;
  double a2 = 0.0;
  /// Static model: the mean removed before filtering and added back to the output [deg/s].
  /// Dynamic model: the mean of the fitted differences (removed for the fit only; reported).
  double mean_dps = 0.0;
  std::size_t fit_values = 0;  ///< values the fit used (samples or differences); 0 if supplied
  ArMethod method = ArMethod::yule_walker;
  bool supplied = false;  ///< coefficients came from the parameters, not a fit
};

/// AR(2) coefficients of a zero-mean series (§1.3). Yule-Walker uses the biased autocovariance
/// and always gives a stationary model; least squares regresses y_t on (y_{t-1}, y_{t-2}).
/// Degenerate input (fewer than 3 values, zero variance, singular normal equations) gives (0, 0).
/// Non-finite values must have been removed by the caller.
void fit_ar2(std::span<const double> y, ArMethod method, double& a1, double& a2);

/// Static model from a segment of rates: mean removed, then fit_ar2. Non-finite samples are
/// skipped.
[[nodiscard]] Ar2Model fit_static(std::span<const double> z_dps, ArMethod method);

/// Dynamic model from a segment of rates: fit_ar2 on the mean-removed first differences
/// d_k = z_k - z_{k-1} (n samples give n - 1 differences; a difference touching a non-finite
/// sample is skipped).
[[nodiscard]] Ar2Model fit_dynamic(std::span<const double> z_dps, ArMethod method);

/// Variance (mean removed, 1/n) of the first differences of a segment of rates, the same
/// differences fit_dynamic() uses [(deg/s)^2]; 0 with fewer than two of them. Half of it
/// estimates the variance of white measurement noise (cskf's R-hat_0, docs/algorithms.md §13).
[[nodiscard]] double difference_variance(std::span<const double> z_dps);

/// Phi of the static model: [[a1, a2], [1, 0]].
[[nodiscard]] Eigen::Matrix2d static_transition(const Ar2Model& m);

/// Phi of the dynamic model, companion form of x_k = (1+a1) x_{k-1} + (a2-a1) x_{k-2} - a2 x_{k-3}.
[[nodiscard]] Eigen::Matrix3d dynamic_transition(const Ar2Model& m);

}  // namespace fogrig::filters
