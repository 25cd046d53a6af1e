#pragma once
/// \file derivative.h
/// \brief Smoothing derivative dT/dt of a sampled temperature signal.
///
/// Local linear (or quadratic) regression over a centred window of `window_s` seconds, evaluated at
/// every sample (a Savitzky–Golay filter generalised to irregular sampling). Robust to quantised
/// thermometers (a whole-degree staircase has the right mean slope once the window spans several
/// steps) and to gaps: windows never reach across a TimeGap, and near edges the window shrinks
/// asymmetrically. O(n) in the number of samples (running sums).
///
/// Units: values in X, time in seconds -> derivative in X per second.

#include <cstddef>
#include <span>
#include <vector>

#include "chamber/log.h"

namespace thermocal::chamber {

struct DerivativeOptions {
  double window_s = 300.0;  ///< full window width [s]; must be > 0
  int poly_order = 1;       ///< 1 (local linear) or 2 (local quadratic)
  /// Rows where a new gap-free stretch begins (e.g. TimeGap::row); windows never cross them.
  std::vector<std::size_t> break_rows;

  bool IsValid(std::string* why) const;
};

struct SmoothedSignal {
  std::vector<double> value;       ///< smoothed value at each sample [X]
  std::vector<double> derivative;  ///< smoothed derivative at each sample [X/s]
};

/// Throws std::invalid_argument for mismatched sizes or invalid options.
SmoothedSignal SmoothDerivative(std::span<const double> time_s, std::span<const double> value,
                                const DerivativeOptions& options);

/// Break rows of a log (the first row after each recorded gap).
std::vector<std::size_t> BreakRows(const ChamberLog& log);

}  // namespace thermocal::chamber
