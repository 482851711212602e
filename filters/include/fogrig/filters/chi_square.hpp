#pragma once
/// Chi-square distribution with an integer number of degrees of freedom, for the innovation test
/// (docs/algorithms.md §8.4 b). Closed forms (Abramowitz & Stegun 26.4.4-26.4.5), no
/// special-function library.
#include <cstddef>

namespace fogrig::filters {

/// Upper tail P(X > x) of chi-square with k >= 1 degrees of freedom.
[[nodiscard]] double chi_square_upper_tail(double x, std::size_t k);

/// The x with P(X > x) = alpha (0 < alpha < 1), by bisection to full double precision.
[[nodiscard]] double chi_square_quantile_upper(double alpha, std::size_t k);

}  // namespace fogrig::filters
