#pragma once
/// \file order_rule.h
/// \brief What the per-position fits (triad_fit, gyro_g_sensitivity, gyro_rate_fit) share when
/// they choose a polynomial order in temperature: the lowest order whose chi-squared is at its
/// noise level, and how many distinct temperatures the observations hold. Internal: not part of
/// the library's interface.

#include <algorithm>
#include <cmath>
#include <vector>

namespace thermocal::models::internal {

/// The largest chi-squared of `dof` degrees of freedom still "at the noise level":
/// dof + sigmas * sqrt(2 dof) (the chi-squared's mean plus `sigmas` of its standard deviations).
inline double ChiSquaredNoiseLimit(double dof, double sigmas) {
  return dof + sigmas * std::sqrt(2.0 * dof);
}

/// Distinct temperatures among `temps_c`: sorted, a step above `gap_c` starts a new one.
inline int CountTemperatureLevels(std::vector<double> temps_c, double gap_c) {
  std::sort(temps_c.begin(), temps_c.end());
  int count = temps_c.empty() ? 0 : 1;
  for (std::size_t k = 1; k < temps_c.size(); ++k)
    if (temps_c[k] - temps_c[k - 1] > gap_c) ++count;
  return count;
}

}  // namespace thermocal::models::internal
